"""Episode datasets: the arrays of an exploration dataset and their Zarr store."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EpisodeData:
    """In-memory episodes of one object set, as stored in a dataset."""

    touch: np.ndarray  # (N, T, 19) float32, newtons
    image: np.ndarray  # (N, 64, 64) uint8, grayscale object image in the episode's pose
    object: np.ndarray  # (N,) int64, index into object_names
    object_names: tuple[str, ...]
    object_splits: tuple[str, ...]  # "train" or "novel", one per object name
    sensor_names: tuple[str, ...]  # the 19 touch sensor names, in column order
    object_set_hash: str = ""
    hand_hash: str = ""
    pose: np.ndarray | None = None  # (N, 4) quaternion (w, x, y, z)

    def __len__(self) -> int:
        return int(self.object.shape[0])

    def mean_touch(self, steps: int | None = None) -> np.ndarray:
        """Touch averaged over the first ``steps`` steps (all when None): (N, 19) N."""
        touch = self.touch if steps is None else self.touch[:, :steps]
        return touch.mean(axis=1, dtype=np.float64).astype(np.float32)
