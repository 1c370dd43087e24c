"""A store while it is generated: created, resumed or repaired, finished with its statistics.

Generation (generation.py) writes into a store only through here: a store with another config,
a complete one or an older one without checksums is refused with the flag that replaces it.
"""

from __future__ import annotations

import json
from dataclasses import asdict

import mujoco
import numpy as np
import zarr
from zarr.codecs import BloscCodec

import darkdrawer
from darkdrawer.dataset import integrity, location
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.location import StoreError
from darkdrawer.dataset.store import ARRAYS, SCHEMA, SCHEMA_VERSION
from darkdrawer.drawer.policy import AIMS
from darkdrawer.objects import ObjectSet
from darkdrawer.sim import hand, routine, scene
from darkdrawer.sim.render import IMAGE_SIZE


def _config_attrs(cfg: GenerateConfig) -> dict:
    """The config as the store records it: the paper's routine and the centre's aim left out, so
    that a store of them is the same, to the byte, as one written before either had names."""
    config = asdict(cfg)
    if config["routine"] == routine.ROUTINE_NAME:
        del config["routine"]
    if config["aim"] == AIMS[0]:
        del config["aim"]
    return config


def _store_attrs(cfg: GenerateConfig, objects: ObjectSet) -> dict:
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "package_version": darkdrawer.__version__,
        "mujoco_version": mujoco.__version__,
        "config": _config_attrs(cfg),
        "object_set": {
            "name": objects.name,
            "names": objects.names,
            "splits": [o.split for o in objects.objects],
            "families": [o.family for o in objects.objects],
            "content_hash": objects.content_hash(),
            "object_hashes": [o.content_hash() for o in objects.objects],
        },
        "sensor_names": list(hand.TOUCH_SENSORS),
        "hand_hash": hand.hand_hash(),
        "hand_version": hand.HAND_VERSION,
        "routine": {"name": cfg.routine, "version": routine.ROUTINES[cfg.routine][1],
                    "phases": routine.phase_bounds(cfg.steps, routine.named(cfg.routine))},
        "timestep_s": scene.TIMESTEP,
        "scene": cfg.scene,
        "backend": cfg.backend,
        "complete": False,
    }


def _identity(attrs: dict) -> dict:
    """The parts of the attributes that must match for a store to be resumed."""
    keys = ("schema_version", "package_version", "config", "object_set", "hand_hash", "routine")
    found = json.loads(json.dumps({k: attrs.get(k) for k in keys}))
    (found["object_set"] or {}).pop("object_hashes", None)  # implied by its content_hash
    return found


