"""The scripted agent's path: segments of actuator targets, and their execution in a drawer.

From rest at home the agent visits the compartments in a snake (lift to travel height, travel,
descend to the dock, rest while the clamp raises the object) and runs the exploration routine
(routine.controls) from each dock, recording the 19 touch forces at every step. To retrieve the
chosen object it docks at that compartment, grasps the held object (GRASP), lifts it out and
holds it up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from darkdrawer.drawer.scene import LIFT_INTENT, RAISE_STEPS, SLIDE_Z, SLIDES, Drawer, rest_pose
from darkdrawer.sim import hand, routine, scene

TRAVEL_SPEED = 0.35  # m/s, horizontal travel between compartments
VERTICAL_SPEED = 0.25  # m/s, lifting and descending
DOCK_STEPS = RAISE_STEPS + 20  # control steps at a dock: the clamp raises, the object settles
# The grasp, tuned by random search over its 12 numbers on drawers of two novel objects after
# both were explored (grasp success 0.98 over 280 held-out placements): the thumb swings under
# the palm, the fingers curl onto the far side, then wrist flexion and pronation wedge the
# object between them.
_THUMB_PRE = {"thumb_ABD": 1.46, "thumb_MCP": 0.27, "thumb_PIP": 0.27, "thumb_DIP": 0.0}
_GRIP = {"thumb_ABD": 1.71, "thumb_MCP": 0.77, "thumb_PIP": 0.99, "thumb_DIP": -0.8,
         **{f"{f}_MCP": 1.47 for f in hand.FINGERS}}
_GRASP_AT = {"slide_y": 0.043}  # m, the grasp's offset from the dock
GRASP_Z = -0.052  # m, slide target below the dock at which the hand closes
GRASP = (  # keyframes of the grasp from the dock (slides relative to the dock)
    routine.Keyframe("preshape", 2, {**_THUMB_PRE, **_GRASP_AT}),
    routine.Keyframe("lower", 4, {"slide_z": GRASP_Z, **_THUMB_PRE, **_GRASP_AT}),
    routine.Keyframe("close", 5, {"slide_z": GRASP_Z, **_GRIP, **_GRASP_AT}),
    routine.Keyframe("wedge", 2, {"slide_z": GRASP_Z, **_GRIP, **_GRASP_AT,
                                  "wrist_FLEX": 0.37, "wrist_PRO": 0.68}),
)
GRASP_STEPS = 200  # control steps of the grasp keyframes
LIFT_Z = 0.10  # m, slide_z target of the lift: the mount 10 cm above travel height
LIFT_STEPS = 80  # control steps of the lift
HOLD_STEPS = 100  # control steps the object is held up before success is judged


@dataclass(frozen=True)
class Segment:
    """A stretch of the agent's path: its name and actuator targets (n, 16)."""

    name: str
    ctrl: np.ndarray
    explores: int = -1  # object whose touch this segment records (-1: none)


def ramp(start: np.ndarray, stop: np.ndarray, steps: int) -> np.ndarray:
    """Targets moving linearly from ``start`` (16,) to ``stop`` (16,): (steps, 16)."""
    w = (np.arange(1, steps + 1) / steps)[:, None]
    return start + w * (stop - start)


def move(name: str, cur: np.ndarray, slides, speed: float,
         pose: np.ndarray | None = None) -> Segment:
    """Ramp the targets ``cur`` (16,) to ``slides`` (3,) m at ``speed`` m/s (joints to ``pose``)."""
    stop = (cur if pose is None else pose).copy()
    stop[SLIDES] = slides
    dist = float(np.abs(stop[SLIDES] - cur[SLIDES]).max())
    return Segment(name, ramp(cur, stop, max(1, int(np.ceil(dist / speed / scene.TIMESTEP)))))


def approach(drawer: Drawer, i: int, cur: np.ndarray) -> list[Segment]:
    """Lift to travel height (the hand relaxing to rest), travel above compartment ``i``'s
    dock, descend, and rest there: segments of (n, 16) targets from ``cur`` (16,)."""
    dock = drawer.dock(i)
    segs = [move(f"lift_{i}", cur, (*cur[SLIDES][:2], 0.0), VERTICAL_SPEED, rest_pose())]
    segs.append(move(f"travel_{i}", segs[-1].ctrl[-1], (*dock[:2], 0.0), TRAVEL_SPEED))
    segs.append(move(f"descend_{i}", segs[-1].ctrl[-1], dock, VERTICAL_SPEED))
    segs.append(Segment(f"dock_{i}", np.repeat(segs[-1].ctrl[-1:], DOCK_STEPS, axis=0)))
    return segs


def explore(drawer: Drawer, i: int, cur: np.ndarray,
            steps: int = routine.DEFAULT_STEPS) -> list[Segment]:
    """Approach object ``i`` and run the ``steps``-step routine from its dock (touch recorded)."""
    ctrl = routine.controls(steps)
    ctrl[:, SLIDES] += drawer.dock(i)
    return approach(drawer, i, cur) + [Segment(f"explore_{i}", ctrl, explores=i)]


def exploration(drawer: Drawer, steps: int = routine.DEFAULT_STEPS) -> list[Segment]:
    """The path that explores every object in turn from the hand's rest at home."""
    segs, cur = [], rest_pose()
    for i in range(len(drawer.objects)):
        segs += explore(drawer, i, cur, steps)
        cur = segs[-1].ctrl[-1]
    return segs


def grasp(drawer: Drawer, i: int, cur: np.ndarray) -> list[Segment]:
    """Approach object ``i``, grasp it in its clamp, lift it out of the drawer, hold it."""
    ctrl = routine.controls(GRASP_STEPS, GRASP)
    ctrl[:, SLIDES] += drawer.dock(i)
    up = ctrl[-1].copy()
    up[SLIDE_Z] = LIFT_Z
    lift = ramp(ctrl[-1], up, LIFT_STEPS)
    lift[:, SLIDE_Z] = np.maximum(lift[:, SLIDE_Z], ctrl[-1, SLIDE_Z] + 2 * LIFT_INTENT)
    return approach(drawer, i, cur) + [
        Segment(f"grasp_{i}", ctrl), Segment(f"lift_out_{i}", lift),
        Segment(f"hold_{i}", np.repeat(up[None], HOLD_STEPS, axis=0))]


def run(drawer: Drawer, data: mujoco.MjData, segments: list[Segment],
        on_step: Callable[[mujoco.MjData], None] | None = None) -> dict[int, np.ndarray]:
    """Execute ``segments``; return each explored object's per-step touch (T, 19) float32 N."""
    touch = {}
    for seg in segments:
        record = None
        if seg.explores >= 0:
            record = touch[seg.explores] = np.empty((len(seg.ctrl), drawer.model.nsensordata),
                                                    np.float32)
        for t, ctrl in enumerate(seg.ctrl):
            drawer.step(data, ctrl)
            if record is not None:
                record[t] = data.sensordata
            if on_step is not None:
                on_step(data)
    return touch
