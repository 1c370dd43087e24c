"""Networks of the reference method: f1 (image -> touch), f2 (touch -> object), checkpoints.

f1 and f2 carry their normalisation statistics as buffers, so that a model, once saved,
takes raw inputs (image pixels 0-255, touch in newtons) and needs nothing else to run.

f1 (image -> touch), as the paper: three convolutions of 32 filters with 5x5 kernels, then
fully connected layers to 1024, 512 and 19 units. The paper gives no strides or pooling; we
pad each convolution by 2 (size kept), follow it by ReLU and a 2x2 max-pool of stride 2, so
64x64 -> 32 -> 16 -> 8 and the first fully connected layer sees 32*8*8 = 2048 features.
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

import json
import math
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

N_TOUCH = 19  # touch sensors of the hand
IMAGE_SIZE = 64  # pixels per side of the grayscale object image
TARGET_RANGE = 0.9  # |normalised target| of f1 at the TARGET_QUANTILE (tanh range is 1)
TARGET_QUANTILE = 0.995  # of |z| over all training targets: rare spikes do not set the scale
TARGET_CLIP = 0.99  # targets beyond this (the rarest spikes) are clipped inside tanh's range
STD_FLOOR = 1e-6  # N or pixel value; a std below this (a constant channel) is replaced by 1

CHECKPOINT_FORMAT = "darkdrawer-checkpoint"
CHECKPOINT_VERSION = 1
F1_FILE, F2_FILE, CONFIG_FILE = "f1.safetensors", "f2.safetensors", "config.json"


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


def _safe_std(std: np.ndarray) -> np.ndarray:
    return np.where(std > STD_FLOOR, std, 1.0)


class F1(nn.Module):
    """Image to touch network: forward (B, 1, 64, 64) pixels 0-255 -> (B, 19) in (-1, 1)."""

    def __init__(self, config: F1Config | None = None) -> None:
        super().__init__()
        self.config = config = config or F1Config()
        layers: list[nn.Module] = []
        channels, size = 1, config.image_size
        for out in config.conv_channels:
            pad = config.kernel_size // 2  # "same" size
            layers += [nn.Conv2d(channels, out, config.kernel_size, padding=pad), nn.ReLU()]
            if config.pool > 1:
                layers.append(nn.MaxPool2d(config.pool))
                size //= config.pool
            channels = out
        self.features = nn.Sequential(*layers)
        widths = [channels * size * size, *config.hidden]
        head: list[nn.Module] = [nn.Flatten()]
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            head += [nn.Linear(a, b), nn.ReLU()]
        head += [nn.Linear(widths[-1], config.n_touch), nn.Tanh()]
        self.head = nn.Sequential(*head)
        self.register_buffer("image_mean", torch.zeros(1))
        self.register_buffer("image_std", torch.ones(1))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))
        self.register_buffer("touch_std", torch.ones(config.n_touch))
        self.register_buffer("touch_scale", torch.ones(1))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, 64, 64) float pixels 0-255 -> (B, 19) normalised touch in (-1, 1)."""
        x = (image - self.image_mean) / self.image_std
        return self.head(self.features(x))

    def fit_normalisation(self, images: np.ndarray, touch: np.ndarray,
                          scale: float | None = None) -> None:
        """Set statistics from training images (N, 64, 64) uint8 and touch (N, 19) N."""
        pixels = images.astype(np.float64)
        touch = touch.astype(np.float64)
        mean, std = touch.mean(axis=0), _safe_std(touch.std(axis=0))
        if scale is None:
            z = np.abs((touch - mean) / std)
            typical = float(np.quantile(z, TARGET_QUANTILE)) if len(touch) else 0.0
            scale = TARGET_RANGE / typical if typical > 0 else 1.0
        self.image_mean.fill_(float(pixels.mean()))
        self.image_std.fill_(float(_safe_std(np.asarray(pixels.std()))))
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
        out = [self.target_to_touch(self(torch.from_numpy(images[i:i + batch_size])
                                          .unsqueeze(1).float()))
               for i in range(0, len(images), batch_size)]
        return (torch.cat(out) if out else torch.zeros(0, self.config.n_touch)).numpy()


