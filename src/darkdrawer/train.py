"""Training of f1 (image -> episode-averaged touch) and f2 (touch -> object), deterministic on CPU.

Both use Adam at the paper's learning rate 1e-4, keep the weights of the epoch with the lowest
validation loss and stop when it has not improved for ``patience`` epochs. Same seed, same
threads, same data: identical weights.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import torch
from torch import nn

from darkdrawer.dataset import EpisodeData
from darkdrawer.models import model_spec
from darkdrawer.progress import progress_bar

F2_THREADS = 1  # f2 is tiny: one thread is faster, and immune to oversubscribed cores


@dataclass(frozen=True)
class TrainConfig:
    """How f1 and f2 are trained: epochs, batches, learning rate, early stopping, seed."""

    seed: int = 0
    threads: int = 2  # torch intra-op threads
    lr: float = 1e-4  # Adam, as the paper
    f1_epochs: int = 40  # at most; about 12 s per epoch on 4400 images with 2 threads
    f2_epochs: int = 400  # at most; about 0.1 s per epoch on 4400 episodes
    f1_batch_size: int = 64
    f2_batch_size: int = 64
    f1_patience: int = 8  # epochs without a better validation loss before stopping; 0: never
    f2_patience: int = 40
    touch_scale: float | None = None  # f1 target scale; None: 0.9 / q99.5 |z| of targets
    eval_batch_size: int = 512

    def quick(self) -> TrainConfig:
        """A few epochs only, for smoke runs and demos on small datasets."""
        return replace(self, f1_epochs=min(self.f1_epochs, 8), f2_epochs=min(self.f2_epochs, 150),
                       f1_patience=0, f2_patience=0)

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict."""
        return asdict(self)


@contextlib.contextmanager
def torch_settings(threads: int) -> Iterator[None]:
    """Use ``threads`` torch threads and deterministic algorithms inside the block."""
    old_threads = torch.get_num_threads()
    old_det = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.set_num_threads(old_threads)
        torch.use_deterministic_algorithms(old_det)


def train_object_ids(data: EpisodeData) -> np.ndarray:
    """Object indices of the "train" objects in class order (K,): class c is object ids[c]."""
    return np.array([i for i, s in enumerate(data.object_splits) if s == "train"], dtype=np.int64)


def class_labels(data: EpisodeData, idx: np.ndarray) -> np.ndarray:
    """f2 class labels (n,) int64 of episodes ``idx``; ValueError if one is a novel object."""
    lookup = np.full(len(data.object_names), -1, dtype=np.int64)
    ids = train_object_ids(data)
    lookup[ids] = np.arange(len(ids))
    labels = lookup[data.object[idx]]
    if (labels < 0).any():
        raise ValueError("f2 is trained on 'train' objects only; some episodes are of novel ones")
    return labels


def _fit(model: nn.Module, x_train: torch.Tensor, y_train: torch.Tensor, x_val: torch.Tensor,
         y_val: torch.Tensor, *, loss_fn: Callable, prepare: Callable, epochs: int,
         batch_size: int, patience: int, cfg: TrainConfig, desc: str, progress: bool,
         accuracy: bool) -> dict[str, Any]:
    """Adam on mini-batches, validation after every epoch, best weights kept; the history."""
    gen = torch.Generator().manual_seed(cfg.seed)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    hist: dict[str, Any] = {"train_loss": [], "val_loss": [], "epoch_seconds": []}
    if accuracy:
        hist.update(train_acc=[], val_acc=[])
    best, best_state, best_epoch, stale = float("inf"), None, 0, 0
    n = len(x_train)
    bar = progress_bar(range(epochs), desc=desc, enabled=progress, unit="epoch")
    for epoch in bar:
        start = time.perf_counter()
        model.train()
        order = torch.randperm(n, generator=gen)
        loss_sum, correct = 0.0, 0
        for i in range(0, n, batch_size):
            batch = order[i:i + batch_size]
            out = model(prepare(x_train[batch]))
            loss = loss_fn(out, y_train[batch])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            loss_sum += loss.item() * len(batch)
            if accuracy:
                correct += int((out.argmax(1) == y_train[batch]).sum())
        val_loss, val_correct = _evaluate(model, x_val, y_val, loss_fn=loss_fn, prepare=prepare,
                                          batch_size=cfg.eval_batch_size)
        hist["train_loss"].append(loss_sum / n)
        hist["val_loss"].append(val_loss)
        if accuracy:
            hist["train_acc"].append(correct / n)
            hist["val_acc"].append(val_correct / max(len(x_val), 1))
        hist["epoch_seconds"].append(time.perf_counter() - start)
        if val_loss < best:
            best, best_epoch, stale = val_loss, epoch + 1, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
        bar.set_postfix(train=f"{loss_sum / n:.4g}", val=f"{val_loss:.4g}", best=best_epoch,
                        refresh=False)
        if patience and stale >= patience:
            break
    bar.close()
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    hist.update(best_epoch=best_epoch, best_val_loss=best, epochs_run=len(hist["train_loss"]),
                stopped_early=len(hist["train_loss"]) < epochs,
                seconds=float(sum(hist["epoch_seconds"])))
    return hist


