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
  with a touch encoder over the whole sequence (50 bins of 10 steps, 1-D convolutions over time)
  instead of the episode average.

Every method's image encoder also regresses the episode's standardised log-touch from the image
(self-supervised: touch is the target, not labels); that head is Table 3's "raw" space. Images
are augmented with small shifts and brightness changes. AdamW with a one-cycle learning rate
over a fixed budget of batches (420 of 256 episodes: 6 epochs of 300 objects x 60 episodes,
whatever the store's size, so training time does not grow with the data), final weights; same
seed, threads and data give identical weights.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from darkdrawer import __version__
from darkdrawer.dataset import EpisodeData
from darkdrawer.evaluate import (
    ProtocolConfig,
    check_pool,
    dataset_summary,
    finish_results,
    novel_episodes,
    paper_splits,
    pool_ps,
    pool_summary,
    table3,
)
from darkdrawer.models import (
    MODELS,
    ImageEncoder,
    TouchEncoder,
    model_spec,
    save_checkpoint,
)
from darkdrawer.progress import progress_bar
from darkdrawer.report import Embedding, write_report
from darkdrawer.train import (
    TrainConfig,
    checkpoint_meta,
    class_labels,
    torch_settings,
    train_object_ids,
)

OBJECTIVES = ("joint", "contrastive")
TOUCH_INPUTS = ("mean", "sequence")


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
    weight_decay: float = 1e-4
    temperature: float = 0.1  # of every softmax over cosine similarities (cosine / T)
    align_weight: float = 1.0  # joint: weight of the image-touch InfoNCE
    raw_weight: float = 0.1  # weight of the raw head's MSE on standardised log-touch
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
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0, got {self.temperature}")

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


# Embedding methods by name (each also has its networks in models.MODELS). The contrastive
# methods use a softer softmax (0.2): without labels, poses of one object compete as negatives.
METHOD_CONFIGS: dict[str, MethodConfig] = {
    "joint": MethodConfig(objective="joint"),
    "contrastive": MethodConfig(objective="contrastive", temperature=0.2),
    "joint-sequence": MethodConfig(objective="joint", touch_input="sequence"),
    "contrastive-sequence": MethodConfig(objective="contrastive", touch_input="sequence",
                                         temperature=0.2),
}
assert set(METHOD_CONFIGS) <= set(MODELS)


def method_config(name: str, **overrides: Any) -> MethodConfig:
    """The registered config of embedding method ``name`` with ``overrides`` (KeyError if none)."""
    if name not in METHOD_CONFIGS:
        raise KeyError(f"unknown embedding method {name!r}; known: {sorted(METHOD_CONFIGS)}")
    cfg = replace(METHOD_CONFIGS[name], **overrides)
    cfg.validate()
    return cfg


def build_encoders(name: str, steps: int) -> tuple[ImageEncoder, TouchEncoder]:
    """Fresh image and touch encoders of method ``name`` for sequences of ``steps`` steps."""
    spec = model_spec(name)
    touch_cfg = spec.f2_config()
    if hasattr(touch_cfg, "bins"):  # a sequence encoder: no more bins than steps
        touch_cfg = replace(touch_cfg, bins=min(touch_cfg.bins, steps))
    return spec.f1(spec.f1_config()), spec.f2(touch_cfg)


def prepare_touch(encoder: TouchEncoder, touch: np.ndarray, idx: np.ndarray,
                  chunk: int = 1024) -> np.ndarray:
    """The encoder's input for episodes ``idx`` of touch (N, T, 19), read chunk by chunk."""
    parts = [encoder.prepare(touch[idx[i:i + chunk]]) for i in range(0, len(idx), chunk)]
    return np.concatenate(parts) if parts else encoder.prepare(touch[:0])


def mean_touch(touch: np.ndarray, idx: np.ndarray, chunk: int = 1024) -> np.ndarray:
    """Episode-averaged touch (n, 19) N of episodes ``idx``, as EpisodeData.mean_touch."""
    parts = [touch[idx[i:i + chunk]].mean(axis=1, dtype=np.float64).astype(np.float32)
             for i in range(0, len(idx), chunk)]
    return np.concatenate(parts) if parts else np.zeros((0, touch.shape[2]), np.float32)


# --------------------------------------------------------------------------- losses


def augment(x: torch.Tensor, gen: torch.Generator, shift: int, brightness: float,
            fill: float) -> torch.Tensor:
    """Standardised images (B, 1, H, W): random shifts of up to ``shift`` px, random gain."""
    b, _, h, w = x.shape
    if shift > 0:
        padded = F.pad(x, (shift,) * 4, value=fill)
        dy = torch.randint(0, 2 * shift + 1, (b,), generator=gen)
        dx = torch.randint(0, 2 * shift + 1, (b,), generator=gen)
        rows = (dy[:, None] + torch.arange(h))[:, :, None].expand(b, h, w)
        cols = (dx[:, None] + torch.arange(w))[:, None, :].expand(b, h, w)
        x = padded[torch.arange(b)[:, None, None], 0, rows, cols].unsqueeze(1)
    if brightness > 0:
        gain = 1.0 + brightness * (2.0 * torch.rand(b, 1, 1, 1, generator=gen) - 1.0)
        x = (x - fill) * gain + fill  # the background stays background
    return x


def info_nce(a: torch.Tensor, b: torch.Tensor, temperature: float) -> torch.Tensor:
    """Symmetric InfoNCE of L2-normalised pairs (B, D), (B, D): row i of a matches row i of b."""
    logits = a @ b.T / temperature
    target = torch.arange(len(a))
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


def train_method(name: str, data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray,
                 cfg: MethodConfig | None = None, progress: bool = True,
                 on_epoch: Callable[[int, ImageEncoder, TouchEncoder], Any] | None = None
                 ) -> tuple[ImageEncoder, TouchEncoder, dict[str, Any]]:
    """Train method ``name``'s encoders on episodes idx_train; encoders (eval mode), history.

    Reads ``data.image`` and ``data.touch`` at idx_train/idx_val; ``data.object`` only when the
    objective is "joint" (the contrastive methods never read a label). ``on_epoch(epoch,
    image_enc, touch_enc)`` is called after every epoch (its results go into the history).
    """
    cfg = cfg or method_config(name)
    cfg.validate()
    with torch_settings(cfg.threads):
        torch.manual_seed(cfg.seed)
        image_enc, touch_enc = build_encoders(name, int(data.touch.shape[1]))
        mean_train = mean_touch(data.touch, idx_train)
        x_touch = torch.from_numpy(prepare_touch(touch_enc, data.touch, idx_train))
        image_enc.fit_normalisation(data.image[idx_train], mean_train)
        touch_enc.fit_normalisation(x_touch.numpy())
        x_image = torch.from_numpy(data.image[idx_train])
        raw_target = image_enc.touch_target(torch.from_numpy(mean_train))
        val = (torch.from_numpy(data.image[idx_val]),
               torch.from_numpy(prepare_touch(touch_enc, data.touch, idx_val)),
               image_enc.touch_target(torch.from_numpy(mean_touch(data.touch, idx_val))))
        labels = prototypes = val_labels = None
        params = [*image_enc.parameters(), *touch_enc.parameters()]
        if cfg.objective == "joint":
            labels = torch.from_numpy(class_labels(data, idx_train))
            val_labels = torch.from_numpy(class_labels(data, idx_val))
            n_classes = len(train_object_ids(data))
            prototypes = nn.Parameter(torch.randn(n_classes, touch_enc.config.embed_dim) * 0.1)
            params.append(prototypes)
        fill = float(image_enc.normalise_image(torch.zeros(1)))
        n, bs = len(idx_train), min(cfg.batch_size, len(idx_train))
        per_epoch = n // bs  # the last partial batch is dropped (InfoNCE wants full batches)
        epochs = cfg.n_epochs(per_epoch)
        opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, pct_start=cfg.warmup,
                                                    total_steps=epochs * per_epoch)
        gen = torch.Generator().manual_seed(cfg.seed)
        hist: dict[str, Any] = {"train_loss": [], "val_loss": [], "epoch_seconds": [],
                                "parts": []}
        bar = progress_bar(range(epochs * per_epoch), desc=name, enabled=progress,
                           unit="batch")
        steps = iter(bar)
        for _ in range(epochs):
            start = time.perf_counter()
            image_enc.train()
            touch_enc.train()
            order = torch.randperm(n, generator=gen)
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
            if on_epoch is not None:
                hist.setdefault("on_epoch", []).append(on_epoch(len(hist["train_loss"]),
                                                                image_enc, touch_enc))
                image_enc.train()
                touch_enc.train()
        bar.close()
    image_enc.eval()
    touch_enc.eval()
    hist.update(epochs_run=epochs, best_epoch=epochs,
                best_val_loss=hist["val_loss"][-1], batches_per_epoch=per_epoch,
                seconds=float(sum(hist["epoch_seconds"])))
    return image_enc, touch_enc, hist