class F2(nn.Module):
    """Touch to object network: forward (B, 19) touch in N -> (B, K) logits."""

    def __init__(self, config: F2Config | None = None) -> None:
        super().__init__()
        self.config = config = config or F2Config()
        widths = [config.n_touch, *config.hidden]
        body: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            body += [nn.Linear(a, b), nn.ReLU()]
        self.body = nn.Sequential(*body)
        self.classifier = nn.Linear(widths[-1], config.n_classes)
        self.register_buffer("input_mean", torch.zeros(config.n_touch))
        self.register_buffer("input_std", torch.ones(config.n_touch))

    def fit_normalisation(self, touch: np.ndarray) -> None:
        """Set the input statistics from training touch (N, 19) N."""
        touch = touch.astype(np.float64)
        self.input_mean.copy_(torch.from_numpy(touch.mean(axis=0)))
        self.input_std.copy_(torch.from_numpy(_safe_std(touch.std(axis=0))))

    def normalise(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, 19) standardised input of the network."""
        return (touch - self.input_mean) / self.input_std

    def embed(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, 250) embedded haptics (last hidden layer, after ReLU)."""
        return self.body(self.normalise(touch))

    def forward(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) touch in N -> (B, K) class logits."""
        return self.classifier(self.embed(touch))


@dataclass(frozen=True)
class ModelSpec:
    """The f1 and f2 classes and configs of one method."""

    f1: type[nn.Module]
    f2: type[nn.Module]
    f1_config: type
    f2_config: type


# --------------------------------------------------------------------------- embedding methods
#
# The methods beyond the paper (darkdrawer.methods) map an image and the touch of an episode
# into one shared space of EMBED_DIM values: an image encoder (the method's "f1") and a touch
# encoder (its "f2"), both ending in an L2-normalised embedding. Touch enters them as
# log(1 + F / 1 N), standardised per sensor with training statistics (buffers, so a saved
# encoder takes newtons); the image encoder also has a small head that predicts the
# standardised log-touch of the episode from the image (the "raw" space of Table 3).

EMBED_DIM = 64  # values of the shared image-touch embedding


def log_touch(touch: np.ndarray | torch.Tensor) -> Any:
    """Touch features of the encoders: log(1 + F / 1 N), same shape, for forces F >= 0 N."""
    if isinstance(touch, torch.Tensor):
        return torch.log1p(touch.clamp_min(0.0))
    return np.log1p(np.maximum(touch, 0.0))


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


@dataclass(frozen=True)
class ImageEncoderConfig:
    """Image encoder: 3x3 stride-2 convolutions (BatchNorm, ReLU), one hidden layer, heads."""

    image_size: int = IMAGE_SIZE
    conv_channels: tuple[int, ...] = (32, 64, 128, 128)  # 64x64 -> 32 -> 16 -> 8 -> 4
    hidden: int = 256
    embed_dim: int = EMBED_DIM
    n_touch: int = N_TOUCH  # outputs of the raw head: standardised log-touch of the episode


class ImageEncoder(nn.Module):
    """Image to embedding: forward (B, 1, 64, 64) pixels 0-255 -> (B, D), not yet normalised."""

    def __init__(self, config: ImageEncoderConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or ImageEncoderConfig()
        layers: list[nn.Module] = []
        channels, size = 1, config.image_size
        for out in config.conv_channels:
            layers += [nn.Conv2d(channels, out, 3, stride=2, padding=1, bias=False),
                       nn.BatchNorm2d(out), nn.ReLU()]
            channels, size = out, (size + 1) // 2
        self.features = nn.Sequential(*layers, nn.Flatten(),
                                      nn.Linear(channels * size * size, config.hidden), nn.ReLU())
        self.project = nn.Linear(config.hidden, config.embed_dim)
        self.touch_head = nn.Linear(config.hidden, config.n_touch)
        self.register_buffer("image_mean", torch.zeros(1))
        self.register_buffer("image_std", torch.ones(1))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))  # of log-touch
        self.register_buffer("touch_std", torch.ones(config.n_touch))

    def fit_normalisation(self, images: np.ndarray, mean_touch: np.ndarray) -> None:
        """Set statistics from training images (N, 64, 64) uint8 and averaged touch (N, 19) N."""
        pixels = images.astype(np.float64)
        logs = log_touch(mean_touch.astype(np.float64))
        self.image_mean.fill_(float(pixels.mean()))
        self.image_std.fill_(float(_safe_std(np.asarray(pixels.std()))))
        self.touch_mean.copy_(torch.from_numpy(logs.mean(axis=0)))
        self.touch_std.copy_(torch.from_numpy(_safe_std(logs.std(axis=0))))

    def normalise_image(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, 64, 64) pixels 0-255 -> standardised pixels, the input of the convolutions."""
        return (image - self.image_mean) / self.image_std

    def touch_target(self, mean_touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) averaged touch in N -> (B, 19) standardised log-touch (the raw head's target)."""
        return (log_touch(mean_touch) - self.touch_mean) / self.touch_std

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
        emb, raw = [], []
        for i in range(0, len(images), batch_size):
            x = self.normalise_image(torch.from_numpy(images[i:i + batch_size]).unsqueeze(1)
                                     .float())
            e, r = self.forward_normalised(x)
            emb.append(nn.functional.normalize(e, dim=1))
            raw.append(r)
        if not emb:
            return (np.zeros((0, self.config.embed_dim), np.float32),
                    np.zeros((0, self.config.n_touch), np.float32))
        return torch.cat(emb).numpy(), torch.cat(raw).numpy()

    def embed(self, images: np.ndarray) -> np.ndarray:
        """Images (N, 64, 64) uint8 -> L2-normalised embeddings (N, D) float32."""
        return self.encode(images)[0]

    @torch.no_grad()
    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """Episode-averaged touch predicted by the raw head from images (N, 64, 64): (N, 19) N."""
        z = torch.from_numpy(self.encode(images)[1])
        return torch.expm1(z * self.touch_std + self.touch_mean).clamp_min(0.0).float().numpy()


@dataclass(frozen=True)
class TouchEncoderConfig:
    """Touch encoder over episode-averaged touch: fully connected layers to the embedding."""

    n_touch: int = N_TOUCH
    hidden: tuple[int, ...] = (256, 256)
    embed_dim: int = EMBED_DIM


class TouchEncoder(nn.Module):
    """Averaged touch to embedding: forward (B, 19) N -> (B, D), not yet normalised."""

    def __init__(self, config: TouchEncoderConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or TouchEncoderConfig()
        widths = [config.n_touch, *config.hidden]
        layers: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.body = nn.Sequential(*layers, nn.Linear(widths[-1], config.embed_dim))
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))  # of log-touch
        self.register_buffer("touch_std", torch.ones(config.n_touch))

    def prepare(self, touch: np.ndarray) -> np.ndarray:
        """Touch sequences (N, T, 19) N -> this encoder's input, the average (N, 19) N."""
        return touch.mean(axis=1, dtype=np.float64).astype(np.float32)

    def fit_normalisation(self, prepared: np.ndarray) -> None:
        """Set the log-touch statistics from prepared training touch (N, 19) N."""
        logs = log_touch(prepared.astype(np.float64))
        self.touch_mean.copy_(torch.from_numpy(logs.mean(axis=0)))
        self.touch_std.copy_(torch.from_numpy(_safe_std(logs.std(axis=0))))

    def forward(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, 19) averaged touch in N -> (B, D) embedding before L2 normalisation."""
        return self.body((log_touch(touch) - self.touch_mean) / self.touch_std)

    @torch.no_grad()
    def embed_prepared(self, prepared: np.ndarray, batch_size: int = 2048) -> np.ndarray:
        """Prepared touch -> L2-normalised embeddings (N, D) float32."""
        self.eval()
        out = [nn.functional.normalize(self(torch.from_numpy(prepared[i:i + batch_size])), dim=1)
               for i in range(0, len(prepared), batch_size)]
        return torch.cat(out).numpy() if out else np.zeros((0, self.config.embed_dim), np.float32)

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


class SequenceTouchEncoder(TouchEncoder):
    """Binned touch sequence to embedding: forward (B, bins, 19) N -> (B, D)."""

    def __init__(self, config: SequenceTouchEncoderConfig | None = None) -> None:
        nn.Module.__init__(self)
        self.config = config = config or SequenceTouchEncoderConfig()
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
        self.register_buffer("touch_mean", torch.zeros(config.n_touch))  # of log-touch
        self.register_buffer("touch_std", torch.ones(config.n_touch))

    def prepare(self, touch: np.ndarray) -> np.ndarray:
        """Touch sequences (N, T, 19) N -> this encoder's input, bin averages (N, bins, 19) N."""
        return bin_touch(touch, self.config.bins)

    def fit_normalisation(self, prepared: np.ndarray) -> None:
        """Set per-sensor log-touch statistics over all bins of prepared touch (N, bins, 19)."""
        logs = log_touch(prepared.astype(np.float64)).reshape(-1, prepared.shape[-1])
        self.touch_mean.copy_(torch.from_numpy(logs.mean(axis=0)))
        self.touch_std.copy_(torch.from_numpy(_safe_std(logs.std(axis=0))))

    def forward(self, touch: torch.Tensor) -> torch.Tensor:
        """(B, bins, 19) bin-averaged touch in N -> (B, D) embedding before L2 normalisation."""
        x = (log_touch(touch) - self.touch_mean) / self.touch_std
        return self.body(x.transpose(1, 2))


