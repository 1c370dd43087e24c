"""Trained models shipped with the package: each a checkpoint folder under ``models/`` with its
card, loaded by name wherever a checkpoint is taken (``--checkpoint joint-sequence-free-felt``,
``darkdrawer.load_model("joint-sequence-free-felt")``).

A card (``card.json``) says what the model is (method, drawer mode), how it was made (the
command, the store it was trained on with that store's attribute digest), its figures
(Table 3 and the drawer, each with the command that measured it) and whether it is the best
shipped model of its mode, the drawer's default there. The checkpoint's files are verified by
their digests on every load, as any checkpoint's are.
"""

from __future__ import annotations

import json
import os
from functools import cache
from pathlib import Path
from typing import Any

MODELS_DIR = Path(__file__).parent / "models"
CARD_FILE = "card.json"
BASELINE = "pixel-template"  # the no-learning identifier, asked for by this name


@cache
def cards() -> dict[str, dict[str, Any]]:
    """Every shipped model's card, by name (the folder's name), sorted."""
    found = {}
    for folder in sorted(MODELS_DIR.glob(f"*/{CARD_FILE}")):
        found[folder.parent.name] = json.loads(folder.read_text())
    return found


def path(name: str) -> Path:
    """The checkpoint folder of the shipped model ``name``; KeyError naming the others."""
    if name not in cards():
        raise KeyError(f"no shipped model {name!r}; shipped: {', '.join(cards()) or 'none'} "
                       f"(`darkdrawer models`), or {BASELINE!r}")
    return MODELS_DIR / name


def resolve(checkpoint: str | os.PathLike) -> Path:
    """A checkpoint as a user named it: an existing path as it is, else a shipped model's."""
    given = Path(checkpoint)
    if given.exists() or os.fspath(checkpoint) not in cards():
        return given
    return path(os.fspath(checkpoint))


def best(mode: str) -> str | None:
    """The shipped model the drawer uses by default in ``mode`` ("clamped" or "free")."""
    return next((name for name, card in cards().items() if card.get("best_for") == mode), None)


def size_bytes(name: str) -> int:
    """The bytes the shipped model ``name`` takes in the package (its folder's files)."""
    return sum(p.stat().st_size for p in path(name).iterdir() if p.is_file())


# The check that a shipped model still works as a model: its retrieval figure on a small store
# of the default set's novel objects, in its mode's scene, explored as its training store was
# (check_store), recomputed and compared with the one its card records.
CHECK_SCENES = {"clamped": "fixed", "free": "drawer-free"}


def check_store(mode: str, aim: str = "centre") -> dict[str, Any]:
    """The GenerateConfig fields of the check store of a model of ``mode`` ("clamped" or
    "free") whose training episodes were explored with ``aim`` (the free scene's)."""
    store = {"object_set": "default", "episodes_per_object": 2, "steps": 500, "seed": 0,
             "scene": CHECK_SCENES[mode]}
    return store if aim == "centre" else {**store, "aim": aim}
CHECK_FIGURE = ("image_to_touch mAP over the novel objects' episodes of the check store "
                "(evaluation.retrieval.novel_map)")

