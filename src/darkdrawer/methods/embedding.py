"""Methods beyond the paper: an image encoder and a touch encoder trained into one space.

Query images and touch templates of Table 3 are compared in a shared embedding (64 values,
L2-normalised; Euclidean distance there is a monotone function of cosine similarity):

- ``joint``: both encoders trained together, with labels. Identification loss on both branches
  (one cosine classifier, prototypes shared by image and touch) plus an alignment loss: the
  symmetric InfoNCE between the image and the touch of the same episode, so that an image lands
  on the touch embedding of its object.
- ``contrastive``: self-supervised, no object labels anywhere in training: the symmetric
  InfoNCE between the image of episode i and the touch of episode i, other episodes of the
  batch being the negatives (with many training objects, few of them are the same object).
- ``<objective>-sequence`` (``joint-sequence``, ``contrastive-sequence``): the same objective
  with a touch encoder over the whole sequence (time bins, 1-D convolutions over time)
  instead of the episode average.

Every method's image encoder also regresses the episode's standardised touch features from the
image (self-supervised: touch is the target, not labels); that head is Table 3's "raw" space.
Images are augmented with small shifts and brightness changes. AdamW with a one-cycle learning
rate over a fixed budget of batches (420 of 256 episodes: 6 epochs of 300 objects x 60
episodes, whatever the store's size, so training time does not grow with the data), final
weights; same seed, threads and data give identical weights.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.methods.base import Description, Method, Model, mean_touch
from darkdrawer.methods.checkpoint import build_network
from darkdrawer.methods.encoders import (
    EMBED_DIM,
    ImageEncoder,
    ImageEncoderConfig,
    SequenceTouchEncoder,
    SequenceTouchEncoderConfig,
    TouchEncoder,
    TouchEncoderConfig,
    check_transform,
    image_channels,
)
from darkdrawer.methods.networks import module_device
from darkdrawer.methods.protocol import (
    RunSettings,
    class_labels,
    train_object_ids,
)
from darkdrawer.methods.training import current_device, torch_settings
from darkdrawer.progress import progress_bar

OBJECTIVES = ("joint", "contrastive")
TOUCH_INPUTS = ("mean", "sequence")
# the learning rate after the warm-up: one-cycle's cosine or linear fall to ~0, or held at the peak
SCHEDULES = ("cosine", "linear", "constant")
ONE_CYCLE_DIV = 25.0  # the warm-up starts at peak / this (torch's OneCycleLR default)
BETA1_MAX = 0.95  # one-cycle's beta1 where the rate is lowest (torch's default; 0.85 at the peak)


@dataclass(frozen=True)
class MethodConfig:
    """How an embedding method is trained: objective, touch input, optimiser, augmentation."""

    objective: str = "contrastive"  # "joint" (labels) or "contrastive" (no labels)
    touch_input: str = "mean"  # "mean" (episode average) or "sequence" (binned, 1-D convs)
    steps: int = 420  # optimiser steps (batches of 256) in all, whatever the dataset size
    epochs: int | None = None  # when set, this many epochs instead of ``steps``
    batch_size: int = 256
    lr: float = 2e-3  # peak of the one-cycle schedule (AdamW)
    warmup: float = 0.15  # fraction of the steps spent rising to the peak
    schedule: str = "cosine"  # the learning rate after the warm-up (SCHEDULES)
    weight_decay: float = 1e-4
    beta1: float = 0.85  # AdamW's first-moment decay at the peak (one-cycle: up to BETA1_MAX)
    beta2: float = 0.999  # AdamW's second-moment decay
    temperature: float = 0.1  # of every softmax over cosine similarities (cosine / T)
    align_weight: float = 1.0  # joint: weight of the image-touch InfoNCE
    raw_weight: float = 0.1  # weight of the raw head's MSE on standardised touch features
    touch_transform: str = "log"  # touch features: "log" (log(1 + F / 1 N)) or "linear" (F)
    width: float = 1.0  # every encoder's channels and hidden widths, times this
    bins: int = 50  # the sequence encoder's time bins (500 steps: 10 each); unused by "mean"
    embed_dim: int = EMBED_DIM  # values of the shared embedding
    image_layers: int = 4  # the image encoder's stride-2 convolutions (64 px -> 4 px)
    image_kernel: int = 3  # the image encoder's convolution kernel, px (odd)
    kernel_size: int = 5  # the sequence encoder's 1-D kernel, in bins (odd); unused by "mean"
    sequence_stride: int = 2  # the stride of its second and third convolutions (the first: 1)
    shift_px: int = 4  # image augmentation: random shift of up to this many pixels
    brightness: float = 0.2  # image augmentation: gain drawn from 1 +- this
    seed: int = 0
    threads: int = 2

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, not {self.objective!r}")
        if self.touch_input not in TOUCH_INPUTS:
            raise ValueError(f"touch_input must be one of {TOUCH_INPUTS}, not "
                             f"{self.touch_input!r}")
        if self.steps < 1 or (self.epochs is not None and self.epochs < 1) \
                or self.batch_size < 2:
            raise ValueError("steps and epochs must be >= 1 and batch_size >= 2")
        if not 0 <= self.warmup < 1:
            raise ValueError(f"warmup must be a fraction in [0, 1), got {self.warmup}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, not {self.schedule!r}")
        if not (0 <= self.beta1 <= BETA1_MAX and 0 <= self.beta2 < 1):
            raise ValueError(f"beta1 must be in [0, {BETA1_MAX}] and beta2 in [0, 1), got "
                             f"{self.beta1}, {self.beta2}")
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0, got {self.temperature}")
        check_transform(self.touch_transform)
        if not (isinstance(self.width, int | float) and self.width > 0):
            raise ValueError(f"width must be a number > 0, got {self.width!r}")
        if not (isinstance(self.bins, int) and self.bins >= 1):
            raise ValueError(f"bins must be an integer >= 1, got {self.bins!r}")
        if not (isinstance(self.embed_dim, int) and self.embed_dim >= 2):
            raise ValueError(f"embed_dim must be an integer >= 2, got {self.embed_dim!r}")
        if not (isinstance(self.image_layers, int) and 1 <= self.image_layers <= 6):
            raise ValueError(f"image_layers must be an integer from 1 to 6 (64 px halved each "
                             f"time), got {self.image_layers!r}")
        if not (isinstance(self.sequence_stride, int) and self.sequence_stride >= 1):
            raise ValueError(f"sequence_stride must be an integer >= 1, got "
                             f"{self.sequence_stride!r}")
        for name in ("kernel_size", "image_kernel"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1 and value % 2 == 1):
                raise ValueError(f"{name} must be an odd integer >= 1, got {value!r}")

    def quick(self) -> MethodConfig:
        """Two epochs only, for smoke runs."""
        return replace(self, epochs=min(self.epochs or 2, 2))

    def n_epochs(self, batches_per_epoch: int) -> int:
        """Epochs to train: ``epochs``, or as many as ``steps`` batches fill (at least one)."""
        if self.epochs is not None:
            return self.epochs
        return max(1, -(-self.steps // max(batches_per_epoch, 1)))

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict."""
        return asdict(self)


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




