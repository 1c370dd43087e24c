"""The embedding methods' settings chosen on validation objects, as data, each with its command.

SELECTED maps a registered method to the MethodConfig fields a validation search set for it;
every other field is MethodConfig's default, and KEPT lists the defaults that joint-sequence's
searches tried and kept (the other methods share them). Each command's search table and the
rule it followed: README, "Settings chosen on validation objects". A command's ``M`` is the
method's name; every command also takes ``--threads 1 --data data/procedural-1200x15.zarr
--novel-data data/default.zarr`` (DATA).
"""

from __future__ import annotations

from typing import Any, NamedTuple

DATA = "--threads 1 --data data/procedural-1200x15.zarr --novel-data data/default.zarr"
PROCEDURAL_VAL = "darkdrawer reproduce --method M --select-on data/procedural-val-100x15.zarr"
RANDOM_VAL = "darkdrawer reproduce --method M --select-on data/random-val40.zarr"
AT_T_LR = "--grid temperature=0.2 --grid lr={lr}"  # a random-val40 search at a method's T and lr


class Chosen(NamedTuple):
    """A setting's value and the command whose validation search chose it."""

    value: Any
    command: str


def _grid(method: str) -> str:
    return f"{PROCEDURAL_VAL} {DATA} --out runs/select/{method}"


def _on_random_val(lr: str, grid: str, out: str) -> str:
    return f"{RANDOM_VAL} {AT_T_LR.format(lr=lr)} {grid} {DATA} --out runs/select-rv40/{out}"


_BINS = "--grid touch_transform=log,linear --grid bins=25,50,100"
SELECTED: dict[str, dict[str, Chosen]] = {
    "joint": {
        "temperature": Chosen(0.2, _grid("joint")),
        "lr": Chosen(2e-3, _grid("joint")),
        "warmup": Chosen(0.05, _on_random_val("0.002", "--grid warmup=0.05,0.15",
                                              "joint-warmup")),
    },
    "contrastive": {
        "temperature": Chosen(0.2, _grid("contrastive")),
        "lr": Chosen(2e-3, _grid("contrastive")),
        "warmup": Chosen(0.05, _on_random_val("0.002", "--grid warmup=0.05 (and =0.15)",
                                              "contrastive-warmup-a (and -b)")),
    },
    "joint-sequence": {
        "temperature": Chosen(0.2, _grid("joint-sequence")),
        "lr": Chosen(2e-3, _grid("joint-sequence")),
        "bins": Chosen(100, _on_random_val("0.002", _BINS, "transform-bins")),
        "warmup": Chosen(0.05, _on_random_val("0.002", "--grid warmup=0.05,0.3", "warmup")),
    },
    "contrastive-sequence": {
        "temperature": Chosen(0.2, _grid("contrastive-sequence")),
        "lr": Chosen(1e-3, _grid("contrastive-sequence")),
        "bins": Chosen(100, _on_random_val("0.001", "--grid bins=25,50 (and =100)",
                                           "cs-a (and cs-b)")),
        "warmup": Chosen(0.15, _on_random_val("0.001", "--grid warmup=0.05,0.15", "cs-warmup")),
    },
}

# MethodConfig defaults that joint-sequence's random-val40 searches tried and kept: field ->
# the search's --grid and --out (M = joint-sequence, at T 0.2 and lr 0.002).
KEPT: dict[str, str] = {
    "steps": "--grid steps=210,420,840 --out runs/select-rv40/steps",
    "touch_transform": f"{_BINS} --out runs/select-rv40/transform-bins",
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
    "beta1": "--grid beta1=0.75 (and =0.9) --out runs/select-rv40/beta1-a (and -b)",
    "beta2": "--grid beta2=0.95,0.99 --out runs/select-rv40/beta2",
    "schedule": "--grid schedule=linear (and =constant --grid beta1=0.9) --out "
                "runs/select-rv40/schedule",
}


def selected(method: str) -> dict[str, Any]:
    """The MethodConfig overrides validation chose for ``method``: field -> value."""
    return {name: chosen.value for name, chosen in SELECTED[method].items()}
