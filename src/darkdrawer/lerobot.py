"""LeRobot's dataset format (LeRobotDataset v3.0), written and read with pyarrow alone, so that
the core needs neither lerobot nor its torch pin. The format alone: the drawer's episodes
(drawer/recording.py) and the stores' (dataset/export.py) each say their own features.

A dataset folder holds ``meta/info.json`` (fps, features with dtype, shape and names),
``meta/stats.json`` (min, max, mean, std, count and the 1-99 % quantiles of every feature),
``meta/tasks.parquet``, ``meta/episodes/chunk-000/file-000.parquet`` (each episode's length,
task, frame range, data file and statistics) and ``data/chunk-CCC/file-FFF.parquet`` (one row
per frame, episodes appended until a file holds DATA_FILE_MB). Images are PNGs inside the
Parquet rows (LeRobot's "image" dtype), grey replicated to LeRobot's three channels. What
LeRobot has no column for (the drawer's objects and target, an episode's object and pose) is
in ``meta/darkdrawer.json``. Frame t holds the observation at step t, the action taken on it
and what the env returned after it (``next.*``), as LeRobot's recordings do.
"""

from __future__ import annotations

import io
import json
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from darkdrawer import artefacts
from darkdrawer.jsonio import dumps_json
from darkdrawer.sim import hand
from darkdrawer.sim.scene import TIMESTEP

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # files per chunk folder, as LeRobot
DATA_FILE_MB = 100  # a data file is closed once it holds this much, as LeRobot
QUANTILES = (1, 10, 50, 90, 99)  # %, the quantiles LeRobot's statistics carry
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_FILE = "meta/episodes/chunk-000/file-000.parquet"
INDEX_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")
FPS = round(1 / TIMESTEP)  # frames a second: one per control step, as the envs step
ACTION_NAMES = tuple(j for j, _ in hand.JOINT_ACTUATORS) + tuple(s for s, _ in hand.SLIDES)
QPOS_NAMES = hand.JOINT_NAMES + tuple(s for s, _ in hand.SLIDES)  # the envs' "qpos", in order


def _pyarrow():
    try:
        import pyarrow as pa  # noqa: PLC0415
        import pyarrow.parquet as pq  # noqa: PLC0415
    except ImportError as e:
        raise ImportError("LeRobot datasets need pyarrow: pip install darkdrawer[lerobot]") from e
    return pa, pq


@dataclass(frozen=True)
class Feature:
    """One LeRobot feature: dtype ("float32", "float64", "int64", "bool", "image"), shape,
    names."""

    dtype: str
    shape: tuple[int, ...]
    names: tuple[str, ...] | None = None

    def to_json(self) -> dict[str, Any]:
        """The feature as info.json writes it."""
        names = (["height", "width", "channels"] if self.dtype == "image"
                 else None if self.names is None else list(self.names))
        return {"dtype": self.dtype, "shape": list(self.shape), "names": names}


def _index_features() -> dict[str, Feature]:
    return {"timestamp": Feature("float32", (1,)),
            **{k: Feature("int64", (1,)) for k in INDEX_FEATURES[1:]}}


def png(image: np.ndarray) -> bytes:
    """A grey image (H, W) uint8 as the PNG bytes of its RGB copy (H, W, 3)."""
    from PIL import Image  # noqa: PLC0415

    out = io.BytesIO()
    Image.fromarray(np.repeat(np.asarray(image, np.uint8)[..., None], 3, axis=2)).save(
        out, format="PNG", compress_level=6)
    return out.getvalue()


def feature_stats(values: np.ndarray, image: bool = False) -> dict[str, np.ndarray]:
    """LeRobot's statistics of one feature over frames, values (T, ...): min, max, mean, std,
    count and the QUANTILES; an image's (T, H, W) uint8 per channel in [0, 1], shape (3, 1, 1)."""
    if image:
        flat = np.asarray(values, np.float64).reshape(-1) / 255.0
        per = lambda x: np.full((3, 1, 1), x)  # noqa: E731 - grey: every channel the same
    else:
        flat = np.asarray(values, np.float64).reshape(len(values), -1)
        per = lambda x: x  # noqa: E731
    axis = None if image else 0
    stats = {"min": per(flat.min(axis=axis)), "max": per(flat.max(axis=axis)),
             "mean": per(flat.mean(axis=axis)), "std": per(flat.std(axis=axis)),
             "count": np.array([len(values)])}
    for q in QUANTILES:
        stats[f"q{q:02d}"] = per(np.quantile(flat, q / 100, axis=axis))
    return stats


