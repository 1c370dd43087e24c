"""Exploration primitives: short scripted motions of the routine's kind, the decisions a learned
exploration policy makes instead of 500 actuator targets.

A primitive is one of the routine's poses (KINDS: a palm press, a tap of one digit, a grip and
its wrist turns, a hover) shifted by (dx, dy, dz) m from where the routine holds it, reached as
the routine reaches a keyframe (a ramp over RAMP of its steps from the last primitive's pose,
then held). The routine itself is a sequence of primitives (``routine_primitives``) and their
controls are the routine's, bit for bit. ``GRID`` is the discrete menu a policy picks from: a
kind and one of a few offsets on each axis, PRIMITIVE_STEPS control steps each.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from darkdrawer.sim import routine
from darkdrawer.sim.routine import CLOSED, OPPOSED, TAP, Y_TAP, Z_GRASP, Z_HOVER, Z_PRESS, Keyframe

PRIMITIVE_STEPS = 25  # control steps (0.25 s) a primitive of the grid takes: 20 in a routine's 500

_TAP_HOVER = {"slide_z": Z_HOVER, "slide_y": Y_TAP}
_GRIP = {"slide_z": Z_GRASP, **CLOSED, **OPPOSED}

KINDS: dict[str, dict[str, float]] = {  # name -> the routine's pose (actuator targets beyond OPEN)
    "home": {},
    "hover": {"slide_z": Z_HOVER},
    "press": {"slide_z": Z_PRESS},
    "tap_index": {**_TAP_HOVER, "index_MCP": TAP},
    "tap_middle": {**_TAP_HOVER, "middle_MCP": TAP},
    "tap_ring_pinky": {**_TAP_HOVER, "ring_MCP": TAP, "pinky_MCP": TAP},
    "tap_thumb": {"slide_z": Z_HOVER, **OPPOSED},
    "grip": _GRIP,
    "grip_pronate": {**_GRIP, "wrist_PRO": 0.5},
    "grip_supinate": {**_GRIP, "wrist_PRO": -0.5},
    "grip_flex": {**_GRIP, "wrist_FLEX": 0.4},
}
_SLIDES = ("slide_x", "slide_y", "slide_z")

# The grid a policy chooses from: every kind but home, each at these offsets (m) from its pose.
GRID_KINDS = tuple(k for k in KINDS if k != "home")
GRID_DX = (-0.03, 0.0, 0.03)  # the routine's radial and ulnar presses
GRID_DY = (-0.035, 0.0, 0.035)  # the routine's press on the back, and its mirror
GRID_DZ = (0.0, 0.02)  # as the routine, or 2 cm higher (a lighter touch)
GRID_SHAPE = (len(GRID_KINDS), len(GRID_DX), len(GRID_DY), len(GRID_DZ))


@dataclass(frozen=True)
class Primitive:
    """One motion: to KINDS[kind] shifted by (dx, dy, dz) m, over ``steps`` control steps."""

    kind: str
    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    steps: int = PRIMITIVE_STEPS

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"primitive kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.steps < 1:
            raise ValueError(f"a primitive takes at least 1 step, got {self.steps}")

    def pose(self) -> dict[str, float]:
        """Its actuator targets beyond the open pose (rad, m)."""
        pose = dict(KINDS[self.kind])
        for slide, shift in zip(_SLIDES, (self.dx, self.dy, self.dz), strict=True):
            if shift != 0.0:
                pose[slide] = pose.get(slide, 0.0) + shift
        return pose

    def target(self) -> np.ndarray:
        """Its full targets (16,) rad and m, in actuator order."""
        return routine.pose_vector(self.pose())


def from_grid(action, steps: int = PRIMITIVE_STEPS) -> Primitive:
    """The grid's primitive for ``action`` (4,) ints: kind, dx, dy and dz indices (GRID_SHAPE),
    over ``steps`` control steps."""
    a = np.asarray(action, dtype=np.int64).reshape(-1)
    if a.shape != (4,) or (a < 0).any() or (a >= GRID_SHAPE).any():
        raise ValueError(f"a grid action is 4 indices below {GRID_SHAPE}, got {action!r}")
    return Primitive(GRID_KINDS[a[0]], GRID_DX[a[1]], GRID_DY[a[2]], GRID_DZ[a[3]], steps)


def grid_size() -> int:
    """How many primitives the grid holds."""
    return int(np.prod(GRID_SHAPE))


def grid_actions() -> np.ndarray:
    """Every grid action: (grid_size(), 4) int64 indices."""
    return np.array(list(itertools.product(*map(range, GRID_SHAPE))), dtype=np.int64)


def controls(primitives: list[Primitive], first: np.ndarray | None = None) -> np.ndarray:
    """Targets (sum of steps, 16) rad and m of ``primitives`` in turn, from ``first`` (16,)
    (default the open pose, where the routine starts); clipped to the actuators' range."""
    first = routine.pose_vector({}) if first is None else np.asarray(first, np.float64)
    frames = tuple(Keyframe(p.kind, p.steps, p.pose()) for p in primitives)
    return routine._through(first, [p.target() for p in primitives],
                            sum(p.steps for p in primitives), frames)


# The routine's phases as primitives: each phase's pose is a kind shifted as listed (m).
_ROUTINE_AS = {
    "home": ("home",), "palm_press": ("press",), "lift": ("hover",),
    "press_radial": ("press", 0.03), "press_ulnar": ("press", -0.03),
    "press_back": ("press", 0.0, 0.035), "lift_2": ("hover", 0.0, Y_TAP),
    "tap_index": ("tap_index",), "tap_middle": ("tap_middle",),
    "tap_ring_pinky": ("tap_ring_pinky",), "tap_thumb": ("tap_thumb",), "open": ("hover",),
    "grasp": ("grip",), "grasp_pronate": ("grip_pronate",),
    "grasp_supinate": ("grip_supinate",), "grasp_flex": ("grip_flex",),
    "release": ("hover",), "home_2": ("home",),
}


def routine_primitives(steps: int = routine.DEFAULT_STEPS) -> list[Primitive]:
    """The paper's routine (routine.ROUTINE) in ``steps`` control steps, as primitives."""
    return [Primitive(*_ROUTINE_AS[name], steps=end - start)
            for name, start, end in routine.phase_bounds(steps, routine.ROUTINE)]