# --------------------------------------------------------------------------- the methods

TOUCH_ENCODERS = {"mean": (TouchEncoder, TouchEncoderConfig),
                  "sequence": (SequenceTouchEncoder, SequenceTouchEncoderConfig)}


def class_centroids(embeddings: np.ndarray, labels: np.ndarray, n_classes: int) -> np.ndarray:
    """L2-normalised mean embedding (K, D) of each class (labels (N,) in 0..K-1)."""
    sums = np.zeros((n_classes, embeddings.shape[1]), np.float64)
    np.add.at(sums, labels, embeddings)
    norms = np.linalg.norm(sums, axis=1, keepdims=True)
    return (sums / np.where(norms > 0, norms, 1.0)).astype(np.float32)


class EmbeddingModel(Model):
    """Trained encoders: images and explored touch land in one L2-normalised space."""

    def __init__(self, method: Method, f1: ImageEncoder, f2: TouchEncoder,
                 config: dict[str, Any]):
        self.method, self.f1, self.f2, self.config = method, f1, f2, config

    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """The raw head's episode-averaged touch of images (N, 64, 64) uint8: (N, 19) N."""
        return self.f1.predict_touch(images)

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Image embeddings: (N, 64, 64) uint8 -> (N, D) L2-normalised."""
        return self.f1.embed(images)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Touch embeddings of the average or the binned sequence: (N, T, 19) N -> (N, D)."""
        return self.f2.embed(touch)

    def raw_query(self, images: np.ndarray) -> np.ndarray:
        """The raw head's standardised touch features: (N, 64, 64) uint8 -> (N, 19)."""
        return self.f1.encode(images)[1]

    def raw_touch(self, touch: np.ndarray) -> np.ndarray:
        """True standardised touch features of the averaged touch: (N, T, 19) N -> (N, 19)."""
        with torch.no_grad():
            return self.f1.touch_target(torch.from_numpy(mean_touch(touch)).to(
                module_device(self.f1))).cpu().numpy()

    def classify(self, data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Classes of the test episodes by the nearest class centroid of the training episodes'
        touch embeddings, from true touch and from images.

        Labels are read here, for evaluation only (never in a contrastive method's training).
        """
        n_classes = len(train_object_ids(data))
        train = self.f2.embed_prepared(prepare_touch(self.f2, data.touch, splits["train"]))
        centroids = class_centroids(train, class_labels(data, splits["train"]), n_classes)
        test = splits["test"]
        truth = self.f2.embed_prepared(prepare_touch(self.f2, data.touch, test))
        image = self.f1.embed(data.image[test])
        return {"ground_truth_haptics": (truth @ centroids.T).argmax(1),
                "predicted_haptics": (image @ centroids.T).argmax(1)}


def _widened(config: Any, width: float) -> Any:
    """An encoder config with its ``conv_channels`` and ``hidden`` widths times ``width``."""
    def scaled(value: int | tuple[int, ...]) -> int | tuple[int, ...]:
        if isinstance(value, tuple):
            return tuple(max(1, round(v * width)) for v in value)
        return max(1, round(value * width))

    return replace(config, **{name: scaled(getattr(config, name))
                              for name in ("conv_channels", "hidden") if hasattr(config, name)})


class EmbeddingMethod(Method):
    """An image encoder and a touch encoder trained into one space under a MethodConfig."""

    search_space = (("temperature", (0.1, 0.2)), ("lr", (1e-3, 2e-3)))

    def __init__(self, name: str, config: MethodConfig, description: Description):
        config.validate()
        self.name, self.method_config, self.description = name, config, description

    def variant(self, overrides: dict[str, Any]) -> EmbeddingMethod:
        """This method with ``overrides`` of its MethodConfig fields."""
        return EmbeddingMethod(self.name, replace(self.method_config, **overrides),
                               self.description)

    def config(self, settings: RunSettings) -> MethodConfig:
        """The training config of a run: this method's, with the run's seed, threads, profile."""
        cfg = replace(self.method_config, seed=settings.seed, threads=settings.threads)
        return cfg.quick() if settings.quick else cfg

    def encoders(self, steps: int) -> tuple[ImageEncoder, TouchEncoder]:
        """Fresh image and touch encoders for touch sequences of ``steps`` steps."""
        cfg = self.method_config
        cls, cfg_cls = TOUCH_ENCODERS[cfg.touch_input]
        touch_cfg = _widened(cfg_cls(touch_transform=cfg.touch_transform,
                                     embed_dim=cfg.embed_dim), cfg.width)
        if hasattr(touch_cfg, "bins"):  # a sequence encoder: no more bins than steps
            touch_cfg = replace(touch_cfg, bins=min(cfg.bins, steps), kernel_size=cfg.kernel_size,
                                strides=(1, cfg.sequence_stride, cfg.sequence_stride))
        image_cfg = _widened(ImageEncoderConfig(
            conv_channels=image_channels(cfg.image_layers), kernel_size=cfg.image_kernel,
            embed_dim=cfg.embed_dim, touch_transform=cfg.touch_transform), cfg.width)
        return ImageEncoder(image_cfg), cls(touch_cfg)

    def train(self, data: EpisodeData, splits: dict[str, np.ndarray], settings: RunSettings,
              progress: bool = True) -> tuple[EmbeddingModel, dict[str, dict]]:
        """Train both encoders together: the model and its history ("embedding")."""
        cfg = self.config(settings)
        with torch_settings(cfg.threads):
            torch.manual_seed(cfg.seed)
            image_enc, touch_enc = self.encoders(int(data.touch.shape[1]))
            hist = train_encoders(image_enc, touch_enc, cfg, data, splits["train"], splits["val"],
                                  progress, desc=self.name)
        model = EmbeddingModel(self, image_enc, touch_enc, {"method_config": cfg.to_dict()})
        return model, {"embedding": hist}

    def build(self, config: dict[str, Any], directory: Path) -> EmbeddingModel:
        """Untrained encoders shaped as in a checkpoint's config."""
        f1 = build_network(config, "f1", ImageEncoder, ImageEncoderConfig, directory)
        f2 = build_network(config, "f2", *TOUCH_ENCODERS[self.method_config.touch_input],
                           directory)
        kept = {k: config[k] for k in ("method_config",) if k in config}
        return EmbeddingModel(self, f1, f2, kept)


_SHARED = ("The image encoder's embedding of the query against the touch encoder's "
           "embedding of explored touch, in one L2-normalised space.")
_TABLE1 = ("Nearest class centroid of the training episodes' touch embeddings (labels used for "
           "this evaluation only), from true touch and from the image.")
_TABLE3 = ("Templates are the touch of three episodes per object, queries images of other "
           "episodes. Raw space: standardised log-touch, true against the image encoder's raw "
           "head; embedded space: touch embeddings against image embeddings (L2-normalised).")
_FIGURES = (("training_curves.png", "Training and validation loss of the embedding method"),
            ("embedded_pca.png", "Touch embeddings of novel objects (shared space), first two "
                                 "principal components"))


def _describe(summary: str, label_free: bool) -> Description:
    return Description(kind="method", summary=f"{summary} {_SHARED}", table1=_TABLE1,
                       table3=_TABLE3, figures=_FIGURES, label_free=label_free)


# Defaults: the settings `reproduce --select-on` chose on the validation pool procedural-val:100
# (15 episodes each) for training on procedural:1200 (15 episodes each), over the declared grid
# temperature {0.1, 0.2} x lr {1e-3, 2e-3}: a softmax temperature of 0.2 for every method, the
# higher peak learning rate (MethodConfig's 2e-3) for all but contrastive-sequence. Then, for
# joint-sequence, each of the budget, the touch transform with the bins, the width and the
# training set searched in turn from these on 40 out-of-family meshes (random-val40), then the
# image shifts and the alignment weight from their combination: 100 bins, the rest as it was;
# contrastive-sequence's bins searched the same way: 100 too.
SELECTED_TEMPERATURE = 0.2
SELECTED_BINS = 100  # both sequence methods' time bins
# joint-sequence's other settings, each searched from the above on random-val40 (two values
# beside the registered one); the best point evaluated, the winners' combination included,
# changes only the warm-up (0.15 -> 0.05); nothing searched from there (batch size, image
# kernel, sequence stride, betas, schedule) beat it. The warm-up then tried on the other three
# the same way (0.05 against 0.15): joint and contrastive take 0.05, contrastive-sequence
# keeps 0.15
SELECTED_WARMUP = 0.05
METHODS = (
    EmbeddingMethod("joint", MethodConfig(objective="joint", temperature=SELECTED_TEMPERATURE,
                                          warmup=SELECTED_WARMUP),
                    _describe("Both encoders trained together with labels: identification on "
                              "both branches and image-touch InfoNCE; averaged touch.", False)),
    EmbeddingMethod("contrastive", MethodConfig(objective="contrastive",
                                                temperature=SELECTED_TEMPERATURE,
                                                warmup=SELECTED_WARMUP),
                    _describe("Self-supervised image-touch InfoNCE, no labels; averaged touch.",
                              True)),
    EmbeddingMethod("joint-sequence", MethodConfig(objective="joint", touch_input="sequence",
                                                   temperature=SELECTED_TEMPERATURE,
                                                   bins=SELECTED_BINS, warmup=SELECTED_WARMUP),
                    _describe("As joint, with a 1-D convolutional encoder over the whole touch "
                              "sequence.", False)),
    EmbeddingMethod("contrastive-sequence", MethodConfig(
        objective="contrastive", touch_input="sequence", temperature=SELECTED_TEMPERATURE,
        lr=1e-3, bins=SELECTED_BINS),
        _describe("As contrastive, with a 1-D convolutional encoder over the whole touch "
                  "sequence.", True)),
)