def _create(where, cfg: GenerateConfig, objects: ObjectSet) -> zarr.Group:
    n = len(objects.objects) * cfg.episodes_per_object
    units = -(-n // cfg.unit_size)
    root = zarr.open_group(location.zarr_path(where), mode="w", zarr_format=3)
    blosc = (BloscCodec(cname="zstd", clevel=3, shuffle="bitshuffle"),)
    c, sensors, size = cfg.unit_size, len(hand.TOUCH_SENSORS), IMAGE_SIZE
    specs = {
        "touch": ((n, cfg.steps, sensors), "float32", (c, cfg.steps, sensors)),
        "image": ((n, size, size), "uint8", (c, size, size)),
        "object": ((n,), "int32", (c,)),
        "pose": ((n, 4), "float64", (c, 4)),
        "seed": ((n,), "uint64", (c,)),
        "attempts": ((n,), "uint8", (c,)),
    }
    for name, (shape, dtype, chunks) in specs.items():
        root.create_array(name, shape=shape, dtype=dtype, chunks=chunks, compressors=blosc,
                          fill_value=0)
    root.create_array("done", shape=(units,), dtype="bool", chunks=(1,), fill_value=False)
    integrity.create(root, units, ARRAYS)
    root.attrs.update(_store_attrs(cfg, objects))
    return root


def _reopen_damaged(path, root: zarr.Group, cfg: GenerateConfig,
                    objects: ObjectSet) -> zarr.Group:
    """A complete store with its damaged units (chunk checksums failing) marked not done."""
    if _identity(dict(root.attrs)) != _identity(_store_attrs(cfg, objects)):
        raise StoreError(f"{path}: --repair needs the store's own config "
                         f"({root.attrs.get('config')})")
    problems, note = integrity.verify(root)
    if note is not None:
        raise StoreError(f"{path}: {note}; there is nothing to repair against")
    for unit in sorted({u for u, _ in problems}):
        root["done"][unit] = False
    root.attrs["complete"] = False
    return root


def open_for_writing(path, cfg: GenerateConfig, objects: ObjectSet, overwrite: bool,
                     repair: bool = False) -> zarr.Group:
    """The store at ``path`` ready for generating ``cfg``: new, resumed or (``repair``) its
    damaged units reopened; a clear StoreError for a store it must not touch."""
    if not location.exists(path):
        return _create(path, cfg, objects)
    try:
        root = zarr.open_group(location.zarr_path(path), mode="r+")
        attrs = dict(root.attrs)
    except Exception as err:  # noqa: BLE001 - any unreadable store: report, never guess
        if overwrite:
            return _create(path, cfg, objects)
        raise StoreError(f"{path}: exists but is not a readable store ({err}); "
                         "pass --overwrite to replace it") from err
    if overwrite:
        return _create(path, cfg, objects)
    if attrs.get("complete") and repair:
        return _reopen_damaged(path, root, cfg, objects)
    if attrs.get("complete"):
        raise StoreError(f"{path}: a complete dataset is already there; pass --overwrite to "
                         "replace it")
    if _identity(attrs) != _identity(_store_attrs(cfg, objects)):
        raise StoreError(f"{path}: an unfinished dataset with another config is there "
                         f"({attrs.get('config')}); pass --overwrite to replace it")
    if integrity.CHECKSUM not in root:
        raise StoreError(f"{path}: an unfinished store of an older darkdrawer, without chunk "
                         "checksums; pass --overwrite to replace it")
    return root


def record_device(path, root: zarr.Group, device: str) -> None:
    """Record the warp backend's device; refuse to mix devices in one store."""
    started = root.attrs.get("backend_device", device)
    if started != device:
        raise StoreError(f"{path}: generation started on the {started} device; resuming on "
                         f"{device} would mix two devices' arithmetic (--device {started})")
    root.attrs["backend_device"] = device


def finalize(root: zarr.Group, means: dict[int, np.ndarray] | None = None) -> None:
    """Mark the store complete, record per-sensor statistics of episode-averaged touch and,
    last, the attributes' digest;
    ``means`` maps a unit to its episodes' averaged touch (k, 19) where already known (the
    units generated in this run), the others are read back."""
    mean = _mean_touch(root, means or {})
    attempts = root["attempts"][:]
    root.attrs.update({
        "complete": True,
        "resimulated_episodes": int((attempts > 1).sum()),
        "stats": {
            "mean_touch_mean": mean.mean(0).tolist(),
            "mean_touch_std": mean.std(0).tolist(),
            "mean_touch_max": mean.max(0).tolist(),
            "touched_fraction": (mean > 1e-6).mean(0).tolist(),
        },
    })
    integrity.seal(root)


def mean_touch(touch: np.ndarray) -> np.ndarray:
    """Episode-averaged touch: (k, T, 19) float32 N -> (k, 19) float64 N."""
    return touch.mean(axis=1, dtype=np.float64)


def _mean_touch(root: zarr.Group, known: dict[int, np.ndarray]) -> np.ndarray:
    """Episode-averaged touch of every episode, unit by unit (chunks are units), from
    ``known`` or read: (N, 19) N."""
    touch = root["touch"]
    step = touch.chunks[0]
    return np.concatenate([
        known[i // step] if i // step in known else mean_touch(touch[i:i + step])
        for i in range(0, touch.shape[0], step)
    ]) if touch.shape[0] else np.zeros((0, touch.shape[2]))
