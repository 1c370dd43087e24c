"""Grasps: the clamped mode's from the dock in 14 numbers, the free mode's from the object felt.

``Grasp`` (clamped) runs from the compartment's dock, the object held at its clamp point: the
thumb and fingers preshape, the hand lowers ``dz`` below the dock (and ``dx``, ``dy`` aside),
the thumb and fingers close, then wrist flexion and pronation wedge the object.

``FreeGrasp`` (free) is placed by the hand's own kinematics: the wrist turns and the thumb and
fingers preshape while the hand crosses above the object, then it descends until the pinch
point (midway between the thumb's tip and the index and middle tips, computed for the
preshape: Hand.pinch_point) lies ``height`` of the way up the object felt by the claw, ``dx``
and ``dy`` from where the claw felt it; the thumb and fingers close while the hand presses
``press`` lower, and the wrist wedges. One free grasp serves every height, its depth relative
to the height felt.

``Portfolio`` (free) is free grasps tried in turn while the hand comes up empty, each chosen
for the placements the ones before it miss (tune.tune_portfolio). ``ByHeight`` (free) is two
free grasps, one for objects felt low (tuned on such placements alone: tune-grasp
--felt-below) and one for the rest.

Each class's SPACE is the box tune.py searches in; the chosen numbers are policy.py's TUNED.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import ClassVar

import numpy as np

from darkdrawer.drawer.layout import SLIDES
from darkdrawer.sim import hand, routine

GRASP_STEPS = 200  # control steps of the grasp keyframes


@dataclass(frozen=True)
class _Hold:
    """The thumb's and fingers' targets of a grasp, in its preshape and closed (rad)."""

    pre_fingers: float  # MCP target of the four fingers in the preshape (rad)
    pre_abd: float  # thumb preshape: ABD, MCP, PIP (rad)
    pre_mcp: float
    pre_pip: float
    grip_abd: float  # thumb closed: ABD, MCP, PIP, DIP (rad)
    grip_mcp: float
    grip_pip: float
    grip_dip: float
    fingers: float  # MCP target of the four fingers closed (rad)

    def preshape(self) -> dict[str, float]:
        """The preshape's thumb and finger targets by joint (rad)."""
        return {"thumb_ABD": self.pre_abd, "thumb_MCP": self.pre_mcp, "thumb_PIP": self.pre_pip,
                "thumb_DIP": 0.0, **{f"{f}_MCP": self.pre_fingers for f in hand.FINGERS}}

    def closed(self) -> dict[str, float]:
        """The closed hand's thumb and finger targets by joint (rad)."""
        return {"thumb_ABD": self.grip_abd, "thumb_MCP": self.grip_mcp,
                "thumb_PIP": self.grip_pip, "thumb_DIP": self.grip_dip,
                **{f"{f}_MCP": self.fingers for f in hand.FINGERS}}

    def to_json(self) -> dict:
        """The grasp's numbers by name (and a free grasp's ``regrasp`` rule)."""
        return {k: v if isinstance(v, str) else round(float(v), 4)
                for k, v in asdict(self).items()}


@dataclass(frozen=True)
class Grasp(_Hold):
    """The clamped mode's grasp: 14 numbers (rad, m)."""

    # the box tune.py searches (rad, m; dz below the clamp point): name -> (low, high)
    SPACE: ClassVar[dict[str, tuple[float, float]]] = {
        "pre_fingers": (0.0, 0.9), "pre_abd": (0.3, 1.8), "pre_mcp": (0.0, 0.8),
        "pre_pip": (0.0, 0.8), "grip_abd": (1.0, 2.05), "grip_mcp": (0.3, 1.03),
        "grip_pip": (0.3, 1.03), "grip_dip": (-0.8, 0.8), "fingers": (0.9, 1.6),
        "dx": (-0.07, 0.05), "dy": (-0.04, 0.14), "dz": (-0.09, -0.02), "flex": (-0.2, 0.6),
        "pro": (-0.7, 0.7)}

    dx: float  # m, the grasp's offset from the base along x
    dy: float  # m, the grasp's offset from the base along y
    dz: float  # m, slide_z target of the closing, relative to the base
    flex: float  # wrist flexion of the wedge (rad)
    pro: float  # wrist pronation of the wedge (rad)

    def keyframes(self) -> tuple[routine.Keyframe, ...]:
        """The grasp's keyframes, slides relative to the base."""
        at = {"slide_x": self.dx, "slide_y": self.dy}
        pre = {**self.preshape(), **at}
        grip = {**self.closed(), **at, "slide_z": self.dz}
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


def _pose(**targets: float) -> np.ndarray:
    """Actuator targets (16,): every joint at zero (the rest pose) but ``targets`` (rad)."""
    return np.array([targets.get(n, 0.0) for n in hand.CONTROLS])


