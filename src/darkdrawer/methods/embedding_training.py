"""Training of the embedding methods: the losses, the one-cycle schedule, the loop.

Images are augmented with small shifts and brightness changes. AdamW with a one-cycle learning
rate over a fixed budget of batches (420 of 256 episodes: 6 epochs of 300 objects x 60
episodes, whatever the store's size, so training time does not grow with the data), final
weights; same seed, threads and data give identical weights.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.methods.base import mean_touch
from darkdrawer.methods.embedding_config import BETA1_MAX, ONE_CYCLE_DIV, MethodConfig
from darkdrawer.methods.encoders import ImageEncoder, TouchEncoder
from darkdrawer.methods.protocol import class_labels, train_object_ids
from darkdrawer.methods.training import current_device, torch_settings
from darkdrawer.progress import progress_bar


def prepare_touch(encoder: TouchEncoder, touch: np.ndarray, idx: np.ndarray,
                  chunk: int = 1024) -> np.ndarray:
    """The encoder's input for episodes ``idx`` of touch (N, T, 19), read chunk by chunk."""
    parts = [encoder.prepare(touch[idx[i:i + chunk]]) for i in range(0, len(idx), chunk)]
    return np.concatenate(parts) if parts else encoder.prepare(touch[:0])


def mean_touch_of(touch: np.ndarray, idx: np.ndarray, chunk: int = 1024) -> np.ndarray:
    """Episode-averaged touch (n, 19) N of episodes ``idx`` of touch (N, T, 19), chunk by chunk."""
    parts = [mean_touch(touch[idx[i:i + chunk]]) for i in range(0, len(idx), chunk)]
    return np.concatenate(parts) if parts else np.zeros((0, touch.shape[2]), np.float32)


# --------------------------------------------------------------------------- losses


def augment(x: torch.Tensor, gen: torch.Generator, shift: int, brightness: float,
            fill: float) -> torch.Tensor:
    """Standardised images (B, 1, H, W): random shifts of up to ``shift`` px, random gain."""
    b, _, h, w = x.shape
    if shift > 0:
        padded = F.pad(x, (shift,) * 4, value=fill)
        dy = torch.randint(0, 2 * shift + 1, (b,), generator=gen).to(x.device)
        dx = torch.randint(0, 2 * shift + 1, (b,), generator=gen).to(x.device)
        rows = (dy[:, None] + torch.arange(h, device=x.device))[:, :, None].expand(b, h, w)
        cols = (dx[:, None] + torch.arange(w, device=x.device))[:, None, :].expand(b, h, w)
        x = padded[torch.arange(b, device=x.device)[:, None, None], 0, rows, cols].unsqueeze(1)
    if brightness > 0:  # random numbers from the CPU generator: the same stream on any device
        gain = 1.0 + brightness * (2.0 * torch.rand(b, 1, 1, 1, generator=gen).to(x.device)
                                   - 1.0)
        x = (x - fill) * gain + fill  # the background stays background
    return x


def info_nce(a: torch.Tensor, b: torch.Tensor, temperature: float) -> torch.Tensor:
    """Symmetric InfoNCE of L2-normalised pairs (B, D), (B, D): row i of a matches row i of b."""
    logits = a @ b.T / temperature
    target = torch.arange(len(a), device=a.device)
    return 0.5 * (F.cross_entropy(logits, target) + F.cross_entropy(logits.T, target))


def embedding_loss(cfg: MethodConfig, z_image: torch.Tensor, z_touch: torch.Tensor,
                   raw: torch.Tensor, raw_target: torch.Tensor, labels: torch.Tensor | None,
                   prototypes: torch.Tensor | None) -> tuple[torch.Tensor, dict[str, float]]:
    """The method's loss on one batch of embeddings (B, D); total and its parts."""
    zi, zt = F.normalize(z_image, dim=1), F.normalize(z_touch, dim=1)
    parts: dict[str, torch.Tensor] = {"align": info_nce(zi, zt, cfg.temperature)}
    if cfg.objective == "joint":
        if labels is None or prototypes is None:
            raise ValueError("the joint objective needs labels and prototypes")
        protos = F.normalize(prototypes, dim=1)
        parts["id_touch"] = F.cross_entropy(zt @ protos.T / cfg.temperature, labels)
        parts["id_image"] = F.cross_entropy(zi @ protos.T / cfg.temperature, labels)
        total = parts["id_touch"] + parts["id_image"] + cfg.align_weight * parts["align"]
    else:
        total = parts["align"]
    parts["raw"] = F.mse_loss(raw, raw_target)
    total = total + cfg.raw_weight * parts["raw"]
    return total, {k: float(v.detach()) for k, v in parts.items()}


