"""The image query of an exploration policy: an image encoder that maps an object's picture to
where that pose's exploration lies in the policy's set-encoder space (the paper's f1, image to
the touch of the same pose, here to its embedding), so that a query image is matched to the
candidates' touch templates by nearest embedding (Table 3's image query).

It is the embedding methods' ``ImageEncoder`` (four stride-2 convolutions, one hidden layer),
trained by mean squared error on the training shapes' episodes: each image (64, 64) of the pose
an exploration started from, onto that exploration's embedding.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from darkdrawer.exploration.evidence import check_training
from darkdrawer.methods.encoders import ImageEncoder, ImageEncoderConfig


@dataclass(frozen=True)
class ImageQueryConfig:
    """How the image encoder is trained (saved with it)."""

    epochs: int = 40
    batch: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0

    def __post_init__(self):
        check_training(self, ("epochs", "batch"))


def fit(images: np.ndarray, targets: np.ndarray,
        cfg: ImageQueryConfig = ImageQueryConfig()) -> ImageEncoder:
    """An image encoder trained to map images (E, 64, 64) uint8 onto embeddings (E, D)."""
    images, targets = np.asarray(images), np.asarray(targets, np.float32)
    if images.ndim != 3 or images.dtype != np.uint8 or len(images) != len(targets) \
            or not len(images):
        raise ValueError(f"fit needs images (E, 64, 64) uint8 and as many embeddings (E, D), "
                         f"got {images.shape} {images.dtype} and {targets.shape}")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    net = ImageEncoder(ImageEncoderConfig(embed_dim=targets.shape[1]))
    net.fit_normalisation(images, np.zeros((len(images), net.config.n_touch)))
    x = torch.from_numpy(images).unsqueeze(1).float()
    y = torch.from_numpy(targets)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = nn.MSELoss()
    net.train()
    for _ in range(cfg.epochs):
        order = torch.from_numpy(rng.permutation(len(x)))
        for start in range(0, len(order), cfg.batch):
            idx = order[start:start + cfg.batch]
            loss = loss_fn(net(x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    return net.eval()


@torch.no_grad()
def embed(net: ImageEncoder, images: np.ndarray) -> np.ndarray:
    """Query embeddings (E, D) float32 of images (E, 64, 64) uint8, in the set encoder's space."""
    net.eval()
    x = torch.from_numpy(np.asarray(images, np.uint8)).unsqueeze(1).float()
    return net(x).numpy()


def state(net: ImageEncoder, cfg: ImageQueryConfig) -> dict:
    """What ``load`` rebuilds the encoder from: its shape, its training and its weights."""
    return {"encoder": asdict(net.config), "config": asdict(cfg), "weights": net.state_dict()}


def load(saved: dict) -> ImageEncoder:
    """The encoder ``state`` saved."""
    config = {k: tuple(v) if isinstance(v, list) else v for k, v in saved["encoder"].items()}
    net = ImageEncoder(ImageEncoderConfig(**config))
    net.load_state_dict(saved["weights"])
    return net.eval()
