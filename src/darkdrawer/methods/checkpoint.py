"""Checkpoints: two networks in safetensors files and a JSON config saying how they were made.

A checkpoint directory holds ``f1.safetensors`` (the image side), ``f2.safetensors`` (the
touch side) and ``config.json``: the method's name, each network's class and config, their
normalisation statistics (checked against the weights on load), the sensor names, the hand
layout hash, the object set and whatever the method adds; ``digests.json``, written last, holds
the SHA-256 of each of those three files, checked when the checkpoint is read (a checkpoint
without it, or whose files differ, is refused unless ``verify`` is False). No pickle anywhere.
Which classes to build is the method's business (darkdrawer.methods.registry.load_model); this
module reads, writes and checks.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from darkdrawer import __version__, artefacts
from darkdrawer.jsonio import dumps_json

CHECKPOINT_FORMAT = "darkdrawer-checkpoint"
CHECKPOINT_VERSION = 1
F1_FILE, F2_FILE, CONFIG_FILE = "f1.safetensors", "f2.safetensors", "config.json"
DIGEST_FILE = "digests.json"  # {file: SHA-256 hex} of the three files above, written last
REQUIRED_META = ("object_names", "object_set_hash", "sensor_names", "hand_hash")
RESERVED = ("format", "format_version", "package_version", "method", "f1", "f2", "normalisation")


def _is_checkpoint(path: Path) -> bool:
    found = artefacts.read_json(path / CONFIG_FILE)
    return isinstance(found, dict) and found.get("format") == CHECKPOINT_FORMAT


CHECKPOINT_KIND = artefacts.Kind("darkdrawer checkpoint", True, _is_checkpoint)


class CheckpointError(ValueError):
    """A checkpoint is missing, unreadable, or made for another method, hand or sensors."""


def config_from_dict(cls: type, values: dict[str, Any]) -> Any:
    """Rebuild a config dataclass from its JSON dict (lists become tuples)."""
    known = {f.name for f in fields(cls)}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"{cls.__name__} has no fields {sorted(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def normalisation(f1: nn.Module, f2: nn.Module) -> dict[str, Any]:
    """Every buffer of both networks as flat lists: {"f1": {name: [...]}, "f2": {...}}."""
    def listed(t: torch.Tensor) -> Any:
        return t.detach().cpu().double().flatten().tolist()

    return {"f1": {k: listed(v) for k, v in f1.named_buffers()},
            "f2": {k: listed(v) for k, v in f2.named_buffers()}}


def save_checkpoint(directory: str | os.PathLike, method: str, f1: nn.Module, f2: nn.Module,
                    meta: dict[str, Any]) -> Path:
    """Write f1.safetensors, f2.safetensors, config.json (with ``meta``) and, last, their
    digests into ``directory``."""
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise ValueError(f"checkpoint meta lacks {missing}")
    clash = [k for k in RESERVED if k in meta]
    if clash:
        raise ValueError(f"checkpoint meta may not set {clash}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    config = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "package_version": __version__,
        "method": method,
        "f1": {"class": type(f1).__name__, "config": asdict(f1.config)},
        "f2": {"class": type(f2).__name__, "config": asdict(f2.config)},
        "normalisation": normalisation(f1, f2),
        **meta,
    }
    text = dumps_json(config)
    (directory / DIGEST_FILE).unlink(missing_ok=True)  # the old files' digests go first
    for name, model in ((F1_FILE, f1), (F2_FILE, f2)):
        tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
        save_file(tensors, str(directory / name), metadata={"format": CHECKPOINT_FORMAT})
    tmp = directory / (CONFIG_FILE + ".tmp")
    tmp.write_text(text + "\n")
    tmp.replace(directory / CONFIG_FILE)
    tmp = directory / (DIGEST_FILE + ".tmp")
    tmp.write_text(dumps_json(file_digests(directory)) + "\n")
    tmp.replace(directory / DIGEST_FILE)
    return directory


def file_digests(directory: Path) -> dict[str, str]:
    """The SHA-256 (hex) of a checkpoint's weights files and config.json, by file name."""
    return {name: hashlib.sha256((directory / name).read_bytes()).hexdigest()
            for name in (F1_FILE, F2_FILE, CONFIG_FILE)}


def checkpoint_digest(directory: Path) -> str | None:
    """A checkpoint's identity: the SHA-256 (hex) of its digests.json, which names every file's
    own; None without one."""
    path = Path(directory) / DIGEST_FILE
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


