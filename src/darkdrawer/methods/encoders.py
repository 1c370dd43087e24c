"""Networks of the embedding methods: an image encoder and a touch encoder into one space.

The methods beyond the paper (darkdrawer.methods) map an image and the touch of an episode
into one shared space of EMBED_DIM values: an image encoder (the method's "f1") and a touch
encoder (its "f2"), both ending in an L2-normalised embedding. Touch enters them as
features, log(1 + F / 1 N) by default or the forces themselves (``touch_transform``),
standardised per sensor with training statistics (buffers, so a saved encoder takes
newtons); the image encoder also has a small head that predicts the standardised touch
features of the episode from the image (the "raw" space of Table 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from darkdrawer.methods.networks import N_TOUCH, module_device, relu_layers, safe_std
from darkdrawer.sim.render import IMAGE_SIZE

EMBED_DIM = 64  # values of the shared image-touch embedding


TOUCH_TRANSFORMS = ("log", "linear")  # touch features: log(1 + F / 1 N), or F / 1 N itself


def check_transform(transform: str) -> None:
    """Raise ValueError unless ``transform`` is one of TOUCH_TRANSFORMS."""
    if transform not in TOUCH_TRANSFORMS:
        raise ValueError(f"touch_transform must be one of {TOUCH_TRANSFORMS}, not {transform!r}")


def touch_features(touch: np.ndarray | torch.Tensor, transform: str = "log") -> Any:
    """Touch features of the encoders, same shape, for forces F >= 0 N: log(1 + F / 1 N)
    ("log") or F / 1 N ("linear")."""
    check_transform(transform)
    if isinstance(touch, torch.Tensor):
        touch = touch.clamp_min(0.0)
        return torch.log1p(touch) if transform == "log" else touch
    touch = np.maximum(touch, 0.0)
    return np.log1p(touch) if transform == "log" else touch


def touch_from_features(features: torch.Tensor, transform: str = "log") -> torch.Tensor:
    """The forces (N, >= 0) whose touch_features are ``features``, same shape."""
    check_transform(transform)
    return (torch.expm1(features) if transform == "log" else features).clamp_min(0.0)


def bin_touch(touch: np.ndarray, bins: int, chunk: int = 1024) -> np.ndarray:
    """Touch (N, T, 19) N averaged over ``bins`` equal spans of the T steps: (N, bins, 19) N."""
    n, steps = touch.shape[:2]
    if steps < bins:
        raise ValueError(f"a touch sequence of {steps} steps cannot fill {bins} bins")
    edges = np.linspace(0, steps, bins + 1).round().astype(np.int64)
    out = np.empty((n, bins, touch.shape[2]), np.float32)
    for i in range(0, n, chunk):
        sums = np.add.reduceat(touch[i:i + chunk].astype(np.float64), edges[:-1], axis=1)
        out[i:i + chunk] = sums / np.diff(edges)[None, :, None]
    return out


def image_channels(layers: int) -> tuple[int, ...]:
    """The image encoder's channels for ``layers`` stride-2 convolutions: 32, 64, then 128s."""
    return tuple(min(32 << i, 128) for i in range(layers))


@dataclass(frozen=True)
class ImageEncoderConfig:
    """Image encoder: k x k stride-2 convolutions (BatchNorm, ReLU), one hidden layer, heads."""

    image_size: int = IMAGE_SIZE
    conv_channels: tuple[int, ...] = image_channels(4)  # 64x64 -> 32 -> 16 -> 8 -> 4
    kernel_size: int = 3  # every convolution's kernel, px (odd: "same" padding halves the size)
    hidden: int = 256
    embed_dim: int = EMBED_DIM
    n_touch: int = N_TOUCH  # outputs of the raw head: standardised touch features of the episode
    touch_transform: str = "log"  # the raw head's touch features (TOUCH_TRANSFORMS)


