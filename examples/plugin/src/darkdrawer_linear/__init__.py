"""An example darkdrawer method as a plug-in: the smallest honest one, two linear maps.

f1 maps a query image's pixels linearly to the episode-averaged touch, standardised per sensor
(mean-squared error); f2 maps standardised averaged touch linearly to the train objects
(cross-entropy), as the paper's f1 and f2 with one layer each. A query image embeds as
f2(f1(image)), explored touch as f2(its standardised mean): the drawer and Table 3 compare the
two in f2's logit space. Written against darkdrawer's public contract only:
darkdrawer.methods.base (Method, Model), .checkpoint (build_network), .protocol (labels) and
.training (fit, torch_settings); the package's pyproject.toml declares METHOD under the entry
point group ``darkdrawer.methods``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.methods.base import Description, Method, Model, mean_touch
from darkdrawer.methods.checkpoint import build_network
from darkdrawer.methods.networks import module_device
from darkdrawer.methods.protocol import RunSettings, class_labels, train_object_ids
from darkdrawer.methods.training import fit, torch_settings

PIXELS = 64 * 64  # a query image is 64 x 64 uint8


@dataclass(frozen=True)
class ImageConfig:
    """f1's shape: pixels in, touch sensors out."""

    n_pixels: int = PIXELS
    n_touch: int = 19


@dataclass(frozen=True)
class TouchConfig:
    """f2's shape: touch sensors in, train objects out."""

    n_touch: int = 19
    n_classes: int = 2


class LinearImage(nn.Module):
    """f1: images (N, 64, 64) uint8 -> standardised episode-averaged touch (N, 19)."""

    def __init__(self, config: ImageConfig):
        super().__init__()
        self.config = config  # saved into the checkpoint; build_network rebuilds from it
        self.linear = nn.Linear(config.n_pixels, config.n_touch)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Images (N, 64, 64) uint8 -> standardised touch (N, 19)."""
        return self.linear(images.flatten(1).float() / 255.0)


class LinearTouch(nn.Module):
    """f2: standardised averaged touch (N, 19) -> train-object logits (N, K)."""

    def __init__(self, config: TouchConfig):
        super().__init__()
        self.config = config
        self.linear = nn.Linear(config.n_touch, config.n_classes)
        # buffers: saved with the weights and checked against the checkpoint's config.json
        self.register_buffer("mean", torch.zeros(config.n_touch))
        self.register_buffer("std", torch.ones(config.n_touch))

    def fit_normalisation(self, touch: np.ndarray) -> None:
        """Per-sensor mean and std of training touch (n, 19) N."""
        self.mean.copy_(torch.from_numpy(touch.mean(0)))
        self.std.copy_(torch.from_numpy(touch.std(0) + 1e-6))

    def normalise(self, touch: torch.Tensor) -> torch.Tensor:
        """Touch (N, 19) N -> standardised touch (N, 19)."""
        return (touch - self.mean) / self.std

    def forward(self, standardised: torch.Tensor) -> torch.Tensor:
        """Standardised touch (N, 19) -> logits (N, K)."""
        return self.linear(standardised)


@dataclass(frozen=True)
class TrainConfig:
    """How f1 and f2 train: the project's fit loop (Adam, best validation epoch kept)."""

    seed: int = 0
    threads: int = 2
    lr: float = 1e-3
    f1_epochs: int = 60
    f2_epochs: int = 200
    batch_size: int = 64

    def quick(self) -> TrainConfig:
        """A few epochs, for smoke runs."""
        return replace(self, f1_epochs=10, f2_epochs=60)


@torch.no_grad()
def _apply(fn, x: np.ndarray, module: nn.Module) -> np.ndarray:
    """``fn`` on x as a tensor on the module's device, back as float32 numpy."""
    out = fn(torch.from_numpy(np.ascontiguousarray(x)).to(module_device(module)))
    return out.float().cpu().numpy()