class CheckpointWarning(UserWarning):
    """A checkpoint read without its digests checked."""


def verify_files(directory: Path, verify: bool = True) -> None:
    """Check every file of a checkpoint against digests.json: CheckpointError naming the files
    that differ, or a missing digests.json; with ``verify`` False, a CheckpointWarning."""
    if not verify:
        warnings.warn(f"checkpoint {directory}: file digests not checked (asked to skip)",
                      CheckpointWarning, stacklevel=3)
        return
    kept = artefacts.read_json(directory / DIGEST_FILE)
    if not isinstance(kept, dict):
        raise CheckpointError(f"checkpoint {directory}: no readable {DIGEST_FILE}, so its files "
                              f"cannot be verified (written by an older darkdrawer, or "
                              f"unfinished); retrain it, or {artefacts.SKIP}")
    found = file_digests(directory)
    changed = [name for name, digest in found.items() if kept.get(name) != digest]
    if changed:
        raise CheckpointError(f"checkpoint {directory}: {', '.join(changed)} altered since it "
                              f"was written (its SHA-256 differs from {DIGEST_FILE}); retrain "
                              f"it, or {artefacts.SKIP}")



def checkpoint_dir(path: str | os.PathLike) -> Path:
    """The checkpoint directory a user named: itself, or ``checkpoint/`` of a run folder."""
    path = Path(path)
    if (path / CONFIG_FILE).is_file():
        return path
    if (path / "checkpoint" / CONFIG_FILE).is_file():
        return path / "checkpoint"
    runs = sorted(p.parent.parent.name for p in path.glob(f"*/checkpoint/{CONFIG_FILE}"))
    if runs:
        raise CheckpointError(f"{path} holds the runs of several methods ({', '.join(runs)}); "
                              f"name one, e.g. {path / runs[0]}")
    return path  # read_config says what is missing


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


def read_config(directory: str | os.PathLike, *, expect_sensor_names=None,
                expect_hand_hash: str | None = None, expect_object_set_hash: str | None = None,
                expect_method: str | None = None, verify: bool = True) -> dict[str, Any]:
    """config.json of a checkpoint, checked: files present and unaltered (unless ``verify`` is
    False), format, the expected fields."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CheckpointError(f"checkpoint directory {directory} does not exist")
    for name in (CONFIG_FILE, F1_FILE, F2_FILE):
        if not (directory / name).is_file():
            raise CheckpointError(f"checkpoint {directory} lacks {name}")
    verify_files(directory, verify)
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
    return config


def build_network(config: dict[str, Any], key: str, cls: type[nn.Module], config_cls: type,
                  directory: Path, **overrides: Any) -> nn.Module:
    """Network ``key`` ("f1" or "f2") of class ``cls`` from a checkpoint config, untrained."""
    entry = config.get(key)
    if not isinstance(entry, dict) or entry.get("class") != cls.__name__:
        found = entry.get("class") if isinstance(entry, dict) else entry
        raise CheckpointError(f"checkpoint {directory}: {key} is {found!r}, method "
                              f"{config.get('method')!r} builds {cls.__name__}")
    try:
        return cls(config_from_dict(config_cls, {**entry["config"], **overrides}))
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"checkpoint {directory}: bad {key} config: {err}") from err


def load_weights(directory: str | os.PathLike, config: dict[str, Any], f1: nn.Module,
                 f2: nn.Module) -> None:
    """Load both networks' weights (eval mode) and check their buffers against config.json."""
    directory = Path(directory)
    for name, model in ((F1_FILE, f1), (F2_FILE, f2)):
        try:
            model.load_state_dict(load_file(str(directory / name)), strict=True)
        except (SafetensorError, OSError, RuntimeError, ValueError) as err:
            raise CheckpointError(f"checkpoint {directory}: cannot load {name}: {err}") from err
        model.eval()
    stored = config.get("normalisation", {})
    for key, values in normalisation(f1, f2).items():
        for buf, vals in values.items():
            kept = stored.get(key, {}).get(buf)
            if kept is None or len(kept) != len(vals) or not all(
                    math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)
                    for a, b in zip(kept, vals, strict=True)):
                raise CheckpointError(f"checkpoint {directory}: {key} buffer {buf} in the "
                                      f"weights does not match {CONFIG_FILE}")