@torch.no_grad()
def _val_loss(cfg: MethodConfig, image_enc: ImageEncoder, touch_enc: TouchEncoder,
              val: tuple[torch.Tensor, ...], labels: torch.Tensor | None,
              prototypes: torch.Tensor | None, batch_size: int) -> float:
    """The loss on the validation episodes, in full batches of the training size, in order."""
    image_enc.eval()
    touch_enc.eval()
    images, touch, target = val
    order = torch.from_numpy(np.random.default_rng([cfg.seed, 1]).permutation(len(images)))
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


# --------------------------------------------------------------------------- evaluation


def class_centroids(embeddings: np.ndarray, labels: np.ndarray, n_classes: int) -> np.ndarray:
    """L2-normalised mean embedding (K, D) of each class (labels (N,) in 0..K-1)."""
    sums = np.zeros((n_classes, embeddings.shape[1]), np.float64)
    np.add.at(sums, labels, embeddings)
    norms = np.linalg.norm(sums, axis=1, keepdims=True)
    return (sums / np.where(norms > 0, norms, 1.0)).astype(np.float32)


def embedding_table1(image_enc: ImageEncoder, touch_enc: TouchEncoder, data: EpisodeData,
                     splits: dict[str, np.ndarray]) -> dict[str, float]:
    """Table 1 in the embedding: test poses of the train objects told apart by the nearest
    class centroid of the training episodes' touch embeddings, from true touch and from images.

    Labels are read here, for evaluation only (never in a contrastive method's training).
    """
    n_classes = len(train_object_ids(data))
    train_emb = touch_enc.embed_prepared(prepare_touch(touch_enc, data.touch, splits["train"]))
    centroids = class_centroids(train_emb, class_labels(data, splits["train"]), n_classes)
    test = splits["test"]
    labels = class_labels(data, test)
    truth = touch_enc.embed_prepared(prepare_touch(touch_enc, data.touch, test))
    image = image_enc.embed(data.image[test])
    return {"ground_truth_haptics": float(((truth @ centroids.T).argmax(1) == labels).mean()),
            "predicted_haptics": float(((image @ centroids.T).argmax(1) == labels).mean())}


