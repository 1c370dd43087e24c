"""The paper's method: f1 (image -> episode-averaged touch), f2 (touch -> object), Table 2.

Training as published: Adam at lr 1e-4, batches of 64, the weights of the best validation epoch
(``TrainConfig``). Table 1 is f2's accuracy on test poses of the train objects from true touch
and from f1's touch predicted from the image; Table 2 trains one f2 per exploration length L on
touch averaged over the first L steps. For Table 3 and the drawer, a query image's embedding is
f2's last hidden layer ("embedded haptics") of f1's predicted touch, explored touch's is f2's
of the averaged touch; the raw space is touch standardised by f2's input statistics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from darkdrawer import processes
from darkdrawer.dataset.store import EpisodeData
from darkdrawer.methods.base import Description, Method, Model, mean_touch
from darkdrawer.methods.checkpoint import build_network
from darkdrawer.methods.networks import module_device
from darkdrawer.methods.paper_networks import F1, F2, F1Config, F2Config
from darkdrawer.methods.protocol import (
    PAPER_LENGTHS,
    ProtocolConfig,
    RunSettings,
    class_labels,
    train_object_ids,
)
from darkdrawer.methods.training import fit, torch_settings
from darkdrawer.progress import progress as progress_bar

F2_THREADS = 1  # f2 is tiny: one thread is faster, and immune to oversubscribed cores


@dataclass(frozen=True)
class TrainConfig:
    """How f1 and f2 are trained: epochs, batches, learning rate, early stopping, seed."""

    seed: int = 0
    threads: int = 2  # torch intra-op threads
    lr: float = 1e-4  # Adam, as the paper
    f1_epochs: int = 40  # at most; ~7 s an epoch on 4400 images, 2 quiet threads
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


def train_f1(data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray, cfg: TrainConfig,
             progress: bool = True) -> tuple[nn.Module, dict]:
    """Train f1 on images -> episode-averaged touch (MSE on normalised targets); model, history."""
    touch = data.mean_touch()
    with torch_settings(cfg.threads):
        torch.manual_seed(cfg.seed)
        model = F1()
        model.fit_normalisation(data.image[idx_train], touch[idx_train], scale=cfg.touch_scale)
        with torch.no_grad():
            y_train = model.touch_to_target(torch.from_numpy(touch[idx_train]))
            y_val = model.touch_to_target(torch.from_numpy(touch[idx_val]))
        hist = fit(model, torch.from_numpy(data.image[idx_train]), y_train,
                    torch.from_numpy(data.image[idx_val]), y_val,
                    loss_fn=nn.functional.mse_loss, prepare=lambda x: x.unsqueeze(1).float(),
                    epochs=cfg.f1_epochs, batch_size=cfg.f1_batch_size,
                    patience=cfg.f1_patience, seed=cfg.seed, lr=cfg.lr, desc="f1",
                    progress=progress, accuracy=False, eval_batch_size=cfg.eval_batch_size)
    hist["touch_scale"] = float(model.touch_scale)
    return model, hist


def train_f2(data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray, cfg: TrainConfig,
             steps: int | None = None, progress: bool = True) -> tuple[nn.Module, dict]:
    """Train f2 on touch averaged over the first ``steps`` steps -> train object; model, history."""
    return _fit_f2(_f2_inputs(data, idx_train, idx_val, steps), cfg, steps, progress)


def _f2_inputs(data: EpisodeData, idx_train: np.ndarray, idx_val: np.ndarray,
               steps: int | None) -> tuple:
    """What f2 trains on: mean touch (n, 19) and class labels (n,) of the train and validation
    episodes, the number of classes and the steps averaged over."""
    touch = data.mean_touch(steps)
    return (touch[idx_train], class_labels(data, idx_train), touch[idx_val],
            class_labels(data, idx_val), len(train_object_ids(data)),
            steps if steps is not None else int(data.touch.shape[1]))


def _fit_f2(inputs: tuple, cfg: TrainConfig, steps: int | None,
            progress: bool) -> tuple[nn.Module, dict]:
    """f2 trained on ``inputs`` (_f2_inputs) on F2_THREADS threads: model, history."""
    x_train, y_train, x_val, y_val, n_classes, n_steps = inputs
    with torch_settings(F2_THREADS):
        torch.manual_seed(cfg.seed)
        model = F2(F2Config(n_touch=x_train.shape[1], n_classes=n_classes))
        model.fit_normalisation(x_train)
        hist = fit(model, torch.from_numpy(x_train), torch.from_numpy(y_train),
                   torch.from_numpy(x_val), torch.from_numpy(y_val),
                   loss_fn=nn.functional.cross_entropy, prepare=lambda x: x,
                   epochs=cfg.f2_epochs, batch_size=cfg.f2_batch_size,
                   patience=cfg.f2_patience, seed=cfg.seed, lr=cfg.lr,
                   desc="f2" if steps is None else f"f2 ({steps} steps)", progress=progress,
                   accuracy=True, eval_batch_size=cfg.eval_batch_size)
    hist["steps"] = n_steps
    return model, hist


def _f2_task(task: tuple) -> tuple[nn.Module, dict]:
    """One of Table 2's f2s trained in a worker process: model, history."""
    inputs, cfg, steps = task
    return _fit_f2(inputs, cfg, steps, progress=False)