# --------------------------------------------------------------------------- training


def train_encoders(image_enc: ImageEncoder, touch_enc: TouchEncoder, cfg: MethodConfig,
                   data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray,
                   progress: bool = True, desc: str = "train") -> dict[str, Any]:
    """Train fresh encoders (made after ``torch.manual_seed(cfg.seed)``) on episodes idx_train
    under ``cfg``, inside torch_settings(cfg.threads), on the enclosing block's device; left
    in eval mode on the CPU; the history.

    Reads ``data.image`` and ``data.touch`` at idx_train/idx_val; ``data.object`` only when the
    objective is "joint" (the contrastive methods never read a label).
    """
    cfg.validate()
    with torch_settings(cfg.threads):
        mean_train = mean_touch_of(data.touch, idx_train)
        x_touch = torch.from_numpy(prepare_touch(touch_enc, data.touch, idx_train))
        image_enc.fit_normalisation(data.image[idx_train], mean_train)
        touch_enc.fit_normalisation(x_touch.numpy())
        x_image = torch.from_numpy(data.image[idx_train])
        raw_target = image_enc.touch_target(torch.from_numpy(mean_train))
        val = (torch.from_numpy(data.image[idx_val]),
               torch.from_numpy(prepare_touch(touch_enc, data.touch, idx_val)),
               image_enc.touch_target(torch.from_numpy(mean_touch_of(data.touch, idx_val))))
        labels = prototypes = val_labels = None
        device = current_device()
        image_enc.to(device)
        touch_enc.to(device)
        x_image, x_touch, raw_target = x_image.to(device), x_touch.to(device), \
            raw_target.to(device)
        val = tuple(v.to(device) for v in val)
        params = [*image_enc.parameters(), *touch_enc.parameters()]
        if cfg.objective == "joint":
            labels = torch.from_numpy(class_labels(data, idx_train)).to(device)
            val_labels = torch.from_numpy(class_labels(data, idx_val)).to(device)
            n_classes = len(train_object_ids(data))
            prototypes = nn.Parameter((torch.randn(n_classes, touch_enc.config.embed_dim)
                                       * 0.1).to(device))
            params.append(prototypes)
        fill = float(image_enc.normalise_image(torch.zeros(1, device=device)))
        n, bs = len(idx_train), min(cfg.batch_size, len(idx_train))
        per_epoch = n // bs  # the last partial batch is dropped (InfoNCE wants full batches)
        epochs = cfg.n_epochs(per_epoch)
        opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay,
                                betas=(cfg.beta1, cfg.beta2))
        sched = lr_schedule(opt, cfg.lr, cfg.warmup, epochs * per_epoch, cfg.schedule,
                            cfg.beta1)
        gen = torch.Generator().manual_seed(cfg.seed)
        hist: dict[str, Any] = {"train_loss": [], "val_loss": [], "epoch_seconds": [],
                                "parts": []}
        bar = progress_bar(range(epochs * per_epoch), desc=desc, enabled=progress,
                           unit="batch")
        steps = iter(bar)
        for _ in range(epochs):
            start = time.perf_counter()
            image_enc.train()
            touch_enc.train()
            order = torch.randperm(n, generator=gen).to(device)
            loss_sum, part_sum = 0.0, {}
            for i in range(per_epoch):
                b = order[i * bs:(i + 1) * bs]
                x = augment(image_enc.normalise_image(x_image[b].unsqueeze(1).float()), gen,
                            cfg.shift_px, cfg.brightness, fill)
                z_image, raw = image_enc.forward_normalised(x)
                loss, parts = embedding_loss(cfg, z_image, touch_enc(x_touch[b]), raw,
                                             raw_target[b],
                                             None if labels is None else labels[b], prototypes)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                loss_sum += float(loss.detach())
                for k, v in parts.items():
                    part_sum[k] = part_sum.get(k, 0.0) + v
                next(steps, None)
                bar.set_postfix(loss=f"{loss_sum / (i + 1):.3f}", refresh=False)
            hist["train_loss"].append(loss_sum / per_epoch)
            hist["parts"].append({k: v / per_epoch for k, v in part_sum.items()})
            hist["val_loss"].append(_val_loss(cfg, image_enc, touch_enc, val, val_labels,
                                              prototypes, bs))
            hist["epoch_seconds"].append(time.perf_counter() - start)
        bar.close()
    image_enc.cpu().eval()
    touch_enc.cpu().eval()
    hist.update(epochs_run=epochs, best_epoch=epochs,
                best_val_loss=hist["val_loss"][-1], batches_per_epoch=per_epoch,
                seconds=float(sum(hist["epoch_seconds"])))
    return hist