def embedding_spaces(image_enc: ImageEncoder, touch_enc: TouchEncoder, pool: EpisodeData,
                     flat: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Table 3's spaces over the pool's episodes ``flat``: name -> (templates, queries).

    raw: true standardised log-touch against the image's raw-head prediction; embedded: touch
    embeddings against image embeddings; touch_to_touch: touch embeddings as queries too (the
    ceiling a perfect image encoder would reach with true-touch queries; not in the paper).
    """
    truth = mean_touch(pool.touch, flat)
    touch_emb = touch_enc.embed_prepared(prepare_touch(touch_enc, pool.touch, flat))
    image_emb, raw = image_enc.encode(pool.image[flat])
    with torch.no_grad():
        raw_truth = image_enc.touch_target(torch.from_numpy(truth)).numpy()
    return {"raw": (raw_truth, raw), "embedded": (touch_emb, image_emb),
            "touch_to_touch": (touch_emb, touch_emb)}


def evaluate_method(image_enc: ImageEncoder, touch_enc: TouchEncoder, data: EpisodeData,
                    splits: dict[str, np.ndarray], pool: EpisodeData, protocol: ProtocolConfig,
                    progress: bool = True) -> dict[str, Any]:
    """Tables 1 and 3 of trained encoders (Table 3 on the pool's novel objects, the paper's
    protocol and draws): {"table1": ..., "table3": ...}."""
    flat, counts = novel_episodes(pool, protocol.n_templates)
    t1 = embedding_table1(image_enc, touch_enc, data, splits)
    t3 = table3(embedding_spaces(image_enc, touch_enc, pool, flat), counts,
                ps=pool_ps(pool, protocol), n_trials=protocol.n_trials,
                n_queries=protocol.n_queries, n_templates=protocol.n_templates, k=protocol.k,
                seed=protocol.seed, draw=protocol.draw, progress=progress)
    return {"table1": t1, "table3": t3}


def run_method(name: str, data: EpisodeData, cfg: TrainConfig | None,
               out_dir: str | os.PathLike, quick: bool = False, progress: bool = True, *,
               protocol: ProtocolConfig | None = None, novel: EpisodeData | None = None,
               train_set: str | None = None, novel_set: str | None = None,
               method_cfg: MethodConfig | None = None) -> dict[str, Any]:
    """Train embedding method ``name`` on the train objects of ``data``, run Tables 1 and 3
    (on ``novel``'s novel objects when given), write checkpoint/, results.json, report.md."""
    protocol = protocol or ProtocolConfig()
    mcfg = method_cfg or method_config(name)
    if cfg is not None:  # the run's seed and threads
        mcfg = replace(mcfg, seed=cfg.seed, threads=cfg.threads)
    if quick:
        mcfg, protocol = mcfg.quick(), protocol.quick()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    pool = check_pool(data, novel)
    splits = paper_splits(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)
    image_enc, touch_enc, hist = train_method(name, data, splits["train"], splits["val"], mcfg,
                                              progress)
    timing = {"train": time.perf_counter() - clock}
    mark = time.perf_counter()
    with torch_settings(mcfg.threads):
        tables = evaluate_method(image_enc, touch_enc, data, splits, pool, protocol, progress)
        flat, _ = _pca_rows(pool, protocol.seed)
        embedding = Embedding(
            features=touch_enc.embed_prepared(prepare_touch(touch_enc, pool.touch, flat)),
            labels=pool.object[flat], names=tuple(pool.object_names)) if len(flat) else None
    timing["evaluate"] = time.perf_counter() - mark
    meta = checkpoint_meta(data, cfg or _train_config(mcfg), protocol=asdict(protocol),
                           method_config=mcfg.to_dict())
    ckpt_dir = save_checkpoint(out_dir / "checkpoint", image_enc, touch_enc, meta, method=name)
    n_classes = len(train_object_ids(data))
    results: dict[str, Any] = {
        "method": name,
        **tables,
        "chance": {"table1": 1.0 / n_classes},
        "training": {"embedding": {k: hist[k] for k in ("epochs_run", "best_epoch",
                                                        "best_val_loss", "seconds")}
                     | {"seconds_per_epoch": float(np.mean(hist["epoch_seconds"])),
                        "final_train_loss": hist["train_loss"][-1]}},
        "config": {"method": name, "quick": quick, "method_config": mcfg.to_dict(),
                   "protocol": asdict(protocol), "package_version": __version__},
        "dataset": {**dataset_summary(data, splits), "object_set": train_set},
        "novel_pool": pool_summary(pool, protocol.n_templates, novel_set, novel is not None),
        "checkpoint": str(ckpt_dir),
    }
    results = finish_results(results, timing, clock, out_dir)
    write_report(results, out_dir, {"embedding": hist}, embedding=embedding)
    return results


def _pca_rows(pool: EpisodeData, seed: int, per_object: int = 100) -> tuple[np.ndarray, int]:
    """Up to per_object random episodes of each novel object of the pool (for the PCA plot)."""
    rng = np.random.default_rng([seed, 7])
    novel = [i for i, s in enumerate(pool.object_splits) if s == "novel"]
    picked = [rng.permutation(np.flatnonzero(pool.object == o))[:per_object] for o in novel]
    rows = np.concatenate(picked).astype(np.int64) if picked else np.zeros(0, np.int64)
    return rows, len(novel)


def _train_config(mcfg: MethodConfig) -> TrainConfig:
    return TrainConfig(seed=mcfg.seed, threads=mcfg.threads)