@dataclass(frozen=True)
class FreeGrasp(_Hold):
    """The free mode's grasp in 19 numbers (rad, m, and ``height`` a fraction)."""

    # the box tune.py searches (rad, m; ``height`` a fraction): name -> (low, high)
    SPACE: ClassVar[dict[str, tuple[float, float]]] = {
        "wrist_flex": (0.0, 1.0), "wrist_pro": (-0.6, 0.6), "wrist_udev": (-0.26, 0.5),
        "pre_fingers": (0.0, 0.8), "pre_abd": (0.3, 2.0), "pre_mcp": (0.0, 0.8),
        "pre_pip": (0.0, 0.8), "grip_abd": (0.8, 2.07), "grip_mcp": (0.2, 1.0),
        "grip_pip": (0.2, 1.0), "grip_dip": (-0.8, 1.0), "fingers": (0.6, 1.6),
        "spread": (0.0, 0.34), "height": (0.05, 0.9), "dx": (-0.03, 0.03),
        "dy": (-0.03, 0.03), "press": (0.0, 0.03), "flex": (-0.3, 0.3), "pro": (-0.5, 0.5)}

    wrist_flex: float  # wrist held while approaching and closing: flexion, pronation, deviation
    wrist_pro: float
    wrist_udev: float
    spread: float  # index and pinky abduction (rad)
    height: float  # the pinch point's height as a fraction of the height felt
    dx: float  # m, the pinch point's offset from where the object was felt, along x
    dy: float  # m, along y
    press: float  # m, the hand's descent while closing
    flex: float  # wrist flexion added by the wedge (rad)
    pro: float  # wrist pronation added by the wedge (rad)
    regrasp: str = "same"  # how attempts differ (REGRASPS); not searched by tune.py

    def __post_init__(self) -> None:
        if self.regrasp not in REGRASPS:
            raise ValueError(f"regrasp must be one of {', '.join(REGRASPS)}, got "
                             f"{self.regrasp!r}")

    def attempt(self, k: int) -> FreeGrasp:
        """The grasp of attempt ``k`` (1, 2, ...) by its ``regrasp`` rule (REGRASPS)."""
        if self.regrasp == "turn":
            pro = self.wrist_pro + TURNS[(k - 1) % len(TURNS)]
            return replace(self, wrist_pro=float(np.clip(pro, *hand.JOINT_RANGES["wrist_PRO"])))
        if self.regrasp == "vary":
            dh, dx, dy = VARY[(k - 1) % len(VARY)]
            return replace(self, height=float(np.clip(self.height + dh, 0.05, 0.95)),
                           dx=self.dx + dx, dy=self.dy + dy)
        return self

    def poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint targets (16,) each, slides at zero: the preshape, the grip, the wedge."""
        wrist = {"wrist_FLEX": self.wrist_flex, "wrist_PRO": self.wrist_pro,
                 "wrist_UDEV": self.wrist_udev, "index_ABD": self.spread,
                 "pinky_ABD": self.spread}
        pre, grip = _pose(**wrist, **self.preshape()), _pose(**wrist, **self.closed())
        return pre, grip, grip + _pose(wrist_FLEX=self.flex, wrist_PRO=self.pro)

    def point(self, at: np.ndarray, top: float) -> np.ndarray:
        """Where the pinch point goes (3,) m, world frame, for an object felt at ``at`` (2,) m
        with its top ``top`` m above the floor."""
        return np.array([at[0] + self.dx, at[1] + self.dy, self.height * top])


@dataclass(frozen=True)
class Portfolio:
    """Free grasps tried in turn: attempt k runs ``grasps[(k - 1) % len(grasps)]``."""

    grasps: tuple[FreeGrasp, ...]

    def __post_init__(self) -> None:
        if not self.grasps or not all(isinstance(g, FreeGrasp) for g in self.grasps):
            raise ValueError("a portfolio is one or more free grasps")

    def attempt(self, k: int) -> FreeGrasp:
        """The grasp of attempt ``k`` (1, 2, ...): the portfolio's, in turn."""
        return self.grasps[(k - 1) % len(self.grasps)].attempt(1)

    def to_json(self) -> dict:
        """The first grasp's numbers by name, and every grasp's in ``portfolio``."""
        return {**self.grasps[0].to_json(), "portfolio": [g.to_json() for g in self.grasps]}


@dataclass(frozen=True)
class ByHeight:
    """Two free grasps chosen by the height felt: ``low`` for an object whose top the claw felt
    below ``below`` m, ``high`` for the rest."""

    low: FreeGrasp
    high: FreeGrasp
    below: float  # m above the floor

    def __post_init__(self) -> None:
        if not (isinstance(self.low, FreeGrasp) and isinstance(self.high, FreeGrasp)
                and self.below > 0):
            raise ValueError("a height-chosen grasp is two free grasps and a height > 0 m")

    def at(self, top: float) -> FreeGrasp:
        """The grasp for an object felt ``top`` m high."""
        return self.low if top < self.below else self.high

    def to_json(self) -> dict:
        """The high grasp's numbers by name, and both grasps and the height in ``by_height``."""
        return {**self.high.to_json(), "by_height": {"below": self.below,
                                                     "low": self.low.to_json(),
                                                     "high": self.high.to_json()}}


# how the free grasp's attempts differ (FreeGrasp.attempt): "same" every time; "turn": the
# wrist's pronation changed by TURNS, attempt by attempt; "vary": the pinch point's height
# (fraction of the felt height) and place changed by VARY, attempt by attempt
REGRASPS = ("same", "turn", "vary")
TURNS = (0.0, 0.5, -0.5, 0.25, -0.25)  # rad of wrist pronation added at attempts 1, 2, ...
VARY = ((0.0, 0.0, 0.0), (0.15, 0.0, 0.0), (-0.15, 0.0, 0.0), (0.0, 0.0, 0.012),
        (0.0, 0.0, -0.012))  # (height fraction, dx m, dy m) added at attempts 1, 2, ...
CLOSE_STEPS = 100  # control steps of the free grasp's closing
WEDGE_STEPS = 40  # control steps of its wedge
