"""Identification by touch: the Identifier contract and the nearest choice.

An identifier maps query images and explored touch into one space; the agent picks the
explored object whose embedded touch is nearest (Euclidean) to the embedded query. Touch comes
per step, (B, T, 19): an identifier may average it (the pixel templates, the paper's f2 on averaged
touch) or read the sequence. Learned identifiers for checkpoints come from ``darkdrawer.methods``;
the pixel-template baseline is baseline.py's.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from darkdrawer.sim import hand, render


class Identifier(Protocol):
    """What the agent needs: one space where a query image and explored touch are compared."""

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Embedding of query images: (B, 64, 64) uint8 -> (B, D)."""

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Embedding of B explorations' per-step touch: (B, T, 19) float32 N -> (B, D)."""


def explorer_of(identifier):
    """The learned exploration an identifier explores by (agent.Explorer; a set encoder of
    ``explore-train`` carries one), or None: the routine."""
    return getattr(identifier, "explorer", None)


class InHandCheck:
    """The search's ``identifier`` with a ``checker`` trained on touch felt in hand (a store of
    the aim "hand"): the agent feels the nearest two compartments' objects in hand and the
    checker chooses between them (Agent.check_in_hand). It embeds as the identifier does."""

    def __init__(self, identifier: Identifier, checker: Identifier):
        aim = (getattr(checker, "checkpoint", None) or {}).get("aim", "centre")
        if aim != "hand":
            raise ValueError("the in-hand check needs a model trained on touch felt in hand (a "
                             f"store of `generate --aim hand`), got one of the aim {aim!r}")
        self.identifier, self.checker = identifier, checker
        self.checkpoint = getattr(identifier, "checkpoint", None)  # the search's metadata

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """The identifier's: (B, 64, 64) uint8 -> (B, D)."""
        return self.identifier.embed_query(images)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """The identifier's: (B, T, 19) N -> (B, D)."""
        return self.identifier.embed_touch(touch)

    def to(self, device: str) -> InHandCheck:
        """Both networks moved to ``device``, where they have any."""
        moved = [m.to(device) if hasattr(m, "to") else m for m in (self.identifier, self.checker)]
        return InHandCheck(*moved)


def check_images(images: np.ndarray) -> np.ndarray:
    """Return ``images`` if they are (B, 64, 64) uint8, else raise a clear ValueError."""
    images = np.asarray(images)
    size = render.IMAGE_SIZE
    if images.dtype != np.uint8 or images.ndim != 3 or images.shape[1:] != (size, size):
        raise ValueError(f"query images must be ({size}, {size}) uint8 grayscale (a batch: "
                         f"(B, {size}, {size})), got shape {images.shape} dtype {images.dtype}")
    return images


def check_touch(touch: np.ndarray) -> np.ndarray:
    """``touch`` as (B, T, 19) float32 N, or a clear ValueError for any other shape."""
    touch = np.asarray(touch, np.float32)
    sensors = len(hand.TOUCH_SENSORS)
    if touch.ndim != 3 or touch.shape[2] != sensors or not touch.shape[1]:
        raise ValueError(f"touch must be per-step (B, T, {sensors}) with T >= 1, got shape "
                         f"{touch.shape}")
    return touch


def embed_query(identifier: Identifier, query: np.ndarray) -> np.ndarray:
    """The embedded query image (64, 64) uint8: (D,) float64."""
    return np.asarray(identifier.embed_query(check_images(query[None])), np.float64)[0]


def embed_touch(identifier: Identifier, touch: np.ndarray) -> np.ndarray:
    """The embedded explorations (p, T, 19) N: (p, D) float64."""
    return np.asarray(identifier.embed_touch(check_touch(touch)), np.float64)


def nearest(query: np.ndarray, touch: np.ndarray) -> tuple[int, np.ndarray]:
    """The embedded touch (p, D) nearest (Euclidean) the embedded query (D,), the first of a
    tie: index, and the distances (p,)."""
    dist = np.linalg.norm(touch - query, axis=1)
    return int(dist.argmin()), dist


def choose(identifier: Identifier, query: np.ndarray,
           touch: np.ndarray) -> tuple[int, np.ndarray]:
    """Object whose embedded touch (p, T, 19) N is nearest the query's (64, 64): index, (p,)."""
    return nearest(embed_query(identifier, query), embed_touch(identifier, touch))
