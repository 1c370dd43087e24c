"""Grasps: a preshape, a descent, a closing and a wedging, in 14 numbers, one per grasp kind.

A grasp runs from a base (slide targets, m): the compartment's dock in the clamped mode (the
object held at its clamp point), in the free mode the dock about the object's top as the claw
felt it (agent.py). Its keyframes: the thumb and fingers preshape, the hand lowers ``dz`` below
the base (and ``dx``, ``dy`` aside), the thumb and fingers close, then wrist flexion and
pronation wedge the object. Kinds (KINDS): the clamped mode has one grasp; the free mode two,
``free-low`` for objects whose top the claw felt below LOW_TOP and ``free`` for the taller
ones. Each kind's default was chosen by ``darkdrawer tune-grasp`` on training objects only
(tune.py); none is ever fit on the novel objects that the drawer's results are reported on.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from darkdrawer.drawer.scene import SLIDES
from darkdrawer.sim import hand, routine

GRASP_STEPS = 200  # control steps of the grasp keyframes


@dataclass(frozen=True)
class Grasp:
    """One grasp's 14 numbers (rad, m)."""

    pre_fingers: float  # MCP target of the four fingers in the preshape (rad)
    pre_abd: float  # thumb preshape: ABD, MCP, PIP (rad)
    pre_mcp: float
    pre_pip: float
    grip_abd: float  # thumb closed: ABD, MCP, PIP, DIP (rad)
    grip_mcp: float
    grip_pip: float
    grip_dip: float
    fingers: float  # MCP target of the four fingers closed (rad)
    dx: float  # m, the grasp's offset from the base along x
    dy: float  # m, the grasp's offset from the base along y
    dz: float  # m, slide_z target of the closing, relative to the base
    flex: float  # wrist flexion of the wedge (rad)
    pro: float  # wrist pronation of the wedge (rad)

    def keyframes(self) -> tuple[routine.Keyframe, ...]:
        """The grasp's keyframes, slides relative to the base."""
        at = {"slide_x": self.dx, "slide_y": self.dy}
        pre = {"thumb_ABD": self.pre_abd, "thumb_MCP": self.pre_mcp, "thumb_PIP": self.pre_pip,
               "thumb_DIP": 0.0, **at, **{f"{f}_MCP": self.pre_fingers for f in hand.FINGERS}}
        grip = {"thumb_ABD": self.grip_abd, "thumb_MCP": self.grip_mcp,
                "thumb_PIP": self.grip_pip, "thumb_DIP": self.grip_dip, **at,
                "slide_z": self.dz, **{f"{f}_MCP": self.fingers for f in hand.FINGERS}}
        return (routine.Keyframe("preshape", 2, pre),
                routine.Keyframe("lower", 4, {**pre, "slide_z": self.dz}),
                routine.Keyframe("close", 5, grip),
                routine.Keyframe("wedge", 2, {**grip, "wrist_FLEX": self.flex,
                                              "wrist_PRO": self.pro}))

    def controls(self, base: np.ndarray) -> np.ndarray:
        """Actuator targets of the grasp from ``base`` (3,) m: (GRASP_STEPS, 16)."""
        ctrl = routine.controls(GRASP_STEPS, self.keyframes())
        ctrl[:, SLIDES] += base
        return ctrl

    def to_json(self) -> dict:
        """The 14 numbers by name."""
        return {k: round(float(v), 4) for k, v in asdict(self).items()}