@torch.no_grad()
def _batched(fn: Callable[[torch.Tensor], torch.Tensor], x: np.ndarray, module: nn.Module,
             batch_size: int = 4096) -> np.ndarray:
    """``fn`` of ``module`` over x in batches, on the module's device; numpy out."""
    device = module_device(module)
    out = [fn(torch.from_numpy(np.ascontiguousarray(x[i:i + batch_size])).to(device)).cpu()
           for i in range(0, len(x), batch_size)]
    return torch.cat(out).numpy()


def predict_classes(f2: nn.Module, touch: np.ndarray) -> np.ndarray:
    """f2's class for each touch vector (N, 19) N: (N,) int64."""
    f2.eval()
    return _batched(lambda t: f2(t).argmax(1), touch.astype(np.float32), f2)


def embed(f2: nn.Module, touch: np.ndarray) -> np.ndarray:
    """Embedded haptics of touch (N, 19) N: (N, 250) float32."""
    f2.eval()
    return _batched(f2.embed, touch.astype(np.float32), f2)


def normalised_touch(f2: nn.Module, touch: np.ndarray) -> np.ndarray:
    """Touch (N, 19) N standardised by f2's input statistics: (N, 19) float32 (Table 3 raw)."""
    return _batched(f2.normalise, touch.astype(np.float32), f2)


def table2(data: EpisodeData, splits: dict[str, np.ndarray], cfg: TrainConfig,
           lengths: tuple[int, ...] = PAPER_LENGTHS, *, trained: dict[int, nn.Module] | None = None,
           progress: bool = True, workers: int | None = None) -> tuple[dict, dict]:
    """One f2 per length L (clipped to T) -> test accuracies by str(L), and histories; the f2s
    train in ``workers`` processes (None: one per core; 1: here)."""
    n_steps = int(data.touch.shape[1])
    models = dict(trained or {})
    todo = sorted({min(int(length), n_steps) for length in lengths} - set(models))
    # each f2 on one thread in a process of its own (the same weights as here, in parallel)
    tasks = [(_f2_inputs(data, splits["train"], splits["val"], steps), cfg, steps)
             for steps in todo]
    accuracy, histories, used = {}, {}, {}
    with processes.pool(min(len(todo), workers or processes.cores())) as pool, \
            progress_bar(len(todo), "table 2", "f2", enabled=progress and bool(todo)) as bar:
        for steps, (model, hist) in zip(todo, pool.map(_f2_task, tasks), strict=True):
            models[steps], histories[f"f2_L{steps}"] = model, hist
            bar.update(1)
    for length in lengths:
        steps = min(int(length), n_steps)
        labels = class_labels(data, splits["test"])
        guess = predict_classes(models[steps], data.mean_touch(steps)[splits["test"]])
        accuracy[str(length)] = float((guess == labels).mean())
        used[str(length)] = steps
    return {"accuracy": accuracy, "steps": used}, histories


def confusion_matrix(labels: np.ndarray, guesses: np.ndarray, n_classes: int) -> np.ndarray:
    """Counts (K, K) int64: row = true class, column = predicted class."""
    return np.bincount(labels * n_classes + guesses, minlength=n_classes * n_classes).reshape(
        n_classes, n_classes)


