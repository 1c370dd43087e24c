"""Episode datasets: the open Zarr v3 layout, and reading it back (verified).

Layout (plain Zarr; read it with ``zarr`` and numpy alone):

- ``touch`` (N, T, 19) float32, newtons; ``image`` (N, 64, 64) uint8; ``object`` (N,) int32;
  ``pose`` (N, 4) float64 quaternion (w, x, y, z); ``seed`` (N,) uint64, the seed of the pose;
  ``attempts`` (N,) uint8, simulations it took (> 1: re-simulated after an unstable run);
  ``done`` (U,) bool, one flag per unit of ``unit_size`` episodes (generation progress);
  ``checksum`` (U, 6) uint64, each unit's chunk digests (dataset/integrity.py).
- Attributes: schema and version, the scene (``fixed``: the paper's, the object on a ball
  joint; ``drawer-free``: the free drawer's, drawer/episodes.py), the physics backend, object
  set (names, splits, families, content hash, each object's geometry hash), sensor names,
  hand layout hash, routine name and version, the generation config, the package version,
  ``complete`` and, once complete, per-sensor statistics.

Generation lives in dataset/generation.py; stores are folders or fsspec URLs
(dataset/location.py).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import zarr

from darkdrawer import artefacts
from darkdrawer.dataset import integrity, location
from darkdrawer.dataset.location import StoreError
from darkdrawer.sim.routine import ROUTINE_NAME

SCHEMA = "darkdrawer-episodes"
SCHEMA_VERSION = 1
ARRAYS = ("touch", "image", "object", "pose", "seed", "attempts")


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
    seed: np.ndarray | None = None  # (N,) uint64, each episode's pose seed: its identity
    scene: str = "fixed"  # the exploration scene the episodes come from: a drawer Mode's data_scene
    routine: str = ROUTINE_NAME  # the exploration routine (sim.routine.ROUTINES)
    aim: str = "centre"  # the free scene: where the routine ran (drawer.policy.AIMS)
    object_hashes: tuple[str, ...] | None = None  # geometry hash per object; None: older store

    def __len__(self) -> int:
        return int(self.object.shape[0])

    def mean_touch(self, steps: int | None = None) -> np.ndarray:
        """Touch averaged over the first ``steps`` steps (all when None): (N, 19) N."""
        touch = self.touch if steps is None else self.touch[:, :steps]
        return touch.mean(axis=1, dtype=np.float64).astype(np.float32)

def open_store(path) -> zarr.Group:
    """Open a complete dataset store (a path or URL) for reading; clear StoreError when it is
    not one."""
    path = location.normalize(path)
    if not location.exists(path):
        raise StoreError(f"{path}: no dataset store here (run `darkdrawer generate` first)")
    root = zarr.open_group(location.zarr_path(path), mode="r")
    if root.attrs.get("schema") != SCHEMA:
        raise StoreError(f"{path}: not a darkdrawer dataset (schema {root.attrs.get('schema')!r})")
    if not root.attrs.get("complete"):
        raise StoreError(f"{path}: generation has not finished; rerun the same `darkdrawer "
                         "generate` command to resume it")
    return root


def _is_store(path) -> bool:
    found = artefacts.read_json(path / "zarr.json")
    return isinstance(found, dict) and found.get("attributes", {}).get("schema") == SCHEMA


STORE_KIND = artefacts.Kind("darkdrawer dataset store", True, _is_store)


class StoreWarning(UserWarning):
    """A store read without its integrity verified."""


def verify_store(path, root: zarr.Group | None = None) -> None:
    """Check that every unit of a complete store is done and checksummed, and every chunk
    against its checksums: StoreError naming the units not done, the missing checksums, or
    the missing or altered chunks."""
    root = root if root is not None else open_store(path)
    found = integrity.gaps(root)
    if found:
        shown = "; ".join(f"{finding} ({remedy})" for finding, remedy in found)
        raise StoreError(f"{path}: unverifiable store: {shown}. {artefacts.SKIP}")
    problems, _ = integrity.verify(root)
    if problems:
        shown = "; ".join(p for _, p in problems[:3]) + (
            f"; and {len(problems) - 3} more" if len(problems) > 3 else "")
        raise StoreError(f"{path}: damaged store, {len(problems)} chunk(s) fail their "
                         f"checksums: {shown}. `darkdrawer generate --repair` with the store's "
                         f"command regenerates the damaged units; {artefacts.SKIP}")


def load_episodes(path, verify: bool = True) -> EpisodeData:
    """Read a complete store (a path or URL) into memory: touch (N, T, 19), images
    (N, 64, 64), labels; refused (StoreError) unless every unit is done and every chunk
    matches its checksum, unless ``verify`` is False (then a StoreWarning says what is
    unchecked)."""
    root = open_store(path)
    if verify:
        verify_store(path, root)
    else:
        unchecked = "".join(f"; {finding}" for finding, _ in integrity.gaps(root))
        warnings.warn(f"{path}: chunk checksums not verified (asked to skip){unchecked}",
                      StoreWarning, stacklevel=2)
    attrs = root.attrs
    objset = attrs["object_set"]
    return EpisodeData(
        touch=root["touch"][:],
        image=root["image"][:],
        object=root["object"][:].astype(np.int64),
        object_names=tuple(objset["names"]),
        object_splits=tuple(objset["splits"]),
        sensor_names=tuple(attrs["sensor_names"]),
        object_set_hash=objset["content_hash"],
        hand_hash=attrs["hand_hash"],
        pose=root["pose"][:],
        seed=root["seed"][:],
        scene=attrs.get("scene", "fixed"),  # stores from before the free drawer: the fixed one
        routine=attrs.get("routine", {}).get("name", ROUTINE_NAME),
        aim=attrs.get("config", {}).get("aim", "centre"),
        object_hashes=tuple(objset["object_hashes"]) if "object_hashes" in objset else None,
    )
