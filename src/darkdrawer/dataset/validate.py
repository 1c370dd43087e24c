"""``darkdrawer inspect``: validate a dataset store and summarise it, with an image grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import zarr
from PIL import Image

from darkdrawer.dataset import integrity, location
from darkdrawer.dataset.store import ARRAYS, SCHEMA, SCHEMA_VERSION
from darkdrawer.objects import load_object_set
from darkdrawer.sim import hand
from darkdrawer.sim.render import IMAGE_SIZE

GRID_EXAMPLES = 6  # example images per object in the grid


def _read_chunks(arr, problems: list[str], name: str):
    """Yield (start, block) over ``arr``'s chunks, read integrity.VERIFY_BATCH at a time (a
    batch that fails, chunk by chunk), recording unreadable ones in ``problems``."""
    step = arr.chunks[0]
    for run in range(0, arr.shape[0], step * integrity.VERIFY_BATCH):
        stop = min(run + step * integrity.VERIFY_BATCH, arr.shape[0])
        try:
            batch = arr[run:stop]
        except Exception:  # noqa: BLE001 - a damaged chunk in it: found below, one by one
            batch = None
        for start in range(run, stop, step):
            if batch is not None:
                yield start, batch[start - run:start - run + step]
                continue
            try:
                yield start, arr[start:start + step]
            except Exception as err:  # noqa: BLE001 - a damaged chunk is a finding, not a crash
                problems.append(f"{name}[{start}:{start + step}]: unreadable chunk ({err})")


def inspect_store(path) -> dict:
    """Validate shapes, finiteness, counts, hashes, completeness (which units are not done),
    the checksums' presence and every chunk against its checksum; summarise per object.
    ``path``: a folder or URL."""
    path = location.normalize(path)
    problems: list[str] = []
    report: dict = {"path": str(path), "problems": problems}
    try:
        root = zarr.open_group(location.zarr_path(path), mode="r")
        attrs = dict(root.attrs)
    except Exception as err:  # noqa: BLE001
        problems.append(f"not a readable Zarr store ({err})")
        report["ok"] = False
        return report
    if attrs.get("schema") != SCHEMA:
        problems.append(f"schema is {attrs.get('schema')!r}, expected {SCHEMA!r}")
        report["ok"] = False
        return report
    if attrs.get("schema_version") != SCHEMA_VERSION:
        problems.append(f"schema version {attrs.get('schema_version')}, this darkdrawer reads "
                        f"{SCHEMA_VERSION}")
    cfg, objset = attrs.get("config", {}), attrs.get("object_set", {})
    names = objset.get("names", [])
    e = cfg.get("episodes_per_object", 0)
    n = len(names) * e
    report.update(complete=bool(attrs.get("complete")), episodes=n, objects=len(names),
                  config=cfg, resimulated_episodes=attrs.get("resimulated_episodes"))
    expected = {
        "touch": (n, cfg.get("steps"), len(hand.TOUCH_SENSORS)),
        "image": (n, IMAGE_SIZE, IMAGE_SIZE),
        "object": (n,), "pose": (n, 4), "seed": (n,), "attempts": (n,),
    }
    arrays = {}
    for name in ARRAYS:
        if name not in root:
            problems.append(f"array {name!r} is missing")
        elif tuple(root[name].shape) != expected[name]:
            problems.append(f"{name} has shape {tuple(root[name].shape)}, expected "
                            f"{expected[name]}")
        else:
            arrays[name] = root[name]
    problems += [f"{finding} ({remedy})" for finding, remedy in integrity.gaps(root)]
    problems += [problem for _, problem in integrity.verify(root)[0]]
    if attrs.get("sensor_names") != list(hand.TOUCH_SENSORS):
        problems.append("sensor names differ from this darkdrawer's hand")
    if attrs.get("hand_hash") != hand.hand_hash():
        problems.append(f"hand layout hash {attrs.get('hand_hash')} differs from this "
                        f"darkdrawer's {hand.hand_hash()}")
    try:
        current = load_object_set(objset.get("name", "?"), decompose=attrs.get(
            "config", {}).get("decompose", "auto")).content_hash()
        if current != objset.get("content_hash"):
            problems.append(f"object set {objset.get('name')!r} hash {objset.get('content_hash')}"
                            f" differs from the current set's {current}")
    except Exception as err:  # noqa: BLE001 - a user folder may be gone: note, go on
        report["object_set_note"] = f"could not reload the object set to check its hash: {err}"
    if "touch" in arrays:
        mean = np.zeros((n, len(hand.TOUCH_SENSORS)))
        for start, block in _read_chunks(arrays["touch"], problems, "touch"):
            if not np.isfinite(block).all():
                problems.append(f"touch[{start}:{start + len(block)}]: non-finite values")
            mean[start:start + len(block)] = np.nan_to_num(block).mean(axis=1)
        report["mean_touch_profile"] = {
            name: mean[i * e:(i + 1) * e].mean(0).round(4).tolist() for i, name in
            enumerate(names)
        }
    if "object" in arrays:
        objs = np.concatenate([b for _, b in _read_chunks(arrays["object"], problems, "object")]
                              or [np.zeros(0, int)])
        if len(objs) == n:
            counts = np.bincount(objs, minlength=len(names))[:len(names)]
            report["episodes_per_object"] = dict(zip(names, counts.tolist(), strict=True))
            if attrs.get("complete") and not (counts == e).all():
                problems.append(f"episodes per object are not all {e}: {counts.tolist()}")
    for name in ("image", "pose", "seed", "attempts"):
        if name in arrays:
            for _ in _read_chunks(arrays[name], problems, name):
                pass
    report["ok"] = not problems
    return report


def image_grid(path, out: Path, per_object: int = GRID_EXAMPLES) -> Path:
    """A PNG grid of example images: one row per object, ``per_object`` columns."""
    root = zarr.open_group(location.zarr_path(path), mode="r")
    e = root.attrs["config"]["episodes_per_object"]
    names = root.attrs["object_set"]["names"]
    k = min(per_object, e)
    size = IMAGE_SIZE
    grid = np.zeros((size * len(names), size * k), np.uint8)
    for i in range(len(names)):
        grid[size * i:size * (i + 1)] = np.concatenate(list(root["image"][i * e:i * e + k]), axis=1)
    Image.fromarray(grid).save(out)
    return Path(out)