def aggregate_stats(per_episode: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One feature's statistics over episodes from each episode's (feature_stats): exact count,
    min, max, mean and std; quantiles frame-weighted means of the episodes' (as LeRobot)."""
    counts = np.array([float(s["count"][0]) for s in per_episode])
    shape = (-1,) + (1,) * (np.ndim(per_episode[0]["mean"]))
    w = (counts / counts.sum()).reshape(shape)
    means = np.stack([s["mean"] for s in per_episode])
    mean = (means * w).sum(axis=0)
    var = ((np.stack([s["std"] for s in per_episode]) ** 2 + (means - mean) ** 2) * w).sum(axis=0)
    out = {"min": np.min([s["min"] for s in per_episode], axis=0),
           "max": np.max([s["max"] for s in per_episode], axis=0),
           "mean": mean, "std": np.sqrt(var), "count": np.array([int(counts.sum())])}
    for q in QUANTILES:
        out[f"q{q:02d}"] = (np.stack([s[f"q{q:02d}"] for s in per_episode]) * w).sum(axis=0)
    return out


def _is_lerobot(path: Path) -> bool:
    found = artefacts.read_json(path / "meta" / "info.json")
    return isinstance(found, dict) and "codebase_version" in found


LEROBOT_KIND = artefacts.Kind("LeRobot dataset", True, _is_lerobot)


def check_output(root, overwrite: bool = False) -> Path:
    """Refuse (OutputError) a ``root`` that a writer must not write: anything but a LeRobot
    dataset, or one without ``overwrite``; its path."""
    root = artefacts.claim(root, LEROBOT_KIND)
    if root.exists() and any(root.iterdir()) and not overwrite:
        raise artefacts.OutputError(f"{root}: a LeRobot dataset is already there; pass "
                                    "--overwrite to replace it")
    return root


class LeRobotWriter:
    """A LeRobotDataset v3.0 written episode by episode into ``root`` (which must not exist,
    unless ``overwrite``), at ``fps`` frames a second, with ``features`` (name -> Feature).

    It writes into a hidden sibling folder that close() moves into place, so that a folder
    being replaced stays whole until the new one is: an interrupted run loses nothing."""

    def __init__(self, root, fps: int, features: dict[str, Feature], *,
                 robot_type: str = "darkdrawer-mpl-hand", overwrite: bool = False):
        self.pa, self.pq = _pyarrow()
        self.final = check_output(root, overwrite)
        self.root = self.final.with_name(f".{self.final.name}.partial")
        if self.root.exists():  # an interrupted run's
            shutil.rmtree(self.root)
        self.root.mkdir(parents=True)
        self.fps, self.robot_type = int(fps), robot_type
        self.features = {**features, **_index_features()}
        self.tasks: dict[str, int] = {}
        self.episodes: list[dict[str, Any]] = []
        self.extra: list[dict[str, Any]] = []
        self.frames = 0
        self._file, self._writer, self._bytes = 0, None, 0
        self._schema = self.pa.schema([(k, self._arrow_type(f)) for k, f in self.features.items()],
                                      metadata={"huggingface": json.dumps(self._hf_features())})

    def _arrow_type(self, f: Feature):
        pa = self.pa
        if f.dtype == "image":
            return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
        scalar = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(),
                  "bool": pa.bool_()}[f.dtype]
        return scalar if f.shape == (1,) else pa.list_(scalar, f.shape[0])

    def _hf_features(self) -> dict[str, Any]:
        """The data files' schema as Hugging Face datasets describes it."""
        out: dict[str, Any] = {}
        for k, f in self.features.items():
            if f.dtype == "image":
                out[k] = {"_type": "Image"}
            elif f.shape == (1,):
                out[k] = {"dtype": f.dtype, "_type": "Value"}
            else:
                out[k] = {"feature": {"dtype": f.dtype, "_type": "Value"}, "length": f.shape[0],
                          "_type": "List"}
        return {"info": {"features": out}}

    def add_episode(self, frames: dict[str, np.ndarray], task: str,
                    extra: dict[str, Any] | None = None) -> None:
        """Append one episode: ``frames`` maps every feature but the index ones to (T, *shape)
        values (an image feature: one (H, W) uint8 image, the same in every frame, or (T, H,
        W)); ``extra`` (JSON-ready) goes to meta/darkdrawer.json."""
        missing = set(self.features) - set(INDEX_FEATURES) - set(frames)
        unknown = set(frames) - set(self.features)
        if missing or unknown:
            raise ValueError(f"episode features: missing {sorted(missing)}, unknown "
                             f"{sorted(unknown)}")
        n = next(len(v) for k, v in frames.items() if self.features[k].dtype != "image")
        ep = len(self.episodes)
        task_index = self.tasks.setdefault(task, len(self.tasks))
        columns: dict[str, Any] = {
            "timestamp": np.arange(n, dtype=np.float32) / self.fps,
            "frame_index": np.arange(n), "episode_index": np.full(n, ep),
            "index": np.arange(self.frames, self.frames + n), "task_index": np.full(n, task_index)}
        stats = {}
        for k, f in self.features.items():
            if k in columns:
                stats[k] = feature_stats(columns[k])
                continue
            value = np.asarray(frames[k])
            if f.dtype == "image":
                images = value if value.ndim == 3 else value[None]
                if images.shape[1:] != f.shape[:2] or len(images) not in (1, n):
                    raise ValueError(f"{k}: images {value.shape} for {n} frames of {f.shape}")
                blobs = [png(im) for im in images]
                columns[k] = [{"bytes": blobs[i if len(images) > 1 else 0],
                               "path": f"frame-{i:06d}.png"} for i in range(n)]
                stats[k] = feature_stats(images, image=True)
                continue
            value = value.reshape(n, *f.shape).astype(f.dtype)
            columns[k] = value[:, 0] if f.shape == (1,) else list(value)
            stats[k] = feature_stats(value)
        table = self.pa.table({k: self.pa.array(columns[k], type=self._schema.field(k).type)
                               for k in self.features}, schema=self._schema)
        if self._writer is not None and self._bytes >= DATA_FILE_MB * 2**20:
            self._writer.close()
            self._writer, self._file, self._bytes = None, self._file + 1, 0
        if self._writer is None:
            path = self.root / DATA_PATH.format(**self._where())
            path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = self.pq.ParquetWriter(path, self._schema)
        self._writer.write_table(table)
        self._bytes += table.nbytes
        self.episodes.append({"episode_index": ep, "tasks": [task], "length": n,
                              **{f"data/{k}": v for k, v in self._where().items()},
                              "dataset_from_index": self.frames,
                              "dataset_to_index": self.frames + n,
                              "stats": stats})
        self.extra.append({"episode_index": ep, **(extra or {})})
        self.frames += n

    def _where(self) -> dict[str, int]:
        return {"chunk_index": self._file // CHUNKS_SIZE, "file_index": self._file % CHUNKS_SIZE}

    def close(self, about: dict[str, Any] | None = None) -> Path:
        """Write the metadata (``about``, JSON-ready, into meta/darkdrawer.json) and move the
        dataset into place (replacing what was there): the folder."""
        if self._writer is not None:
            self._writer.close()
        if not self.episodes:
            raise ValueError("a LeRobot dataset needs at least one episode")
        pa, pq = self.pa, self.pq
        meta = self.root / "meta"
        (meta / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
        tasks = sorted(self.tasks, key=self.tasks.get)
        index = {"index_columns": ["__index_level_0__"], "columns": [  # pandas: task -> index
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None}], "column_indexes": []}
        pq.write_table(pa.table({"task_index": pa.array([self.tasks[t] for t in tasks],
                                                        pa.int64()),
                                 "__index_level_0__": pa.array(tasks, pa.large_string())},
                                metadata={"pandas": json.dumps(index)}), meta / "tasks.parquet")
        rows = []
        for e in self.episodes:
            row = {k: v for k, v in e.items() if k != "stats"}
            for name, s in e["stats"].items():
                row.update({f"stats/{name}/{k}": v.tolist() for k, v in s.items()})
            rows.append({**row, "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0})
        pq.write_table(pa.Table.from_pylist(rows), self.root / EPISODES_FILE)
        stats = {name: {k: v.tolist() for k, v in aggregate_stats(
            [e["stats"][name] for e in self.episodes]).items()} for name in self.features}
        (meta / "stats.json").write_text(dumps_json(stats))
        n = len(self.episodes)
        (meta / "info.json").write_text(dumps_json({
            "codebase_version": CODEBASE_VERSION, "robot_type": self.robot_type,
            "total_episodes": n, "total_frames": self.frames, "total_tasks": len(tasks),
            "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
            "video_files_size_in_mb": 200, "fps": self.fps, "splits": {"train": f"0:{n}"},
            "data_path": DATA_PATH, "video_path": None,
            "features": {k: f.to_json() for k, f in self.features.items()}}))
        (meta / "darkdrawer.json").write_text(dumps_json({**(about or {}),
                                                          "episodes": self.extra}))
        old = self.final.with_name(f".{self.final.name}.old")
        if self.final.exists():
            if old.exists():
                shutil.rmtree(old)
            self.final.rename(old)
        self.root.rename(self.final)
        if old.exists():
            shutil.rmtree(old)
        self.root = self.final
        return self.final


def read_frames(root) -> dict[str, np.ndarray]:
    """Every frame of a dataset written here, by feature: numeric (N, *shape), images (N, H, W)
    uint8 (the first channel), with the index features."""
    pa, pq = _pyarrow()
    from PIL import Image  # noqa: PLC0415

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    out = {}
    for k, f in info["features"].items():
        column = table.column(k).combine_chunks()
        if f["dtype"] == "image":  # each distinct picture decoded once (a query's every frame)
            pngs, decoded = column.field("bytes").to_pylist(), {}
            for png in pngs:
                if png not in decoded:
                    decoded[png] = np.asarray(Image.open(io.BytesIO(png)))[..., 0]
            out[k] = np.stack([decoded[png] for png in pngs])
        else:
            values = column.flatten() if pa.types.is_fixed_size_list(column.type) else column
            out[k] = values.to_numpy(zero_copy_only=False).astype(f["dtype"]).reshape(
                len(column), *f["shape"])
    return out


def named(dtype: str, names: Iterable[str]) -> Feature:
    """A vector feature of one value per name."""
    names = tuple(names)
    return Feature(dtype, (len(names),), names)
