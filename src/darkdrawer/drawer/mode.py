"""The drawer's two modes, one type: what differs between the clamped and the free drawer.

``clamped``, the paper's conditions: each object is held at its compartment's clamp point
while the hand explores it from the dock (scene.py), as the dataset's ``fixed`` scene does, and
the grasp (grasping.Grasp) runs from the dock, once. ``free``: the objects lie where they
settled, the hand finds them by touch and explores them as the ``drawer-free`` scene does
(episodes.py), and it grasps what it felt (grasping.FreeGrasp), again while the hand comes up
empty. Users name a mode at the edges (the CLI, the env's keyword arguments, DrawerConfig);
``get_mode`` turns the name into its Mode once.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from darkdrawer.drawer.grasping import FreeGrasp, Grasp

# Each mode's grasp, chosen by ``source`` on training objects only (never the novel ones);
# ``confirm_success``: its success over the 48 fresh confirmation placements of the search.
# The docs: docs/results.md, "Grasps" (the table), docs/selection-log.md, "The grasps".
TUNED = {
    "clamped": {
        "source": "darkdrawer tune-grasp --mode clamped --candidates 64 --rounds 1 --workers 2",
        "confirm_success": 0.979,
        "grasp": {"pre_fingers": 0.3836, "pre_abd": 1.5458, "pre_mcp": 0.0993, "pre_pip": 0.053,
                  "grip_abd": 1.041, "grip_mcp": 0.878, "grip_pip": 0.3653, "grip_dip": 0.5091,
                  "fingers": 1.1305, "dx": -0.0196, "dy": 0.0725, "dz": -0.0477, "flex": 0.6,
                  "pro": -0.6328},
    },
    "free": {
        "source": "darkdrawer tune-grasp --set procedural:300 --mode free --candidates 400 "
                  "--rounds 5 --trials 64 --seed 1 --workers 2",
        "confirm_success": 0.667,
        "grasp": {"pre_fingers": 0.0114, "pre_abd": 2.0, "pre_mcp": 0.5112, "pre_pip": 0.5972,
                  "grip_abd": 1.3287, "grip_mcp": 0.747, "grip_pip": 0.5498, "grip_dip": 0.2924,
                  "fingers": 0.9569, "wrist_flex": 0.3311, "wrist_pro": -0.0844,
                  "wrist_udev": -0.26, "spread": 0.2627, "height": 0.4135, "dx": -0.0002,
                  "dy": -0.0091, "press": 0.0245, "flex": -0.1322, "pro": -0.0175},
    },
}
# Grasps tried while the hand comes up empty. The free mode's 5: chosen on validation drawers,
# `darkdrawer grasp-score --set procedural-val:100 --attempts N --trials 96 --workers 2`.
ATTEMPTS = {"clamped": 1, "free": 5}
# Re-exploration of the two nearest candidates when the second's distance to the query is
# within ``recheck`` (relative) of the first's; None: never; 1e9: every time. The free
# mode's chosen on validation drawers of procedural-val:40 (docs/selection-log.md,
# "Re-exploring the nearest two"); the clamped mode's never searched.
RECHECK: dict[str, float | None] = {"clamped": None, "free": 1e9}


@dataclass(frozen=True)
class Mode:
    """One drawer mode: its name and everything that differs with it."""

    name: str  # what users write: "clamped" or "free"
    clamped: bool  # objects held at their clamp points while explored, grasped from the dock
    data_scene: str  # the store attribute ``scene`` of the episodes explored as this mode does
    grasp: Grasp | FreeGrasp  # the grasp chosen for it (TUNED), of the class the mode runs
    attempts: int  # grasps tried while the hand comes up empty
    recheck: float | None  # relative margin under which the nearest two are explored again

    def __reduce__(self):
        return get_mode, (self.name,)  # unpickled (in worker processes) as the registry's own

    def __str__(self) -> str:
        return self.name

    @property
    def space(self) -> dict[str, tuple[float, float]]:
        """The box the mode's grasp is searched in: name -> (low, high)."""
        return type(self.grasp).SPACE

    def make(self, values: dict) -> Grasp | FreeGrasp:
        """The mode's grasp with these numbers by name (a free grasp: and its ``regrasp``)."""
        rule = {"regrasp": values["regrasp"]} if "regrasp" in values else {}
        return type(self.grasp)(**{k: float(values[k]) for k in self.space}, **rule)

    def sample(self, rng: np.random.Generator) -> Grasp | FreeGrasp:
        """A grasp drawn uniformly from the mode's search box."""
        return self.make({k: rng.uniform(lo, hi) for k, (lo, hi) in self.space.items()})

    def grasp_of(self, overrides: dict | None = None) -> Grasp | FreeGrasp:
        """The grasp the mode runs: an override (mode or name -> grasp) of it, else its own."""
        return next((g for k, g in (overrides or {}).items() if get_mode(k) is self), self.grasp)

    def mismatch(self, checkpoint: dict | None) -> str | None:
        """Why a checkpoint (its metadata: the store scene it was trained on, ``fixed`` when it
        names none) does not fit this mode's exploration; None when it fits. Its routine
        always fits: the agent explores with the one it records (retrieval.explored_with)."""
        trained = (checkpoint or {}).get("scene", CLAMPED.data_scene)
        if trained == self.data_scene:
            return None
        return (f"the checkpoint was trained on the {trained!r} scene; the {self.name} mode "
                f"explores as the {self.data_scene!r} scene does (generate --scene)")


def _mode(name: str, clamped: bool, data_scene: str, grasp_class: type) -> Mode:
    return Mode(name, clamped, data_scene, grasp_class(**TUNED[name]["grasp"]), ATTEMPTS[name],
                RECHECK[name])


MODES = {m.name: m for m in (_mode("clamped", True, "fixed", Grasp),
                             _mode("free", False, "drawer-free", FreeGrasp))}
CLAMPED, FREE = MODES["clamped"], MODES["free"]
SCENES = {m.data_scene: m for m in MODES.values()}  # store scene -> the mode exploring so


def get_mode(mode: Mode | str) -> Mode:
    """The Mode named ``mode`` (a Mode: itself); a clear ValueError for another name."""
    if isinstance(mode, Mode):
        return MODES[mode.name]
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    return MODES[mode]


def scene_mode(scene: str) -> Mode:
    """The Mode whose episodes a store of scene ``scene`` holds; a clear ValueError for
    another scene."""
    if scene not in SCENES:
        raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")
    return SCENES[scene]


def load_grasp(path: str | Path) -> tuple[Mode, Grasp | FreeGrasp]:
    """A mode and its grasp from a JSON file of ``tune-grasp --out``."""
    raw = json.loads(Path(path).read_text())
    name = (raw.get("mode") or raw.get("kind")) if isinstance(raw, dict) else None
    numbers = raw.get("grasp", {}) if isinstance(raw, dict) else {}
    if name not in MODES:
        raise ValueError(f"{path}: not a grasp of tune-grasp (its mode {name!r} is not one of "
                         f"{', '.join(MODES)})")
    mode = MODES[name]
    missing = sorted(set(mode.space) - set(numbers))
    if missing:
        raise ValueError(f"{path}: not a grasp of tune-grasp (missing {', '.join(missing)})")
    return mode, mode.make(numbers)
