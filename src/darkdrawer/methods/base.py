"""The method interface: what every method knows how to do, and what a trained one offers.

A method (``Method``) trains on a store under the protocol and rebuilds its networks from a
checkpoint's config. A trained method (``Model``) holds two networks, ``f1`` on the image side
and ``f2`` on the touch side, and maps both modalities into one space where a query image and
explored touch are compared: ``embed_query`` and ``embed_touch``. That space is Table 3's
"embedded" column and what the drawer's agent decides by; ``raw_query`` / ``raw_touch`` give
Table 3's "raw" column. Every command (reproduce, train, evaluate, retrieve), the report and
the Gymnasium envs reach methods through this interface and the registry
(darkdrawer.methods.registry); a new method registers there and gets all of them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.methods.protocol import ProtocolConfig, RunSettings
from darkdrawer.methods.training import resolve_device

CHUNK = 1024  # episodes per batch when embedding touch sequences (bounds memory)


@dataclass(frozen=True)
class Description:
    """How a method describes itself in reports: its kind and notes on its tables."""

    kind: str  # "baseline" or "method"
    summary: str  # one sentence: what the method is
    table1: str = ""  # how Table 1 is computed, when it differs from the paper's f2 classifier
    table3: str = ""  # what Table 3's raw and embedded spaces are
    figures: tuple[tuple[str, str], ...] = ()  # (file, caption) overrides of the report's figures
    label_free: bool = False  # training never reads object labels


class Model(ABC):
    """A trained method: f1 (image side) and f2 (touch side), and the space they share."""

    method: Method
    f1: nn.Module
    f2: nn.Module
    config: dict[str, Any]  # how it was trained; saved into the checkpoint's config.json
    checkpoint: dict[str, Any] | None = None  # the config.json it was loaded from, if any

    def record(self) -> dict[str, Any]:
        """What a result names of this model: its shipped name (None for another checkpoint),
        checkpoint folder, method and digest (the SHA-256 of its digests.json); None for each
        where it was not loaded from one."""
        checkpoint = self.checkpoint or {}
        return {"kind": "checkpoint", "shipped": checkpoint.get("shipped"),
                "checkpoint": checkpoint.get("directory"), "method": checkpoint.get("method"),
                "digest": checkpoint.get("digest")}

    def to(self, device: str) -> Model:
        """Both networks moved to ``device`` ("auto", "cpu" or "cuda") for inference; self."""
        where = resolve_device(device)
        self.f1.to(where)
        self.f2.to(where)
        return self

    @abstractmethod
    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Query images (N, 64, 64) uint8 -> their embeddings (N, D) float32."""

    @abstractmethod
    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Explored touch (N, T, 19) N, per step -> its embeddings (N, D) float32."""

    @abstractmethod
    def raw_query(self, images: np.ndarray) -> np.ndarray:
        """Query images (N, 64, 64) uint8 -> predicted touch features (N, 19) (Table 3 raw)."""

    @abstractmethod
    def raw_touch(self, touch: np.ndarray) -> np.ndarray:
        """Explored touch (N, T, 19) N -> its touch features (N, 19) (Table 3 raw)."""

    @abstractmethod
    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """Episode-averaged touch predicted from images (N, 64, 64) uint8: (N, 19) N."""

    @abstractmethod
    def classify(self, data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Table 1's guesses: the train-object class (n_test,) of each test episode from true
        touch ("ground_truth_haptics") and from its image ("predicted_haptics")."""

    def table3_spaces(self, pool: EpisodeData, flat: np.ndarray
                      ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Table 3's spaces over the pool's episodes ``flat``: name -> (templates, queries).

        touch_to_touch has true-touch queries: the ceiling a perfect image side would reach.
        """
        touch, images = pool.touch[flat], pool.image[flat]
        emb = chunked(self.embed_touch, touch)
        return {"raw": (chunked(self.raw_touch, touch), self.raw_query(images)),
                "embedded": (emb, self.embed_query(images)),
                "touch_to_touch": (emb, emb)}


class Method(ABC):
    """One registered method: trains a Model on a store, and rebuilds one from a checkpoint."""

    name: str
    description: Description
    # The declared grid a selection tries (reproduce --select-on): (setting, values) pairs.
    search_space: tuple[tuple[str, tuple[Any, ...]], ...] = ()

    def variant(self, overrides: dict[str, Any]) -> Method:
        """This method with ``overrides`` of its settings (a point of ``search_space``)."""
        if overrides:
            raise ValueError(f"method {self.name!r} has no settings to choose, got {overrides}")
        return self

    @abstractmethod
    def train(self, data: EpisodeData, splits: dict[str, np.ndarray], settings: RunSettings,
              progress: bool = True) -> tuple[Model, dict[str, dict]]:
        """Train on ``splits["train"]`` (validated on ``splits["val"]``): model, histories."""

    @abstractmethod
    def build(self, config: dict[str, Any], directory: Path) -> Model:
        """Untrained networks of this method from a checkpoint's config.json (CheckpointError)."""

    def extra_results(self, model: Model, data: EpisodeData, splits: dict[str, np.ndarray],
                      settings: RunSettings, protocol: ProtocolConfig, progress: bool = True
                      ) -> tuple[dict[str, Any], dict[str, dict]]:
        """Results beyond Tables 1 and 3 (the paper's Table 2, say) and their histories."""
        return {}, {}


def chunked(fn, touch: np.ndarray, chunk: int = CHUNK) -> np.ndarray:
    """``fn`` over touch (N, T, 19) in chunks of episodes, concatenated: (N, ...)."""
    parts = [fn(np.ascontiguousarray(touch[i:i + chunk])) for i in range(0, len(touch), chunk)]
    return np.concatenate(parts) if parts else fn(touch[:0])


def mean_touch(touch: np.ndarray) -> np.ndarray:
    """Episode-averaged touch (N, 19) float32 N of touch sequences (N, T, 19), as the dataset's."""
    return touch.mean(axis=1, dtype=np.float64).astype(np.float32)