class ImageEncoder(nn.Module):
    """Image to embedding: forward (B, 1, 64, 64) pixels 0-255 -> (B, D), not yet normalised."""

    def __init__(self, config: ImageEncoderConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or ImageEncoderConfig()
        check_transform(config.touch_transform)
        layers: list[nn.Module] = []
        channels, size = 1, config.image_size
        for out in config.conv_channels:
            layers += [nn.Conv2d(channels, out, config.kernel_size, stride=2,
                                 padding=config.kernel_size // 2, bias=False),
                       nn.BatchNorm2d(out), nn.ReLU()]
            channels, size = out, (size + 1) // 2
        self.features = nn.Sequential(*layers, nn.Flatten(),
                                      nn.Linear(channels * size * size, config.hidden), nn.ReLU())
        self.project = nn.Linear(config.hidden, config.embed_dim)
        self.touch_head = nn.Linear(config.hidden, config.n_touch)
        self.register_buffer("image_mean", torch.zeros(1))
        self.register_buffer("image_std", torch.ones(1))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))  # of the touch features
        self.register_buffer("touch_std", torch.ones(config.n_touch))

    def fit_normalisation(self, images: np.ndarray, mean_touch: np.ndarray) -> None:
        """Set statistics from training images (N, 64, 64) uint8 and averaged touch (N, 19) N."""
        pixels = images.astype(np.float64)
        feats = touch_features(mean_touch.astype(np.float64), self.config.touch_transform)
        self.image_mean.fill_(float(pixels.mean()))
        self.image_std.fill_(float(safe_std(np.asarray(pixels.std()))))
        self.touch_mean.copy_(torch.from_numpy(feats.mean(axis=0)))
        self.touch_std.copy_(torch.from_numpy(safe_std(feats.std(axis=0))))

    def normalise_image(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, 64, 64) pixels 0-255 -> standardised pixels, the input of the convolutions."""
        return (image - self.image_mean) / self.image_std

    def touch_target(self, mean_touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) averaged touch in N -> (B, 19) standardised features (the raw head's target)."""
        return (touch_features(mean_touch, self.config.touch_transform) - self.touch_mean) \
            / self.touch_std

    def forward_normalised(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Standardised pixels (B, 1, 64, 64) -> embedding (B, D) and raw-head output (B, 19)."""
        hidden = self.features(x)
        return self.project(hidden), self.touch_head(hidden)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, 64, 64) pixels 0-255 -> (B, D) embedding before L2 normalisation."""
        return self.forward_normalised(self.normalise_image(image))[0]

    @torch.no_grad()
    def encode(self, images: np.ndarray, batch_size: int = 512) -> tuple[np.ndarray, np.ndarray]:
        """Images (N, 64, 64) uint8 -> L2-normalised embeddings (N, D), raw head (N, 19)."""
        self.eval()
        device = module_device(self)
        emb, raw = [], []
        for i in range(0, len(images), batch_size):
            x = self.normalise_image(torch.from_numpy(images[i:i + batch_size]).to(device)
                                     .unsqueeze(1).float())
            e, r = self.forward_normalised(x)
            emb.append(nn.functional.normalize(e, dim=1))
            raw.append(r)
        if not emb:
            return (np.zeros((0, self.config.embed_dim), np.float32),
                    np.zeros((0, self.config.n_touch), np.float32))
        return torch.cat(emb).cpu().numpy(), torch.cat(raw).cpu().numpy()

    def embed(self, images: np.ndarray) -> np.ndarray:
        """Images (N, 64, 64) uint8 -> L2-normalised embeddings (N, D) float32."""
        return self.encode(images)[0]

    @torch.no_grad()
    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """Episode-averaged touch predicted by the raw head from images (N, 64, 64): (N, 19) N."""
        z = torch.from_numpy(self.encode(images)[1]).to(module_device(self))
        return touch_from_features(z * self.touch_std + self.touch_mean,
                                   self.config.touch_transform).float().cpu().numpy()


@dataclass(frozen=True)
class TouchEncoderConfig:
    """Touch encoder over episode-averaged touch: fully connected layers to the embedding."""

    n_touch: int = N_TOUCH
    hidden: tuple[int, ...] = (256, 256)
    embed_dim: int = EMBED_DIM
    touch_transform: str = "log"  # TOUCH_TRANSFORMS


class TouchEncoder(nn.Module):
    """Averaged touch to embedding: forward (B, 19) N -> (B, D), not yet normalised."""

    def __init__(self, config: TouchEncoderConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or TouchEncoderConfig()
        check_transform(config.touch_transform)
        widths = [config.n_touch, *config.hidden]
        self.body = nn.Sequential(*relu_layers(widths), nn.Linear(widths[-1], config.embed_dim))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))  # of the touch features
        self.register_buffer("touch_std", torch.ones(config.n_touch))

    def prepare(self, touch: np.ndarray) -> np.ndarray:
        """Touch sequences (N, T, 19) N -> this encoder's input, the average (N, 19) N."""
        return touch.mean(axis=1, dtype=np.float64).astype(np.float32)

    def fit_normalisation(self, prepared: np.ndarray) -> None:
        """Set the touch features' statistics from prepared training touch (N, 19) N."""
        feats = touch_features(prepared.astype(np.float64), self.config.touch_transform)
        self.touch_mean.copy_(torch.from_numpy(feats.mean(axis=0)))
        self.touch_std.copy_(torch.from_numpy(safe_std(feats.std(axis=0))))

    def forward(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) averaged touch in N -> (B, D) embedding before L2 normalisation."""
        return self.body(self.standardise(touch))

    def standardise(self, touch: torch.Tensor) -> torch.Tensor:
        """Prepared touch in N -> standardised touch features, same shape."""
        return (touch_features(touch, self.config.touch_transform) - self.touch_mean) \
            / self.touch_std

    @torch.no_grad()
    def embed_prepared(self, prepared: np.ndarray, batch_size: int = 2048) -> np.ndarray:
        """Prepared touch -> L2-normalised embeddings (N, D) float32."""
        self.eval()
        device = module_device(self)
        out = [nn.functional.normalize(self(torch.from_numpy(prepared[i:i + batch_size])
                                            .to(device)), dim=1)
               for i in range(0, len(prepared), batch_size)]
        return torch.cat(out).cpu().numpy() if out else np.zeros((0, self.config.embed_dim),
                                                                 np.float32)

    def embed(self, touch: np.ndarray) -> np.ndarray:
        """Touch sequences (N, T, 19) N -> L2-normalised embeddings (N, D) float32."""
        return self.embed_prepared(self.prepare(touch))


@dataclass(frozen=True)
class SequenceTouchEncoderConfig:
    """Touch encoder over the whole sequence: bins, 1-D convolutions over time, MLP head."""

    n_touch: int = N_TOUCH
    bins: int = 50  # the T steps are averaged over this many equal spans (500 steps: 10 each)
    conv_channels: tuple[int, ...] = (64, 64, 128)
    kernel_size: int = 5
    strides: tuple[int, ...] = (1, 2, 2)  # 50 bins -> 50 -> 25 -> 13 time positions
    hidden: int = 256
    embed_dim: int = EMBED_DIM
    touch_transform: str = "log"  # TOUCH_TRANSFORMS


class SequenceTouchEncoder(TouchEncoder):
    """Binned touch sequence to embedding: forward (B, bins, 19) N -> (B, D)."""

    def __init__(self, config: SequenceTouchEncoderConfig | None = None) -> None:
        nn.Module.__init__(self)
        self.config = config = config or SequenceTouchEncoderConfig()
        check_transform(config.touch_transform)
        if len(config.conv_channels) != len(config.strides):
            raise ValueError("conv_channels and strides must have the same length")
        layers: list[nn.Module] = []
        channels, length = config.n_touch, config.bins
        for out, stride in zip(config.conv_channels, config.strides, strict=True):
            layers += [nn.Conv1d(channels, out, config.kernel_size, stride=stride,
                                 padding=config.kernel_size // 2), nn.ReLU()]
            channels, length = out, (length - 1) // stride + 1
        self.body = nn.Sequential(*layers, nn.Flatten(), nn.Linear(channels * length,
                                                                   config.hidden),
                                  nn.ReLU(), nn.Linear(config.hidden, config.embed_dim))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))  # of the touch features
        self.register_buffer("touch_std", torch.ones(config.n_touch))

    def prepare(self, touch: np.ndarray) -> np.ndarray:
        """Touch sequences (N, T, 19) N -> this encoder's input, bin averages (N, bins, 19) N."""
        return bin_touch(touch, self.config.bins)

    def fit_normalisation(self, prepared: np.ndarray) -> None:
        """Set per-sensor feature statistics over all bins of prepared touch (N, bins, 19)."""
        feats = touch_features(prepared.astype(np.float64), self.config.touch_transform
                              ).reshape(-1, prepared.shape[-1])
        self.touch_mean.copy_(torch.from_numpy(feats.mean(axis=0)))
        self.touch_std.copy_(torch.from_numpy(safe_std(feats.std(axis=0))))

    def forward(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, bins, 19) bin-averaged touch in N -> (B, D) embedding before L2 normalisation."""
        return self.body(self.standardise(touch).transpose(1, 2))