def lr_schedule(opt: torch.optim.Optimizer, lr: float, warmup: float, total: int, shape: str,
                beta1: float) -> torch.optim.lr_scheduler.LRScheduler:
    """The learning rate over ``total`` steps: from lr / 25 up to the peak ``lr`` over the
    fraction ``warmup``, then down to ~0 (torch's one-cycle, both ways along a cosine for
    "cosine", a line for "linear"), or up along a cosine and the peak held ("constant"); a
    warm-up of exactly one step (which torch's OneCycleLR divides by) becomes half a step.
    One-cycle also moves Adam's beta1 against the rate, from BETA1_MAX down to ``beta1`` at the
    peak and back; the constant schedule leaves the optimiser's beta1 as it is."""
    if shape == "constant":
        rise = max(warmup * total, 1e-9)
        start = 1 / ONE_CYCLE_DIV

        def factor(step: int) -> float:
            t = min(step / rise, 1.0)
            return 1.0 + (start - 1.0) * (1 + math.cos(math.pi * t)) / 2

        return torch.optim.lr_scheduler.LambdaLR(opt, factor)
    if float(warmup * total) == 1.0:
        warmup = 0.5 / total
    anneal = {"cosine": "cos", "linear": "linear"}[shape]
    return torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, pct_start=warmup, total_steps=total,
                                               anneal_strategy=anneal, div_factor=ONE_CYCLE_DIV,
                                               base_momentum=beta1, max_momentum=BETA1_MAX)


@torch.no_grad()
def _val_loss(cfg: MethodConfig, image_enc: ImageEncoder, touch_enc: TouchEncoder,
              val: tuple[torch.Tensor, ...], labels: torch.Tensor | None,
              prototypes: torch.Tensor | None, batch_size: int) -> float:
    """The loss on the validation episodes, in full batches of the training size, in order."""
    image_enc.eval()
    touch_enc.eval()
    images, touch, target = val
    order = torch.from_numpy(np.random.default_rng([cfg.seed, 1]).permutation(len(images))
                             ).to(images.device)
    images, touch, target = images[order], touch[order], target[order]  # batches mix objects
    if labels is not None:
        labels = labels[order]
    bs = min(batch_size, len(images))
    total, count = 0.0, 0
    for i in range(0, len(images) - bs + 1, bs) if bs >= 2 else range(0):
        z_image, raw = image_enc.forward_normalised(
            image_enc.normalise_image(images[i:i + bs].unsqueeze(1).float()))
        loss, _ = embedding_loss(cfg, z_image, touch_enc(touch[i:i + bs]), raw,
                                 target[i:i + bs], None if labels is None else labels[i:i + bs],
                                 prototypes)
        total, count = total + float(loss), count + 1
    return total / count if count else float("nan")
