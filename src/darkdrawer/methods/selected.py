"""The embedding methods' settings chosen on validation objects, as data, each with its command.

SELECTED maps a registered method to the MethodConfig fields a validation search set for it;
every other field is MethodConfig's default, and KEPT lists the defaults that joint-sequence's
searches tried and kept (the other methods share them). Each command's search table and the
rule it followed: docs/selection-log.md.
"""

from __future__ import annotations

from typing import Any, NamedTuple

DATA = "--threads 1 --data data/procedural-1200x15.zarr --novel-data data/default.zarr"
PROCEDURAL_VAL = "--select-on data/procedural-val-100x15.zarr"  # in-family validation shapes
RANDOM_VAL = "--select-on data/random-val40.zarr"  # 40 third-party meshes, out of every family


class Chosen(NamedTuple):
    """A setting's value and the command whose validation search chose it."""

    value: Any
    command: str


def _grid(method: str) -> str:
    """Its declared grid (temperature x lr) searched on procedural-val: the command."""
    return (f"darkdrawer reproduce --method {method} {PROCEDURAL_VAL} {DATA} "
            f"--out runs/select/{method}")


def _val40(method: str, lr: float, axes: str, out: str) -> str:
    """A search of ``axes`` ("name=v1,v2") on random-val40 at the method's chosen temperature
    and ``lr``: the command."""
    grid = " ".join(f"--grid {axis}" for axis in ("temperature=0.2", f"lr={lr:g}", axes))
    return (f"darkdrawer reproduce --method {method} {RANDOM_VAL} {grid} {DATA} "
            f"--out runs/select-rv40/{out}")


_JS, _CS = "joint-sequence", "contrastive-sequence"
SELECTED: dict[str, dict[str, Chosen]] = {
    "joint": {
        "temperature": Chosen(0.2, _grid("joint")),
        "lr": Chosen(2e-3, _grid("joint")),
        "warmup": Chosen(0.05, _val40("joint", 2e-3, "warmup=0.05,0.15", "joint-warmup")),
    },
    "contrastive": {
        "temperature": Chosen(0.2, _grid("contrastive")),
        "lr": Chosen(2e-3, _grid("contrastive")),
        "warmup": Chosen(0.05, _val40("contrastive", 2e-3, "warmup=0.05,0.15",
                                      "contrastive-warmup-a and -b (one point each)")),
    },
    _JS: {
        "temperature": Chosen(0.2, _grid(_JS)),
        "lr": Chosen(2e-3, _grid(_JS)),
        "bins": Chosen(100, _val40(_JS, 2e-3, "touch_transform=log,linear --grid bins=25,50,100",
                                   "transform-bins")),
        "warmup": Chosen(0.05, _val40(_JS, 2e-3, "warmup=0.05,0.3", "warmup")),
    },
    _CS: {
        "temperature": Chosen(0.2, _grid(_CS)),
        "lr": Chosen(1e-3, _grid(_CS)),
        "bins": Chosen(100, _val40(_CS, 1e-3, "bins=25,50,100", "cs-a and cs-b (two commands)")),
        "warmup": Chosen(0.15, _val40(_CS, 1e-3, "warmup=0.05,0.15", "cs-warmup")),
    },
}

# MethodConfig defaults that joint-sequence's random-val40 searches tried and kept: field -> the
# search's own --grid and --out, added to _val40(_JS, 2e-3, ...)'s others (their order:
# docs/selection-log.md).
KEPT: dict[str, str] = {
    "steps": "--grid steps=210,420,840 --out runs/select-rv40/steps",
    "touch_transform": "--grid touch_transform=log,linear --grid bins=25,50,100 --out "
                       "runs/select-rv40/transform-bins",
    "width": "--grid width=0.5,1,2 --out runs/select-rv40/width",
    "shift_px": "--grid shift_px=0,4,8 --out runs/select-rv40/shift",
    "align_weight": "--grid align_weight=0.5,1,2 --out runs/select-rv40/align",
    "embed_dim": "--grid embed_dim=32,128 --out runs/select-rv40/embed",
    "image_layers": "--grid image_layers=3,5 --out runs/select-rv40/layers",
    "kernel_size": "--grid kernel_size=3,9 --out runs/select-rv40/kernel",
    "brightness": "--grid brightness=0,0.4 --out runs/select-rv40/brightness",
    "raw_weight": "--grid raw_weight=0.03,0.3 --out runs/select-rv40/raw",
    "weight_decay": "--grid weight_decay=1e-5,1e-3 --out runs/select-rv40/wd",
    "batch_size": "--grid batch_size=128,512 --out runs/select-rv40/batch",
    "image_kernel": "--grid image_kernel=5,7 --out runs/select-rv40/image-kernel",
    "sequence_stride": "--grid sequence_stride=1,3 --out runs/select-rv40/seq-stride",
    "beta1": "--grid beta1=0.75,0.9 --out runs/select-rv40/beta1-a and -b (two commands)",
    "beta2": "--grid beta2=0.95,0.99 --out runs/select-rv40/beta2",
    "schedule": "--grid schedule=linear --out runs/select-rv40/schedule (and --grid "
                "schedule=constant --grid beta1=0.9)",
}


def selected(method: str) -> dict[str, Any]:
    """The MethodConfig overrides validation chose for ``method``: field -> value."""
    return {name: chosen.value for name, chosen in SELECTED[method].items()}