# The random search's box (tune.py samples uniformly in it); the closing's depth DZ by mode,
# below the clamp point (clamped) or below the felt top (free).
SPACE = {
    "pre_fingers": (0.0, 0.9), "pre_abd": (0.3, 1.8), "pre_mcp": (0.0, 0.8),
    "pre_pip": (0.0, 0.8), "grip_abd": (1.0, 2.05), "grip_mcp": (0.3, 1.03),
    "grip_pip": (0.3, 1.03), "grip_dip": (-0.8, 0.8), "fingers": (0.9, 1.6),
    "dx": (-0.07, 0.05), "dy": (-0.04, 0.14), "flex": (-0.2, 0.6), "pro": (-0.7, 0.7),
}
DZ = {"clamped": (-0.09, -0.02), "free": (-0.14, -0.02), "free-low": (-0.12, -0.03)}  # m
KINDS = {"clamped": ("clamped",), "free": ("free", "free-low")}  # the grasp kinds of each mode
ALL_KINDS = tuple(kind for kinds in KINDS.values() for kind in kinds)
LOW_TOP = 0.05  # m, free mode: an object felt lower than this gets the free-low grasp


def mode_of(kind: str) -> str:
    """The drawer mode a grasp kind belongs to (ValueError for an unknown kind)."""
    for mode, kinds in KINDS.items():
        if kind in kinds:
            return mode
    raise ValueError(f"unknown grasp kind {kind!r}; kinds: {', '.join(ALL_KINDS)}")


def kind_for(mode: str, top: float | None) -> str:
    """The grasp kind for an object felt with its top ``top`` m above the floor (free mode)."""
    if mode == "clamped":
        return "clamped"
    return "free-low" if top is not None and top < LOW_TOP else "free"


def space(kind: str) -> dict[str, tuple[float, float]]:
    """The search box of a ``kind`` grasp: name -> (low, high)."""
    return {**SPACE, "dz": DZ[kind]}


def sample(rng: np.random.Generator, kind: str) -> Grasp:
    """A grasp drawn uniformly from ``kind``'s search box."""
    return Grasp(**{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in space(kind).items()})


# Chosen on the 11 default training objects (each comment: the success over the 48 fresh
# confirmation placements) by `darkdrawer tune-grasp --workers 2` with, per kind:
#   clamped:  --kind clamped --candidates 64 --rounds 1
#   free:     --kind free --candidates 96 --rounds 3 --seed 1
#   free-low: --kind free-low --candidates 96 --rounds 3 --seed 1
DEFAULTS = {
    "clamped": Grasp(0.3836, 1.5458, 0.0993, 0.053, 1.041, 0.878, 0.3653, 0.5091, 1.1305, -0.0196,
                     0.0725, -0.0477, 0.6, -0.6328),  # 0.979 on training objects
    "free": Grasp(0.3995, 0.3, 0.3601, 0.1534, 1.2667, 0.3, 0.6161, 0.2938, 1.3754, -0.0434, 0.1097,
                  -0.1347, 0.5099, -0.42),  # 0.521 on training objects
    "free-low": Grasp(0.3171, 1.679, 0.1239, 0.7815, 1.3422, 0.7343, 0.7692, -0.0628, 1.0294,
                      0.0035, 0.0462, -0.0792, -0.2, 0.7),  # 0.083 on training objects
}


def default_grasps(mode: str, overrides: dict[str, Grasp] | None = None) -> dict[str, Grasp]:
    """The grasps of drawer mode ``mode`` by kind: those chosen on training objects, with
    ``overrides`` (kind -> Grasp) in their place."""
    return {kind: DEFAULTS[kind] for kind in KINDS[mode]} | (overrides or {})


def load_grasp(path: str | Path) -> tuple[str, Grasp]:
    """A grasp kind and grasp from a JSON file of ``tune-grasp --out``."""
    raw = json.loads(Path(path).read_text())
    names = [f.name for f in fields(Grasp)]
    numbers = raw.get("grasp", {}) if isinstance(raw, dict) else {}
    missing = sorted(set(names) - set(numbers))
    if missing or "kind" not in raw:
        raise ValueError(f"{path}: not a grasp of tune-grasp (missing "
                         f"{', '.join(missing or ['kind'])})")
    mode_of(raw["kind"])
    return raw["kind"], Grasp(**{k: float(numbers[k]) for k in names})