class PaperModel(Model):
    """Trained f1 and f2: queries embed as f2(f1(image)), explored touch as f2(mean touch)."""

    def __init__(self, method: Method, f1: F1, f2: F2, config: dict[str, Any]):
        self.method, self.f1, self.f2, self.config = method, f1, f2, config

    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """f1's episode-averaged touch of images (N, 64, 64) uint8: (N, 19) N."""
        return self.f1.predict_touch(images)

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Embedded haptics of f1's predicted touch: (N, 64, 64) uint8 -> (N, 250)."""
        return embed(self.f2, self.predict_touch(images))

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Embedded haptics of the averaged touch: (N, T, 19) N -> (N, 250)."""
        return embed(self.f2, mean_touch(touch))

    def raw_query(self, images: np.ndarray) -> np.ndarray:
        """f1's predicted touch standardised by f2's input statistics: (N, 64, 64) -> (N, 19)."""
        return normalised_touch(self.f2, self.predict_touch(images))

    def raw_touch(self, touch: np.ndarray) -> np.ndarray:
        """Averaged touch standardised by f2's input statistics: (N, T, 19) N -> (N, 19)."""
        return normalised_touch(self.f2, mean_touch(touch))

    def classify(self, data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """f2's classes of the test episodes from true touch and from f1's predicted touch."""
        test = splits["test"]
        return {"ground_truth_haptics": predict_classes(self.f2, data.mean_touch()[test]),
                "predicted_haptics": predict_classes(self.f2,
                                                     self.predict_touch(data.image[test]))}


class PaperMethod(Method):
    """The paper's f1 and f2, trained separately as published."""

    name = "paper"
    description = Description(
        kind="baseline",
        summary="The paper's f1 (image -> averaged touch) and f2 (touch -> object), trained "
                "separately.",
        table3="Templates are true episode-averaged touch, queries f1's touch predicted from the "
               "image. Raw space: touch standardised per sensor by f2's input statistics; "
               "embedded space: f2's last hidden layer.")

    def config(self, settings: RunSettings) -> TrainConfig:
        """The training config of a run: the paper's, with the run's seed, threads and profile."""
        cfg = TrainConfig(seed=settings.seed, threads=settings.threads)
        return cfg.quick() if settings.quick else cfg

    def train(self, data: EpisodeData, splits: dict[str, np.ndarray], settings: RunSettings,
              progress: bool = True) -> tuple[PaperModel, dict[str, dict]]:
        """Train f1, then f2 on the full episode: the model and both histories."""
        cfg = self.config(settings)
        f1, h1 = train_f1(data, splits["train"], splits["val"], cfg, progress)
        f2, h2 = train_f2(data, splits["train"], splits["val"], cfg, progress=progress)
        return PaperModel(self, f1, f2, {"train_config": cfg.to_dict()}), {"f1": h1, "f2": h2}

    def build(self, config: dict[str, Any], directory: Path) -> PaperModel:
        """Untrained f1 and f2 shaped as in a checkpoint's config."""
        f1 = build_network(config, "f1", F1, F1Config, directory)
        f2 = build_network(config, "f2", F2, F2Config, directory)
        kept = {k: config[k] for k in ("train_config",) if k in config}
        return PaperModel(self, f1, f2, kept)

    def extra_results(self, model: PaperModel, data: EpisodeData, splits: dict[str, np.ndarray],
                      settings: RunSettings, protocol: ProtocolConfig, progress: bool = True
                      ) -> tuple[dict[str, Any], dict[str, dict]]:
        """Table 2 (one f2 per exploration length) and f2's confusion matrix on the test poses."""
        n_steps = int(data.touch.shape[1])
        # the quick profile's f2s train in a second or two: starting processes would cost more
        t2, histories = table2(data, splits, self.config(settings), protocol.lengths,
                               trained={n_steps: model.f2}, progress=progress,
                               workers=1 if settings.quick else None)
        classes = [data.object_names[i] for i in train_object_ids(data)]
        labels = class_labels(data, splits["test"])
        guesses = predict_classes(model.f2, data.mean_touch()[splits["test"]])
        return {"table2": t2["accuracy"], "table2_steps": t2["steps"],
                "chance": {"table2": 1.0 / len(classes)},
                "confusion": {"classes": classes, "matrix": confusion_matrix(
                    labels, guesses, len(classes)).tolist()}}, histories


METHOD = PaperMethod()