@torch.no_grad()
def _evaluate(model: nn.Module, x: torch.Tensor, y: torch.Tensor, *, loss_fn: Callable,
              prepare: Callable, batch_size: int) -> tuple[float, int]:
    model.eval()
    loss_sum, correct = 0.0, 0
    for i in range(0, len(x), batch_size):
        out = model(prepare(x[i:i + batch_size]))
        target = y[i:i + batch_size]
        loss_sum += float(loss_fn(out, target)) * len(target)
        if target.dtype == torch.int64:
            correct += int((out.argmax(1) == target).sum())
    return (loss_sum / len(x) if len(x) else float("nan")), correct


def train_f1(data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray, cfg: TrainConfig,
             progress: bool = True, *, method: str = "paper") -> tuple[nn.Module, dict]:
    """Train f1 on images -> episode-averaged touch (MSE on normalised targets); model, history."""
    touch = data.mean_touch()
    with torch_settings(cfg.threads):
        torch.manual_seed(cfg.seed)
        model = model_spec(method).f1()
        model.fit_normalisation(data.image[idx_train], touch[idx_train], scale=cfg.touch_scale)
        with torch.no_grad():
            y_train = model.touch_to_target(torch.from_numpy(touch[idx_train]))
            y_val = model.touch_to_target(torch.from_numpy(touch[idx_val]))
        hist = _fit(model, torch.from_numpy(data.image[idx_train]), y_train,
                    torch.from_numpy(data.image[idx_val]), y_val,
                    loss_fn=nn.functional.mse_loss, prepare=lambda x: x.unsqueeze(1).float(),
                    epochs=cfg.f1_epochs, batch_size=cfg.f1_batch_size,
                    patience=cfg.f1_patience, cfg=cfg, desc="f1", progress=progress,
                    accuracy=False)
    hist["touch_scale"] = float(model.touch_scale)
    return model, hist


def train_f2(data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray, cfg: TrainConfig,
             steps: int | None = None, progress: bool = True, *,
             method: str = "paper") -> tuple[nn.Module, dict]:
    """Train f2 on touch averaged over the first ``steps`` steps -> train object; model, history."""
    touch = data.mean_touch(steps)
    y_train = torch.from_numpy(class_labels(data, idx_train))
    y_val = torch.from_numpy(class_labels(data, idx_val))
    spec = model_spec(method)
    with torch_settings(F2_THREADS):
        torch.manual_seed(cfg.seed)
        model = spec.f2(spec.f2_config(n_touch=touch.shape[1],
                                       n_classes=len(train_object_ids(data))))
        model.fit_normalisation(touch[idx_train])
        hist = _fit(model, torch.from_numpy(touch[idx_train]), y_train,
                    torch.from_numpy(touch[idx_val]), y_val,
                    loss_fn=nn.functional.cross_entropy, prepare=lambda x: x,
                    epochs=cfg.f2_epochs, batch_size=cfg.f2_batch_size,
                    patience=cfg.f2_patience, cfg=cfg,
                    desc="f2" if steps is None else f"f2 ({steps} steps)", progress=progress,
                    accuracy=True)
    hist["steps"] = steps if steps is not None else int(data.touch.shape[1])
    return model, hist


def checkpoint_meta(data: EpisodeData, cfg: TrainConfig, **extra: Any) -> dict[str, Any]:
    """The dataset identity and training config a checkpoint of models trained on ``data`` holds."""
    ids = train_object_ids(data)
    return {
        "object_names": list(data.object_names),
        "object_splits": list(data.object_splits),
        "object_set_hash": data.object_set_hash,
        "sensor_names": list(data.sensor_names),
        "hand_hash": data.hand_hash,
        "f2_classes": [data.object_names[i] for i in ids],
        "train_config": cfg.to_dict(),
        **extra,
    }
