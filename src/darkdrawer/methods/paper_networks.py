"""The paper's networks: f1 (image -> touch) and f2 (touch -> object).

f1 and f2 carry their normalisation statistics as buffers, so that a model, once saved,
takes raw inputs (image pixels 0-255, touch in newtons) and needs nothing else to run.

f1 (image -> touch), as the paper: three convolutions of 32 filters with 5x5 kernels, then
fully connected layers to 1024, 512 and 19 units. The paper gives no strides or pooling; we
pad each convolution by 2 (size kept), follow it by ReLU and a 2x2 max-pool of stride 2, so
64x64 -> 32 -> 16 -> 8 and the first fully connected layer sees 32*8*8 = 2048 features. The
layers run pool first, then ReLU: the same function and gradients, bit for bit (max and ReLU
commute), with ReLU on a quarter of the values. The convolution weights are kept channels-last,
oneDNN's layout on CPU, so that no convolution reorders its weights or activations (1.6x
faster training here; the same function, summed in another order).
Hidden layers use ReLU, the output tanh. Its targets are the episode-averaged touch,
standardised per channel with the training set's mean and std and then multiplied by one
scalar ``touch_scale`` (the paper's "scale term"), by default 0.9 / q, q the 99.5th percentile
of |z| over all training targets, so that typical targets fill tanh's range; the rarest spikes
(some sensors are touched in a few episodes only, |z| up to 70) are clipped at +-0.99. Scaling
by max|z| instead would squeeze typical targets to about 0.01.

f2 (touch -> object): fully connected 19 -> 250 -> 250 -> K with ReLU; its input is
episode-averaged touch standardised per channel with the training set's mean and std. Its
"embedded haptics" is the output of the last hidden layer, after its ReLU (250 values).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from darkdrawer.methods.networks import N_TOUCH, module_device, relu_layers, safe_std
from darkdrawer.sim.render import IMAGE_SIZE

TARGET_RANGE = 0.9  # |normalised target| of f1 at the TARGET_QUANTILE (tanh range is 1)
TARGET_QUANTILE = 0.995  # of |z| over all training targets: rare spikes do not set the scale
TARGET_CLIP = 0.99  # targets beyond this (the rarest spikes) are clipped inside tanh's range


@dataclass(frozen=True)
class F1Config:
    """Architecture of f1: conv channels, kernel, pooling, hidden widths, outputs."""

    image_size: int = IMAGE_SIZE
    conv_channels: tuple[int, ...] = (32, 32, 32)
    kernel_size: int = 5
    pool: int = 2  # max-pool window and stride after every convolution (1: no pooling)
    hidden: tuple[int, ...] = (1024, 512)
    n_touch: int = N_TOUCH


@dataclass(frozen=True)
class F2Config:
    """Architecture of f2: inputs, hidden widths, number of classes."""

    n_touch: int = N_TOUCH
    hidden: tuple[int, ...] = (250, 250)
    n_classes: int = 11


class F1(nn.Module):
    """Image to touch network: forward (B, 1, 64, 64) pixels 0-255 -> (B, 19) in (-1, 1)."""

    def __init__(self, config: F1Config | None = None) -> None:
        super().__init__()
        self.config = config = config or F1Config()
        layers: list[nn.Module] = []
        channels, size = 1, config.image_size
        for out in config.conv_channels:
            pad = config.kernel_size // 2  # "same" size
            layers.append(nn.Conv2d(channels, out, config.kernel_size, padding=pad))
            if config.pool > 1:  # relu(pool(x)) == pool(relu(x)), on a quarter of the values
                layers.append(nn.MaxPool2d(config.pool))
                size //= config.pool
            layers.append(nn.ReLU())
            channels = out
        self.features = nn.Sequential(*layers)
        widths = [channels * size * size, *config.hidden]
        self.head = nn.Sequential(nn.Flatten(), *relu_layers(widths),
                                  nn.Linear(widths[-1], config.n_touch), nn.Tanh())
        self.register_buffer("image_mean", torch.zeros(1))
        self.register_buffer("image_std", torch.ones(1))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))
        self.register_buffer("touch_std", torch.ones(config.n_touch))
        self.register_buffer("touch_scale", torch.ones(1))
        self.to(memory_format=torch.channels_last)  # conv weights: oneDNN's layout, same values

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, 64, 64) float pixels 0-255 -> (B, 19) normalised touch in (-1, 1)."""
        x = (image - self.image_mean) / self.image_std
        return self.head(self.features(x))

    def fit_normalisation(self, images: np.ndarray, touch: np.ndarray,
                          scale: float | None = None) -> None:
        """Set statistics from training images (N, 64, 64) uint8 and touch (N, 19) N."""
        pixels = images.astype(np.float64)
        touch = touch.astype(np.float64)
        mean, std = touch.mean(axis=0), safe_std(touch.std(axis=0))
        if scale is None:
            z = np.abs((touch - mean) / std)
            typical = float(np.quantile(z, TARGET_QUANTILE)) if len(touch) else 0.0
            scale = TARGET_RANGE / typical if typical > 0 else 1.0
        self.image_mean.fill_(float(pixels.mean()))
        self.image_std.fill_(float(safe_std(np.asarray(pixels.std()))))
        self.touch_mean.copy_(torch.from_numpy(mean))
        self.touch_std.copy_(torch.from_numpy(std))
        self.touch_scale.fill_(float(scale))

    def touch_to_target(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, 19) normalised, scaled training target, inside (-1, 1)."""
        target = (touch - self.touch_mean) / self.touch_std * self.touch_scale
        return target.clamp(-TARGET_CLIP, TARGET_CLIP)

    def target_to_touch(self, target: torch.Tensor) -> torch.Tensor:
        """(B, 19) network output -> (B, 19) touch in N (inverse of touch_to_target)."""
        return target / self.touch_scale * self.touch_std + self.touch_mean

    @torch.no_grad()
    def predict_touch(self, images: np.ndarray, batch_size: int = 512) -> np.ndarray:
        """Episode-averaged touch predicted from images (N, 64, 64) uint8: (N, 19) float32 N."""
        self.eval()
        device = module_device(self)
        out = [self.target_to_touch(self(torch.from_numpy(images[i:i + batch_size]).to(device)
                                          .unsqueeze(1).float())).cpu()
               for i in range(0, len(images), batch_size)]
        return (torch.cat(out) if out else torch.zeros(0, self.config.n_touch)).numpy()


class F2(nn.Module):
    """Touch to object network: forward (B, 19) touch in N -> (B, K) logits."""

    def __init__(self, config: F2Config | None = None) -> None:
        super().__init__()
        self.config = config = config or F2Config()
        widths = [config.n_touch, *config.hidden]
        self.body = nn.Sequential(*relu_layers(widths))
        self.classifier = nn.Linear(widths[-1], config.n_classes)
        self.register_buffer("input_mean", torch.zeros(config.n_touch))
        self.register_buffer("input_std", torch.ones(config.n_touch))

    def fit_normalisation(self, touch: np.ndarray) -> None:
        """Set the input statistics from training touch (N, 19) N."""
        touch = touch.astype(np.float64)
        self.input_mean.copy_(torch.from_numpy(touch.mean(axis=0)))
        self.input_std.copy_(torch.from_numpy(safe_std(touch.std(axis=0))))

    def normalise(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, 19) standardised input of the network."""
        return (touch - self.input_mean) / self.input_std

    def embed(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, 250) embedded haptics (last hidden layer, after ReLU)."""
        return self.body(self.normalise(touch))

    def forward(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, K) class logits."""
        return self.classifier(self.embed(touch))
