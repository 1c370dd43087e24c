"""The predetermined exploration routine: an open-loop sequence of 16 actuator targets.

The routine is a list of keyframes. Each keyframe is a full hand pose (the open pose with some
actuators overridden) that the controls ramp to linearly over the first part of its phase and
then hold. Slow ramps matter: the time a finger or the palm spends pressing then depends
smoothly on where the object's surface is, so the episode-averaged touch encodes shape.

Phases, in order (slides are relative to home, where the palm hovers above the object):

1. ``home``: open hand above the object.
2. ``palm_press``: the palm descends onto the top of the object and presses (height, top shape).
3. ``press_radial`` / ``press_ulnar`` / ``press_back``: the palm presses again shifted along x
   and y, so the two palm pads and the finger roots feel the object's extent.
4. ``tap_index`` / ``tap_middle`` / ``tap_ring_pinky`` / ``tap_thumb``: from a hover, one digit
   at a time curls down onto the object and releases (palpation).
5. ``grasp``: the hand lowers and closes all fingers against the opposed thumb.
6. ``grasp_pronate`` / ``grasp_supinate`` / ``grasp_flex``: the wrist turns and flexes while
   grasping, so the fingers slide over and press on the sides.
7. ``release``: the hand opens and lifts back home.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from darkdrawer.sim import hand

ROUTINE_NAME = "palpate-grasp"  # the paper's routine, the default (the drawer: its checkpoint's)
ROUTINE_VERSION = 1
DEFAULT_STEPS = 500
RAMP = 0.6  # fraction of each phase spent moving to its pose; the rest holds it

OPEN = {  # the open hand at home (rad, m)
    "thumb_ABD": 0.35, "thumb_MCP": 0.1, "thumb_PIP": 0.1, "thumb_DIP": 0.0,
    "index_ABD": 0.1, "pinky_ABD": 0.1,
    "index_MCP": 0.15, "middle_MCP": 0.15, "ring_MCP": 0.15, "pinky_MCP": 0.15,
}
Z_PRESS = -0.085  # m: palm target just below the object centre, below every object's top
Z_HOVER = -0.02  # m: palm above the tallest objects
Z_GRASP = -0.045  # m
CLOSED = {"index_MCP": 1.45, "middle_MCP": 1.45, "ring_MCP": 1.45, "pinky_MCP": 1.45}
OPPOSED = {"thumb_ABD": 1.45, "thumb_MCP": 0.75, "thumb_PIP": 0.75, "thumb_DIP": 0.5}
TAP = 1.5  # rad, MCP target of a tapping finger
Y_TAP = 0.045  # m: the hand draws back so that the fingers curl down onto the object


@dataclass(frozen=True)
class Keyframe:
    """One phase: its name, its share of the episode, and the pose it moves to."""

    name: str
    duration: float  # relative; durations are normalised over the routine
    pose: dict[str, float] = field(default_factory=dict)  # actuator targets beyond OPEN


def _hover(**pose: float) -> dict[str, float]:
    return {"slide_z": Z_HOVER, **pose}


def _tap(**pose: float) -> dict[str, float]:
    return {"slide_z": Z_HOVER, "slide_y": Y_TAP, **pose}


def _grip(**pose: float) -> dict[str, float]:
    return {"slide_z": Z_GRASP, **pose, **CLOSED, **OPPOSED}


ROUTINE = (
    Keyframe("home", 2),
    Keyframe("palm_press", 9, {"slide_z": Z_PRESS}),
    Keyframe("lift", 3, _hover()),
    Keyframe("press_radial", 7, {"slide_x": 0.03, "slide_z": Z_PRESS}),
    Keyframe("press_ulnar", 7, {"slide_x": -0.03, "slide_z": Z_PRESS}),
    Keyframe("press_back", 7, {"slide_y": 0.035, "slide_z": Z_PRESS}),
    Keyframe("lift_2", 3, _tap()),
    Keyframe("tap_index", 5, _tap(index_MCP=TAP)),
    Keyframe("tap_middle", 5, _tap(middle_MCP=TAP)),
    Keyframe("tap_ring_pinky", 5, _tap(ring_MCP=TAP, pinky_MCP=TAP)),
    Keyframe("tap_thumb", 5, _hover(**OPPOSED)),
    Keyframe("open", 3, _hover()),
    Keyframe("grasp", 10, _grip()),
    Keyframe("grasp_pronate", 6, _grip(wrist_PRO=0.5)),
    Keyframe("grasp_supinate", 6, _grip(wrist_PRO=-0.5)),
    Keyframe("grasp_flex", 6, _grip(wrist_FLEX=0.4)),
    Keyframe("release", 4, _hover()),
    Keyframe("home_2", 2),
)


def _turns(routine: tuple[Keyframe, ...]) -> tuple[Keyframe, ...]:
    """``routine`` with its three grasp rotations replaced by six of half the time each (the
    wrist turned and flexed both ways, by half and all of the paper's angles and beyond):
    every other phase keeps its steps."""
    turns = tuple(Keyframe(name, 3, _grip(**{joint: angle})) for name, joint, angle in (
        ("grasp_pronate", "wrist_PRO", 0.5), ("grasp_pronate_far", "wrist_PRO", 1.0),
        ("grasp_supinate", "wrist_PRO", -0.5), ("grasp_supinate_far", "wrist_PRO", -1.0),
        ("grasp_flex", "wrist_FLEX", 0.4), ("grasp_extend", "wrist_FLEX", -0.4)))
    names = [k.name for k in routine]
    first = names.index("grasp_pronate")
    return routine[:first] + turns + routine[first + 3:]


# The routine in hand (the drawer's aim "hand", Agent.feel_in_hand): from a grip, each pose a
# change of the grip's targets (rad, m). The object is lifted a few centimetres, still inside
# the drawer, squeezed, turned and flexed with the wrist, rolled against the thumb, and
# loosened and gripped again, then held; the agent puts it back after it.
HELD_LIFT = 0.04  # m, slide_z above the grip


_FINGERS_MCP = ("index_MCP", "middle_MCP", "ring_MCP", "pinky_MCP")
FIRM = 0.2  # rad, the fingers' and thumb's flexion beyond the grip while the object is held


def _held(firm: float = FIRM, **pose: float) -> dict[str, float]:
    """A held pose: lifted, the digits flexed ``firm`` beyond the grip, then ``pose``."""
    return {"slide_z": HELD_LIFT, **dict.fromkeys(_FINGERS_MCP, firm),
            "thumb_MCP": firm, "thumb_PIP": firm, **pose}


HELD = (
    Keyframe("lift", 6, _held()),
    Keyframe("squeeze", 6, _held(1.5 * FIRM)),
    Keyframe("ease", 4, _held()),
    Keyframe("pronate", 6, _held(wrist_PRO=0.3)),
    Keyframe("supinate", 6, _held(wrist_PRO=-0.3)),
    Keyframe("flex", 6, _held(wrist_FLEX=0.3)),
    Keyframe("roll_thumb", 5, _held(thumb_ABD=-0.2)),
    Keyframe("loosen", 4, _held(FIRM / 2)),
    Keyframe("regrip", 5, _held(1.5 * FIRM)),
    Keyframe("hold", 3, _held()),
)


def held_controls(grip: np.ndarray, steps: int = DEFAULT_STEPS) -> np.ndarray:
    """The routine in hand (HELD) from the grip's targets ``grip`` (16,): (steps, 16), rad
    and m, each phase ramping from the last as the routine's do."""
    grip = np.asarray(grip, np.float64)
    return _through(grip, [grip + np.array([k.pose.get(n, 0.0) for n in hand.CONTROLS])
                           for k in HELD], steps, HELD)


# Named routines a dataset may be explored with (GenerateConfig.routine; the store records the
# name, version and phases): name -> (keyframes, version).
ROUTINES: dict[str, tuple[tuple[Keyframe, ...], int]] = {
    ROUTINE_NAME: (ROUTINE, ROUTINE_VERSION),
    "palpate-grasp-turns": (_turns(ROUTINE), 1),
}


def named(name: str) -> tuple[Keyframe, ...]:
    """The keyframes of the routine called ``name`` (ROUTINES); a ValueError naming the others."""
    if name not in ROUTINES:
        raise ValueError(f"routine must be one of {', '.join(map(repr, ROUTINES))}, "
                         f"got {name!r}")
    return ROUTINES[name][0]


def pose_vector(pose: dict[str, float]) -> np.ndarray:
    """Actuator targets of the open pose with ``pose`` overrides: (16,) in actuator order."""
    full = {**OPEN, **pose}
    unknown = set(full) - set(hand.CONTROLS)
    if unknown:
        raise ValueError(f"unknown actuators in routine pose: {sorted(unknown)}")
    return np.array([full.get(n, 0.0) for n in hand.CONTROLS])


def phase_bounds(steps: int = DEFAULT_STEPS,
                 routine: tuple[Keyframe, ...] = ROUTINE) -> list[tuple[str, int, int]]:
    """Each phase's name and [start, end) control steps for an episode of ``steps`` steps."""
    durations = np.array([k.duration for k in routine], dtype=np.float64)
    edges = np.rint(np.concatenate([[0.0], np.cumsum(durations)]) / durations.sum() * steps)
    edges = edges.astype(int)
    return [(k.name, int(a), int(b)) for k, a, b in zip(routine, edges[:-1], edges[1:],
                                                          strict=True)]


def controls(steps: int = DEFAULT_STEPS, routine: tuple[Keyframe, ...] = ROUTINE) -> np.ndarray:
    """The routine's actuator targets for each control step: (steps, 16), rad and m."""
    return _through(pose_vector({}), [pose_vector(k.pose) for k in routine], steps, routine)


def _through(first: np.ndarray, targets: list[np.ndarray], steps: int,
             keyframes: tuple[Keyframe, ...]) -> np.ndarray:
    """Targets (steps, 16) from ``first`` through each keyframe's phase: a ramp over RAMP of
    the phase to its target (16,), then held; clipped to the actuators' range."""
    if steps < len(keyframes):
        raise ValueError(f"an episode needs at least {len(keyframes)} steps, got {steps}")
    out = np.empty((steps, len(hand.ACTUATOR_NAMES)))
    previous = first
    for (_, start, end), target in zip(phase_bounds(steps, keyframes), targets, strict=True):
        n = end - start
        ramp = max(1, int(round(RAMP * n)))
        w = np.minimum(np.arange(1, n + 1) / ramp, 1.0)[:, None]
        out[start:end] = previous + w * (target - previous)
        previous = target
    return np.clip(out, *_ctrl_limits())


def _ctrl_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper control limits in actuator order: two (16,) arrays."""
    ranges = [r for _, r in hand.JOINT_ACTUATORS] + [hand.SLIDE_RANGE] * len(hand.SLIDES)
    arr = np.array(ranges, dtype=np.float64)
    return arr[:, 0], arr[:, 1]