class LinearModel(Model):
    """Trained f1 and f2: both modalities meet in f2's logit space."""

    def __init__(self, method: Method, f1: LinearImage, f2: LinearTouch, config: dict[str, Any]):
        self.method, self.f1, self.f2, self.config = method, f1, f2, config
        f1.eval()
        f2.eval()

    def raw_query(self, images: np.ndarray) -> np.ndarray:
        """f1's standardised touch of images (N, 64, 64) uint8: (N, 19)."""
        return _apply(self.f1, images, self.f1)

    def raw_touch(self, touch: np.ndarray) -> np.ndarray:
        """Standardised averaged touch of (N, T, 19) N: (N, 19)."""
        return _apply(self.f2.normalise, mean_touch(touch), self.f2)

    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """f1's episode-averaged touch of images (N, 64, 64) uint8, in N: (N, 19)."""
        return _apply(lambda x: self.f1(x) * self.f2.std + self.f2.mean, images, self.f1)

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """f2's logits of f1's touch: (N, 64, 64) uint8 -> (N, K)."""
        return _apply(lambda x: self.f2(self.f1(x)), images, self.f1)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """f2's logits of the standardised averaged touch: (N, T, 19) N -> (N, K)."""
        return _apply(lambda t: self.f2(self.f2.normalise(t)), mean_touch(touch), self.f2)

    def classify(self, data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Table 1: f2's class of each test episode from true touch and from f1's touch."""
        test = splits["test"]
        return {"ground_truth_haptics": self.embed_touch(data.touch[test]).argmax(1),
                "predicted_haptics": self.embed_query(data.image[test]).argmax(1)}


class LinearMethod(Method):
    """f1 and f2 as single linear layers, trained one after the other."""

    name = "linear"
    description = Description(
        kind="method",
        summary="Example plug-in: a linear map from image to averaged touch (MSE) and a linear "
                "touch classifier (cross-entropy).",
        table3="Raw space: touch standardised per sensor (queries: f1's); embedded space: f2's "
               "logits of it.")

    def train(self, data: EpisodeData, splits: dict[str, np.ndarray], settings: RunSettings,
              progress: bool = True) -> tuple[LinearModel, dict[str, dict]]:
        """f2 on train touch -> train object, then f1 on images -> f2's standardised touch."""
        cfg = TrainConfig(seed=settings.seed, threads=settings.threads)
        cfg = cfg.quick() if settings.quick else cfg
        train, val = splits["train"], splits["val"]
        touch = data.mean_touch()
        with torch_settings(cfg.threads, settings.device):
            torch.manual_seed(cfg.seed)
            f2 = LinearTouch(TouchConfig(n_classes=len(train_object_ids(data))))
            f2.fit_normalisation(touch[train])
            with torch.no_grad():
                z = f2.normalise(torch.from_numpy(touch))
            h2 = fit(f2, z[train], torch.from_numpy(class_labels(data, train)), z[val],
                     torch.from_numpy(class_labels(data, val)), loss_fn=nn.functional.cross_entropy,
                     prepare=lambda x: x, epochs=cfg.f2_epochs, batch_size=cfg.batch_size,
                     patience=0, seed=cfg.seed, lr=cfg.lr, desc="f2", progress=progress,
                     accuracy=True)
            f1 = LinearImage(ImageConfig())
            images = torch.from_numpy(data.image)
            h1 = fit(f1, images[train], z[train], images[val], z[val],
                     loss_fn=nn.functional.mse_loss, prepare=lambda x: x, epochs=cfg.f1_epochs,
                     batch_size=cfg.batch_size, patience=0, seed=cfg.seed, lr=cfg.lr, desc="f1",
                     progress=progress, accuracy=False)
        return LinearModel(self, f1, f2, {"train_config": asdict(cfg)}), {"f1": h1, "f2": h2}

    def build(self, config: dict[str, Any], directory: Path) -> LinearModel:
        """Untrained f1 and f2 shaped as in a checkpoint's config.json (CheckpointError)."""
        f1 = build_network(config, "f1", LinearImage, ImageConfig, directory)
        f2 = build_network(config, "f2", LinearTouch, TouchConfig, directory)
        return LinearModel(self, f1, f2, {k: config[k] for k in ("train_config",) if k in config})


METHOD = LinearMethod()  # what the entry point names
