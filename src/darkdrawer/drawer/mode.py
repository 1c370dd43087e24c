"""The drawer's two modes, one type: what differs between the clamped and the free drawer.

``clamped``, the paper's conditions: each object is held at its compartment's clamp point
while the hand explores it from the dock (scene.py), as the dataset's ``fixed`` scene does, and
the grasp (grasping.Grasp) runs from the dock. ``free``: the objects lie where they settled,
the hand finds them by touch and explores them as the ``drawer-free`` scene does (episodes.py),
and it grasps what it felt (grasping.FreeGrasp). What the agent does in a mode (its grasp's
numbers, attempts, explorations) is its Policy (policy.py). Users name a mode at the edges
(the CLI, the env's keyword arguments, DrawerConfig); ``get_mode`` turns the name into its
Mode once.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from darkdrawer.drawer.grasping import ByHeight, FreeGrasp, Grasp, Portfolio


@dataclass(frozen=True)
class Mode:
    """One drawer mode: its name and what its scene is."""

    name: str  # what users write: "clamped" or "free"
    clamped: bool  # objects held at their clamp points while explored, grasped from the dock
    data_scene: str  # the store attribute ``scene`` of the episodes explored as this mode does
    grasp_class: type  # the grasp it runs: Grasp (from the dock) or FreeGrasp (from the felt)

    def __reduce__(self):
        return get_mode, (self.name,)  # unpickled (in worker processes) as the registry's own

    def __str__(self) -> str:
        return self.name

    @property
    def space(self) -> dict[str, tuple[float, float]]:
        """The box the mode's grasp is searched in: name -> (low, high)."""
        return self.grasp_class.SPACE

    def make(self, values: dict) -> Grasp | FreeGrasp | Portfolio | ByHeight:
        """The mode's grasp with these numbers by name (a free grasp: and its ``regrasp``; a
        free portfolio: each grasp's in ``portfolio``; a height-chosen one: ``by_height``);
        ValueError naming what is missing."""
        for kind in ("portfolio", "by_height"):
            if kind in values and self.grasp_class is not FreeGrasp:
                raise ValueError(f"a {kind.replace('_', ' ')} grasp is the free mode's, not the "
                                 f"{self.name} mode's")
        if "portfolio" in values:
            return Portfolio(tuple(self.make(g) for g in values["portfolio"]))
        if "by_height" in values:
            two = values["by_height"]
            missing = sorted({"low", "high", "below"} - set(two))
            if missing:
                raise ValueError(f"a height-chosen grasp missing {', '.join(missing)}")
            return ByHeight(self.make(two["low"]), self.make(two["high"]), float(two["below"]))
        missing = sorted(set(self.space) - set(values))
        if missing:
            raise ValueError(f"missing {', '.join(missing)}")
        rule = {"regrasp": values["regrasp"]} if "regrasp" in values else {}
        return self.grasp_class(**{k: float(values[k]) for k in self.space}, **rule)

    def sample(self, rng: np.random.Generator) -> Grasp | FreeGrasp:
        """A grasp drawn uniformly from the mode's search box."""
        return self.make({k: rng.uniform(lo, hi) for k, (lo, hi) in self.space.items()})

    def mismatch(self, checkpoint: dict | None) -> str | None:
        """Why a checkpoint (its metadata: the store scene it was trained on, ``fixed`` when it
        names none) does not fit this mode's exploration; None when it fits. Its routine
        always fits: the agent explores with the one it records (retrieval.explored_with)."""
        trained = (checkpoint or {}).get("scene", CLAMPED.data_scene)
        if trained == self.data_scene:
            return None
        return (f"the checkpoint was trained on the {trained!r} scene; the {self.name} mode "
                f"explores as the {self.data_scene!r} scene does (generate --scene)")


MODES = {m.name: m for m in (Mode("clamped", True, "fixed", Grasp),
                             Mode("free", False, "drawer-free", FreeGrasp))}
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


def load_grasp(path: str | Path) -> tuple[Mode, Grasp | FreeGrasp | Portfolio | ByHeight]:
    """A mode and its grasp (a free one: or portfolio, or height-chosen pair) from a JSON file
    of ``tune-grasp --out``."""
    raw = json.loads(Path(path).read_text())
    name = (raw.get("mode") or raw.get("kind")) if isinstance(raw, dict) else None
    numbers = raw.get("grasp", {}) if isinstance(raw, dict) else {}
    if name not in MODES:
        raise ValueError(f"{path}: not a grasp of tune-grasp (its mode {name!r} is not one of "
                         f"{', '.join(MODES)})")
    mode = MODES[name]
    try:
        return mode, mode.make(numbers)
    except ValueError as err:  # numbers missing, or another mode's kind of grasp
        raise ValueError(f"{path}: not a grasp of tune-grasp ({err})") from None