_MEAN_SPEC = ModelSpec(ImageEncoder, TouchEncoder, ImageEncoderConfig, TouchEncoderConfig)
_SEQUENCE_SPEC = ModelSpec(ImageEncoder, SequenceTouchEncoder, ImageEncoderConfig,
                           SequenceTouchEncoderConfig)

# Methods by name; add an entry to offer another architecture under the same protocol. The
# embedding methods' training objectives are in darkdrawer.methods (METHOD_CONFIGS).
MODELS: dict[str, ModelSpec] = {
    "paper": ModelSpec(F1, F2, F1Config, F2Config),
    "joint": _MEAN_SPEC,
    "contrastive": _MEAN_SPEC,
    "joint-sequence": _SEQUENCE_SPEC,
    "contrastive-sequence": _SEQUENCE_SPEC,
}


def model_spec(method: str) -> ModelSpec:
    """The registered f1/f2 classes of ``method`` (KeyError naming the known ones)."""
    try:
        return MODELS[method]
    except KeyError:
        raise KeyError(f"unknown method {method!r}; known: {sorted(MODELS)}") from None


def config_from_dict(cls: type, values: dict[str, Any]) -> Any:
    """Rebuild a config dataclass from its JSON dict (lists become tuples)."""
    known = {f.name for f in fields(cls)}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"{cls.__name__} has no fields {sorted(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


