"""How an embedding method is trained: MethodConfig, one frozen dataclass with validate().

Defaults are every method's shared settings; darkdrawer.methods.selected holds what validation
chose per method (and which defaults its searches kept).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

from darkdrawer.methods.encoders import EMBED_DIM, check_transform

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
