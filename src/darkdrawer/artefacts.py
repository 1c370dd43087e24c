"""What a command may write over, checked before its work: the kinds of artefact and ``claim``.

Every ``--out`` names an artefact of one kind (a ``Kind``): a dataset store, a checkpoint, a
run folder, a LeRobot dataset (each defined beside the code that writes it), a folder of
pictures, a JSON result or a video (here). ``claim`` checks it before any
simulation or training:

- a path that does not exist yet is the command's to create, if it can be written there;
- an existing artefact of the command's own kind is replaced only with ``overwrite`` (or where
  it is the same run again: ``same`` says so), never one of another kind;
- a non-empty folder of anything else, the working folder or a folder above it, a file where a
  folder is needed (or the reverse) and a place that cannot be written are refused, naming the
  path, with nothing touched.

A URL (a store in object storage) is not a local path: its checks are the store's own
(dataset/lifecycle.py).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SKIP = "--skip-verify (verify=False) reads it as it is, with a warning"  # an artefact's
# integrity check refused it: what reads it anyway (said by the store's and checkpoint's checks)


class OutputError(ValueError):
    """An output path a command must not write: foreign, the working folder, or unwritable."""


def read_json(path: Path) -> Any:
    """The JSON in ``path``, or None when it is missing or not JSON."""
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None


def _only(suffixes: tuple[str, ...]) -> Callable[[Path], bool]:
    """A folder holding nothing but files of these suffixes (pictures, videos, arrays)."""
    return lambda path: all(p.is_file() and p.name.endswith(suffixes) for p in path.iterdir())


@dataclass(frozen=True)
class Kind:
    """A kind of artefact: its name in messages, whether it is a folder, and how one is known."""

    name: str
    folder: bool
    recognise: Callable[[Path], bool]


def _is_video(path: Path) -> bool:
    """An MP4 (its ftyp box) or a GIF, what sim.render.write_video writes."""
    with path.open("rb") as f:
        head = f.read(8)
    return head[4:8] == b"ftyp" or head[:4] == b"GIF8"


# the kinds of the layers' own artefacts are defined beside them: dataset.store.STORE_KIND,
# methods.checkpoint.CHECKPOINT_KIND, lerobot.LEROBOT_KIND, pipeline.RUN_KIND
FIGURES = Kind("folder of darkdrawer pictures", True, _only((".png", ".mp4", ".gif", ".npy")))
VIDEOS = Kind("folder of videos", True, _only((".mp4", ".gif")))
JSON = Kind("JSON file", False, lambda path: read_json(path) is not None)
VIDEO = Kind("video", False, _is_video)


def _working_folder(path: Path) -> bool:
    """Whether ``path`` is the working folder or a folder above it."""
    here, there = Path.cwd().resolve(), path.resolve()
    return there == here or there in here.parents


def writable(path: Path) -> None:
    """Refuse (OutputError) unless something can be created at ``path``: its nearest existing
    folder is a folder this process can write into (tried, so that it holds for root too)."""
    base = path if path.is_dir() else path.parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise OutputError(f"{path}: {base} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=base, prefix=".darkdrawer-probe-")
    except OSError as err:
        raise OutputError(f"{path}: cannot write into {base} ({err.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def claim(path: str | os.PathLike, kind: Kind, overwrite: bool = False,
          same: Callable[[Path], bool] | None = None) -> Path:
    """Check an output before the work (see the module's rules); the path. ``same(path)``: an
    existing artefact of ``kind`` there is this very run again, replaced without ``overwrite``;
    None: any artefact of the kind may be (the command itself decides, e.g. a store resumed)."""
    path = Path(path)
    if path.exists() and kind.folder and _working_folder(path):
        raise OutputError(f"{path}: is the working folder (or holds it); name a new folder")
    if path.is_dir() != kind.folder and path.exists():
        need = "a folder" if kind.folder else "a file"
        raise OutputError(f"{path}: exists and is not {need}; the output is {need} "
                          f"({kind.name})")
    occupied = path.is_dir() and any(path.iterdir()) or path.is_file()
    if occupied and not kind.recognise(path):
        raise OutputError(f"{path}: exists and is not a {kind.name}; nothing was written "
                          "(choose a new path, or move it away)")
    if occupied and not overwrite and same is not None and not same(path):
        raise OutputError(f"{path}: a {kind.name} of another run is there; pass --overwrite "
                          "to replace it")
    writable(path)
    return path