# --------------------------------------------------------------------------- checkpoints


class CheckpointError(ValueError):
    """A checkpoint is missing, unreadable, or made for other sensors, hand or objects."""


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: both networks (eval mode) and the contents of config.json."""

    f1: nn.Module
    f2: nn.Module
    config: dict[str, Any]


REQUIRED_META = ("object_names", "object_set_hash", "sensor_names", "hand_hash")
_RESERVED = ("format", "format_version", "package_version", "method", "f1", "f2",
             "normalisation")


def _normalisation(f1: nn.Module, f2: nn.Module) -> dict[str, Any]:
    def listed(t: torch.Tensor) -> Any:
        return t.detach().cpu().double().flatten().tolist()

    return {"f1": {k: listed(v) for k, v in f1.named_buffers()},
            "f2": {k: listed(v) for k, v in f2.named_buffers()}}


def _method_of(f1: nn.Module, f2: nn.Module, method: str | None = None) -> str:
    """The method name of the pair: ``method`` checked against its classes, or the only match."""
    if method is not None:
        spec = model_spec(method)
        if type(f1) is not spec.f1 or type(f2) is not spec.f2:
            raise ValueError(f"method {method!r} has f1 {spec.f1.__name__}, f2 "
                             f"{spec.f2.__name__}, not {type(f1).__name__}, {type(f2).__name__}")
        return method
    names = [n for n, s in MODELS.items() if type(f1) is s.f1 and type(f2) is s.f2]
    if len(names) == 1:
        return names[0]
    if names:
        raise ValueError(f"f1 {type(f1).__name__} and f2 {type(f2).__name__} serve methods "
                         f"{names}; name the method")
    raise ValueError(f"no registered method has f1 {type(f1).__name__}, f2 {type(f2).__name__}")


def save_checkpoint(directory: str | os.PathLike, f1: nn.Module, f2: nn.Module,
                    meta: dict[str, Any], *, method: str | None = None) -> Path:
    """Write f1.safetensors, f2.safetensors and config.json (with ``meta``) into ``directory``.

    ``method`` is the registered method name (needed when several share the networks' classes).
    """
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise ValueError(f"checkpoint meta lacks {missing}")
    clash = [k for k in _RESERVED if k in meta]
    if clash:
        raise ValueError(f"checkpoint meta may not set {clash}")
    from darkdrawer import __version__

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    config = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "package_version": __version__,
        "method": _method_of(f1, f2, method),
        "f1": {"class": type(f1).__name__, "config": asdict(f1.config)},
        "f2": {"class": type(f2).__name__, "config": asdict(f2.config)},
        "normalisation": _normalisation(f1, f2),
        **meta,
    }
    text = dumps_json(config)
    for name, model in ((F1_FILE, f1), (F2_FILE, f2)):
        tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
        save_file(tensors, str(directory / name), metadata={"format": CHECKPOINT_FORMAT})
    tmp = directory / (CONFIG_FILE + ".tmp")
    tmp.write_text(text + "\n")
    tmp.replace(directory / CONFIG_FILE)
    return directory


def dumps_json(value: Any, indent: int = 2, _level: int = 0) -> str:
    """JSON text, indented, with lists of numbers or strings kept on one line."""
    value = _plain_json(value)
    pad, inner = " " * indent * _level, " " * indent * (_level + 1)
    if isinstance(value, dict) and value:
        items = [f"{inner}{json.dumps(str(k))}: {dumps_json(v, indent, _level + 1)}"
                 for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        items = [inner + dumps_json(v, indent, _level + 1) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(value, allow_nan=False, default=_json_default)


def _plain_json(value: Any) -> Any:
    if isinstance(value, (np.ndarray, np.generic, tuple, set, frozenset, Path)):
        return _json_default(value)
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to config.json")


def _expect(config: dict[str, Any], field: str, expected: Any, directory: Path) -> None:
    if expected is None:
        return
    found = config.get(field)
    if isinstance(expected, (tuple, list)):
        expected, found = list(expected), list(found) if isinstance(found, list) else found
    if found == expected:
        return
    detail = ""
    if isinstance(found, list) and isinstance(expected, list):
        where = next((i for i, (a, b) in enumerate(zip(found, expected, strict=False)) if a != b),
                     min(len(found), len(expected)))
        detail = f" (first difference at position {where}; lengths {len(found)} vs {len(expected)})"
    raise CheckpointError(f"checkpoint {directory} was made for {field}={found!r}, "
                          f"but {expected!r} was expected{detail}")


def load_checkpoint(directory: str | os.PathLike, *, expect_sensor_names=None,
                    expect_hand_hash: str | None = None,
                    expect_object_set_hash: str | None = None,
                    expect_method: str | None = None) -> Checkpoint:
    """Load a checkpoint written by save_checkpoint; CheckpointError if missing or mismatched."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CheckpointError(f"checkpoint directory {directory} does not exist")
    for name in (CONFIG_FILE, F1_FILE, F2_FILE):
        if not (directory / name).is_file():
            raise CheckpointError(f"checkpoint {directory} lacks {name}")
    try:
        config = json.loads((directory / CONFIG_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"checkpoint {directory}: unreadable {CONFIG_FILE}: {err}") from err
    if not isinstance(config, dict) or config.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"checkpoint {directory}: {CONFIG_FILE} is not a darkdrawer "
                              "checkpoint config")
    if config.get("format_version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"checkpoint {directory}: format_version "
                              f"{config.get('format_version')!r}, this code reads "
                              f"{CHECKPOINT_VERSION}")
    _expect(config, "method", expect_method, directory)
    _expect(config, "sensor_names", expect_sensor_names, directory)
    _expect(config, "hand_hash", expect_hand_hash, directory)
    _expect(config, "object_set_hash", expect_object_set_hash, directory)
    try:
        spec = model_spec(config["method"])
        f1 = spec.f1(config_from_dict(spec.f1_config, config["f1"]["config"]))
        f2 = spec.f2(config_from_dict(spec.f2_config, config["f2"]["config"]))
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"checkpoint {directory}: bad model config: {err}") from err
    for name, model in ((F1_FILE, f1), (F2_FILE, f2)):
        try:
            model.load_state_dict(load_file(str(directory / name)), strict=True)
        except (SafetensorError, OSError, RuntimeError, ValueError) as err:
            raise CheckpointError(f"checkpoint {directory}: cannot load {name}: {err}") from err
        model.eval()
    stored = config.get("normalisation", {})
    for key, values in _normalisation(f1, f2).items():
        for buf, vals in values.items():
            kept = stored.get(key, {}).get(buf)
            if kept is None or len(kept) != len(vals) or not all(
                    math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9) for a, b in zip(kept, vals,
                                                                                   strict=True)):
                raise CheckpointError(f"checkpoint {directory}: {key} buffer {buf} in the "
                                      f"weights does not match {CONFIG_FILE}")
    return Checkpoint(f1=f1, f2=f2, config=config)
