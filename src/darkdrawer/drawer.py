"""The drawer: p objects in compartments, the hand above them, clamps, and the scripted agent.

Layout (world frame, metres): the drawer's floor is z = 0. ROWS x COLS compartments of PITCH,
centred on (0, 0), each hold at most one object, dropped in a random z-rotation and settled
under gravity as a free body. Low dividers (DIVIDER_HEIGHT) keep the objects apart; the outer
walls stand taller (RIM_HEIGHT) and leave room for the hand's reach. The hand (hand.add_hand)
hangs at ``hand_home()``, the palm above the drawer's centre at travel height, moved by its
x/y/z slides; the drawer widens their travel to DRAWER_SLIDE_RANGE.

Clamps reproduce the dataset's conditions: there the object is held translationally fixed at
its centre by a ball joint and is free to rotate, with the hand at home relative to that centre.
Each compartment has a clamp point, fixture geometry known to the agent: the compartment's
centre, CLAMP_HEIGHT above the floor. Each object has an mjEQ_CONNECT equality from its centre
to a moving anchor, and a held twin: the same geoms on the dataset's ball joint (damping,
friction loss, armature, density) at the clamp point, switched off until needed. The clamp
rule (``Drawer.update_clamps``, after every step) is the only place clamps change:

- engage: the hand's mount rests at a compartment's dock (the clamp point plus the exploration
  scene's hand offset), fingers open, and the compartment's object rests on the floor. The
  connect raises the object's centre to the clamp point over RAISE_STEPS, then the object is
  handed to its twin (same orientation and spin): the held object is exactly the dataset's,
  so exploration touch matches the exploration scene's (a connect alone, being a soft
  constraint, cost a tenth of the 3-NN identification accuracy). Raised, the object is out
  of the reach of the floor, the dividers and the neighbours while the routine runs, and a
  grasp can close under it without passing through the floor.
- lower: when the hand leaves the dock (LEAVE_HEIGHT above it, or half a pitch aside), the
  object is handed back to its free body, lowered to where it rested and let go.
- release: a grip that lifts (mean finger MCP target >= GRIP_CTRL and the slide_z target
  LIFT_INTENT above the mount) hands the object back and lets go at once: it is the hand's.
  The exploration routine never commands such a lift while gripping.

The scripted agent (``retrieve``): from rest at home it visits the compartments in a snake
(lift to travel height, travel, descend to the dock, rest while the clamp raises the object),
runs the exploration routine (routine.controls) from each dock and averages the 19 touch
forces over it. Identification uses touch only: the query image's touch is predicted by the
identifier's f1, and the agent picks the compartment whose embedded averaged touch is nearest
(Euclidean) to the embedded prediction. It then docks at that compartment, grasps the held
object (GRASP), lifts it out and holds it. Success: the chosen object is the target, and at
the end it is held by the hand, unclamped, its lowest point above OUT_HEIGHT, while every other
object is still in the drawer.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from darkdrawer import hand, render, routine, scene, simulate
from darkdrawer.objects import ObjectModel

ROWS, COLS = 2, 3
PITCH = (0.22, 0.21)  # m, along x (columns) and y (rows): the hand exploring one compartment
# reaches 16 cm to +x (thumb) and 14.5 cm to -y (fingers): no neighbour is ever touched
MIN_OBJECTS, MAX_OBJECTS = 2, ROWS * COLS
FLOOR_THICKNESS = 0.012  # m
WALL_THICKNESS = 0.008  # m
DIVIDER_HEIGHT = 0.025  # m, below the hand's lowest reach during exploration (3.1 cm)
RIM_HEIGHT = 0.06  # m, the outer walls
WALL_BOUNDS = ((-0.34, 0.39), (-0.23, 0.22))  # m, inner faces of the outer walls (x, y)
DROP_GAP = 0.003  # m, an object's lowest point starts this far above the floor
SETTLE_STEPS = 120  # control steps of settling before an episode (1.2 s)
CLAMP_HEIGHT = 0.08  # m, clamp points above the floor: above every object's resting centre
RAISE_STEPS = 40  # control steps a clamp takes to raise (or lower) its object
TRAVEL_HEIGHT = 0.19  # m, the mount's height at home: the open hand clears every object
DRAWER_SLIDE_RANGE = {"slide_x": (-0.28, 0.28), "slide_y": (-0.16, 0.18),
                      "slide_z": (-0.16, 0.12)}  # m, about hand_home()
DOCK_TOL = (0.01, 0.01)  # m, horizontal and vertical distance of the mount to a dock
GRIP_CTRL = 1.0  # rad, mean finger MCP target at or above which the hand grips
LIFT_INTENT = 0.03  # m, slide_z target this far above the mount while gripping: release
LEAVE_HEIGHT = 0.02  # m, mount above the dock at which a clamp lowers its object
REST_TOL = 0.02  # m, an object this close (horizontally) to its clamp point can be clamped
CLAMP_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)  # stiffer than MuJoCo's default: < 1 mm give
OUT_HEIGHT = RIM_HEIGHT + 0.06  # m, a retrieved object's lowest point is above this
HOME_OFFSET = np.subtract(scene.hand_home(), scene.OBJECT_POS)  # m, mount minus object centre
DRAWER_RGBA = (0.45, 0.32, 0.22, 1.0)
DRAWER_GROUP = scene.FLOOR_GROUP  # drawn in figures, never in object images
DRAWER_CAMERA = "drawer_cam"
HIDDEN_GROUP = 5  # geom group of whichever of an object and its held twin is switched off
OBJECT_COLOURS = ((0.82, 0.55, 0.30, 1), (0.35, 0.55, 0.80, 1), (0.55, 0.75, 0.40, 1),
                  (0.80, 0.40, 0.45, 1), (0.70, 0.60, 0.85, 1), (0.85, 0.80, 0.40, 1))
FINGER_MCP = [hand.ACTUATOR_NAMES.index(f"A_{f}_MCP") for f in hand.FINGERS]
SLIDES = slice(len(hand.ACTUATOR_NAMES) - 3, None)  # slide columns of a control vector
SLIDE_Z = hand.ACTUATOR_NAMES.index("A_slide_z")
OFF, RAISING, HOLDING, LOWERING = range(4)  # clamp states
STD_FLOOR = 1e-3  # N, smallest per-sensor scale of the oracle's embedding


@dataclass(frozen=True)
class DrawerConfig:
    """Physics options of the drawer scene."""

    density: float = scene.OBJECT_DENSITY  # kg / m^3
    clamp_height: float = CLAMP_HEIGHT  # m
    settle_steps: int = SETTLE_STEPS


def compartment_centres() -> np.ndarray:
    """Centres of the compartments on the floor, row-major from -y: (ROWS*COLS, 2) m."""
    xs = (np.arange(COLS) - (COLS - 1) / 2) * PITCH[0]
    ys = (np.arange(ROWS) - (ROWS - 1) / 2) * PITCH[1]
    return np.array([(x, y) for y in ys for x in xs])


def path_order(compartments) -> list[int]:
    """Compartments in the order the agent visits them: a snake through the rows."""
    return sorted(compartments, key=lambda c: (c // COLS, c % COLS if (c // COLS) % 2 == 0
                                               else -(c % COLS)))


def hand_home() -> np.ndarray:
    """World position of the hand mount at home (3,) m: the palm above the drawer's centre."""
    return np.array([HOME_OFFSET[0], HOME_OFFSET[1], TRAVEL_HEIGHT])


def rest_pose() -> np.ndarray:
    """Actuator targets of the hand at rest at home, every joint at zero: (16,) rad and m.

    The dataset's episodes start from this pose (the exploration scene's qpos0), so the agent
    travels and docks in it.
    """
    return np.zeros(len(hand.ACTUATOR_NAMES))


def check_p(p: int, available: int) -> None:
    """Raise ValueError unless MIN_OBJECTS <= p <= MAX_OBJECTS and p <= ``available``."""
    if not MIN_OBJECTS <= p <= MAX_OBJECTS:
        raise ValueError(f"p must be between {MIN_OBJECTS} and {MAX_OBJECTS} (the drawer has "
                         f"{MAX_OBJECTS} compartments), got {p}")
    if p > available:
        raise ValueError(f"p={p} is more than the {available} objects to choose from")


def _add_box(body, name: str, centre, half) -> None:
    """A drawer part: a box that the objects and the hand collide with."""
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(centre), size=list(half),
                  rgba=list(DRAWER_RGBA), group=DRAWER_GROUP, contype=hand.WORLD_CONTYPE,
                  conaffinity=hand.WORLD_CONAFFINITY, friction=list(scene.FRICTION))


def _add_drawer(spec: mujoco.MjSpec) -> None:
    """Floor, outer walls and dividers of the drawer (a static body)."""
    body = spec.worldbody.add_body(name="drawer")
    (x0, x1), (y0, y1) = WALL_BOUNDS
    cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
    t = WALL_THICKNESS
    _add_box(body, "floor", (cx, cy, -FLOOR_THICKNESS / 2),
             (hx + t, hy + t, FLOOR_THICKNESS / 2))
    h = RIM_HEIGHT / 2
    for k, x in enumerate((x0 - t / 2, x1 + t / 2)):
        _add_box(body, f"wall_x{k}", (x, cy, h), (t / 2, hy + t, h))
    for k, y in enumerate((y0 - t / 2, y1 + t / 2)):
        _add_box(body, f"wall_y{k}", (cx, y, h), (hx, t / 2, h))
    d = DIVIDER_HEIGHT / 2
    for k in range(1, COLS):
        x = (k - COLS / 2) * PITCH[0]
        _add_box(body, f"divider_x{k}", (x, cy, d), (t / 4, hy, d))
    for k in range(1, ROWS):
        y = (k - ROWS / 2) * PITCH[1]
        _add_box(body, f"divider_y{k}", (cx, y, d), (hx, t / 4, d))


def _lowest(obj: ObjectModel) -> float:
    """Depth (m) of the object's lowest vertex below its centre."""
    return float(-min(p.vertices[:, 2].min() for p in obj.parts))


def build_spec(objects: list[ObjectModel], compartments: list[int], poses: np.ndarray,
               cfg: DrawerConfig = DrawerConfig()) -> mujoco.MjSpec:
    """The drawer with ``objects[i]`` in compartment ``compartments[i]``, in poses (p, 4)."""
    spec = scene.new_spec()
    spec.modelname = "darkdrawer_drawer"
    _add_drawer(spec)
    centres = compartment_centres()
    for i, (obj, c, pose) in enumerate(zip(objects, compartments, poses, strict=True)):
        body = spec.worldbody.add_body(name=f"object_{i}", quat=list(pose),
                                       pos=[*centres[c], _lowest(obj) + DROP_GAP])
        joint = body.add_freejoint(name=f"object_{i}_free")
        joint.damping = [scene.OBJECT_DAMPING, 0.0, 0.0]  # as the exploration scene's ball
        joint.frictionloss = scene.OBJECT_FRICTIONLOSS
        joint.armature = scene.OBJECT_ARMATURE
        scene.add_object_geoms(spec, body, obj, prefix=f"object_{i}",
                               rgba=OBJECT_COLOURS[i % len(OBJECT_COLOURS)])
        for geom in body.geoms:
            geom.density = cfg.density
        # an object whose centre rests above the clamp height (none in the default set) is
        # clamped just above where it rests
        _add_twin(spec, body, i, [*centres[c], max(cfg.clamp_height, _lowest(obj) + DROP_GAP)])
        spec.add_equality(name=f"clamp_{i}", type=mujoco.mjtEq.mjEQ_CONNECT, name1=f"object_{i}",
                          objtype=mujoco.mjtObj.mjOBJ_BODY, active=False, data=[0.0] * 12,
                          solimp=list(CLAMP_SOLIMP))
    hand.add_hand(spec, tuple(hand_home()), slide_range=DRAWER_SLIDE_RANGE)
    spec.worldbody.add_camera(name=DRAWER_CAMERA, pos=[0.03, -0.80, 0.72], fovy=45.0,
                              xyaxes=[1, 0, 0, 0, 0.62, 0.78])
    spec.worldbody.add_light(pos=[0.2, -0.4, 1.0], dir=[-0.2, 0.4, -1.0], diffuse=[0.6] * 3)
    return spec


def _add_twin(spec: mujoco.MjSpec, body, i: int, clamp_point) -> None:
    """The held twin of object ``i``: its geoms on the dataset's ball joint at the clamp point.

    Compiled colliding (so that its body passes MuJoCo's broad phase), it is switched off
    (no collisions, hidden) by the Drawer until the clamp holds the object.
    """
    twin = spec.worldbody.add_body(name=f"held_{i}", pos=list(clamp_point))
    twin.add_joint(name=f"held_{i}_ball", type=mujoco.mjtJoint.mjJNT_BALL,
                   damping=scene.OBJECT_DAMPING, frictionloss=scene.OBJECT_FRICTIONLOSS,
                   armature=scene.OBJECT_ARMATURE)
    for geom in body.geoms:
        twin.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=geom.meshname,
                      density=scene.OBJECT_DENSITY, rgba=list(geom.rgba),
                      friction=list(geom.friction), group=HIDDEN_GROUP,
                      contype=geom.contype, conaffinity=geom.conaffinity)


class Drawer:
    """One drawer episode's compiled scene: indices, clamp points, clamp rule, success tests."""

    def __init__(self, objects: list[ObjectModel], compartments: list[int], poses: np.ndarray,
                 cfg: DrawerConfig = DrawerConfig()):
        self.objects, self.compartments, self.cfg = list(objects), list(compartments), cfg
        self.model = m = build_spec(self.objects, self.compartments, poses, cfg).compile()
        n = len(objects)
        self.bodies = np.array([m.body(f"object_{i}").id for i in range(n)])
        self.twins = np.array([m.body(f"held_{i}").id for i in range(n)])
        self.eqs = np.array([m.equality(f"clamp_{i}").id for i in range(n)])
        free = [m.joint(f"object_{i}_free").id for i in range(n)]
        ball = [m.joint(f"held_{i}_ball").id for i in range(n)]
        self._free_q, self._free_v = m.jnt_qposadr[free], m.jnt_dofadr[free]
        self._ball_q, self._ball_v = m.jnt_qposadr[ball], m.jnt_dofadr[ball]
        self.slide_qpos = np.array([m.jnt_qposadr[m.joint(s).id] for s, _ in hand.SLIDES])
        self.hand_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in hand.JOINT_NAMES])
        self.home = hand_home()
        self.clamp_points = m.body_pos[self.twins].copy()
        self._dock_mounts = self.clamp_points + HOME_OFFSET  # (p, 3) m, mount at each dock
        self.rest_points = self.clamp_points.copy()
        self.state = np.zeros(n, int)
        self.progress = np.zeros(n)
        self._hand_geom = m.geom_contype == hand.HAND_CONTYPE
        self._geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self.bodies]
        self._twin_geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self.twins]
        self._collide = (m.geom_contype[self._geoms[0][0]], m.geom_conaffinity[self._geoms[0][0]])
        self._verts = [[(g, m.mesh_vert[m.mesh_vertadr[m.geom_dataid[g]]:][
            :m.mesh_vertnum[m.geom_dataid[g]]]) for g in geoms] for geoms in self._geoms]
        for i in range(n):
            self._show_twin(i, False)

    def reset(self, data: mujoco.MjData) -> None:
        """Reset ``data``, settle the objects with the hand at rest at home, clamps off."""
        mujoco.mj_resetData(self.model, data)
        for i in range(len(self.objects)):
            self._show_twin(i, False)
        self.state[:], self.progress[:] = OFF, 0.0
        data.ctrl[:] = rest_pose()
        mujoco.mj_forward(self.model, data)
        mujoco.mj_step(self.model, data, nstep=self.cfg.settle_steps)
        data.time = 0.0
        mujoco.mj_forward(self.model, data)

    def mount(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the hand mount (3,) m."""
        return self.home + data.qpos[self.slide_qpos]

    def dock(self, i: int) -> np.ndarray:
        """Slide targets (3,) m that put the hand at the exploration home of compartment ``i``."""
        return self.clamp_points[i] + HOME_OFFSET - self.home

    def step(self, data: mujoco.MjData, ctrl: np.ndarray) -> None:
        """One control step: set ``ctrl`` (16,), step the physics, apply the clamp rule."""
        data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, data)
        self.update_clamps(data)

    def _show_twin(self, i: int, on: bool) -> None:
        """Let the held twin (``on``) or the free object be the one that collides and is seen."""
        m = self.model
        for geoms, active in ((self._twin_geoms[i], on), (self._geoms[i], not on)):
            m.geom_contype[geoms] = self._collide[0] if active else 0
            m.geom_conaffinity[geoms] = self._collide[1] if active else 0
            m.geom_group[geoms] = scene.OBJECT_GEOM_GROUP if active else HIDDEN_GROUP

    def _hold(self, data: mujoco.MjData, i: int) -> None:
        """Hand object ``i`` over to its twin on the ball joint: same orientation and spin."""
        fq, fv, bq, bv = self._free_q[i], self._free_v[i], self._ball_q[i], self._ball_v[i]
        data.qpos[bq:bq + 4] = data.qpos[fq + 3:fq + 7]
        data.qvel[bv:bv + 3] = data.qvel[fv + 3:fv + 6]
        self._show_twin(i, True)

    def _unhold(self, data: mujoco.MjData, i: int) -> None:
        """Hand object ``i`` back from its twin: at the clamp point, its orientation and spin."""
        fq, fv, bq, bv = self._free_q[i], self._free_v[i], self._ball_q[i], self._ball_v[i]
        data.qpos[fq:fq + 3] = self.clamp_points[i]
        data.qpos[fq + 3:fq + 7] = data.qpos[bq:bq + 4]
        data.qvel[fv:fv + 3] = 0.0
        data.qvel[fv + 3:fv + 6] = data.qvel[bv:bv + 3]
        data.qpos[bq:bq + 4] = (1.0, 0.0, 0.0, 0.0)
        data.qvel[bv:bv + 3] = 0.0
        self._show_twin(i, False)

    def update_clamps(self, data: mujoco.MjData) -> None:
        """Engage, raise, hold, lower or release each clamp (rule in the module docstring)."""
        offset = self.mount(data) - self._dock_mounts  # (p, 3) m
        dxy = np.hypot(offset[:, 0], offset[:, 1])
        gripping = data.ctrl[FINGER_MCP].mean() >= GRIP_CTRL
        docked = (dxy < DOCK_TOL[0]) & (np.abs(offset[:, 2]) < DOCK_TOL[1]) & (not gripping)
        near = (offset[:, 2] <= LEAVE_HEIGHT) & (dxy < min(PITCH) / 2)
        busy = np.flatnonzero(docked | (self.state != OFF))
        if not len(busy):
            return
        lifting = gripping and data.ctrl[SLIDE_Z] - data.qpos[self.slide_qpos[2]] >= LIFT_INTENT
        step = 1.0 / RAISE_STEPS
        for i in busy:
            state = self.state[i]
            if state == OFF:
                centre = data.xpos[self.bodies[i]]
                if (np.linalg.norm(centre[:2] - self.clamp_points[i, :2]) < REST_TOL
                        and centre[2] < self.clamp_points[i, 2]):
                    self.rest_points[i] = centre
                    state = RAISING
            elif state == HOLDING and (lifting or not near[i]):
                self._unhold(data, i)
                state = OFF if lifting else LOWERING
            elif state != HOLDING and lifting:
                state = OFF
            elif state == RAISING and not near[i]:
                state = LOWERING
            elif state == LOWERING and docked[i]:
                state = RAISING
            if state == RAISING:
                self.progress[i] = min(1.0, self.progress[i] + step)
                if self.progress[i] >= 1.0:
                    self._hold(data, i)
                    state = HOLDING
            elif state == LOWERING:
                self.progress[i] = max(0.0, self.progress[i] - step)
                state = OFF if self.progress[i] <= 0.0 else LOWERING
            if state == OFF:
                self.progress[i] = 0.0
            self.state[i] = state
            data.eq_active[self.eqs[i]] = state != OFF
            w = self.progress[i]
            self.model.eq_data[self.eqs[i], 3:6] = ((1 - w) * self.rest_points[i]
                                                    + w * self.clamp_points[i])

    def touches_hand(self, data: mujoco.MjData, i: int) -> bool:
        """Whether object ``i`` (or its held twin) is in contact with the hand."""
        g1, g2 = data.contact.geom1[:data.ncon], data.contact.geom2[:data.ncon]
        b1, b2 = self.model.geom_bodyid[g1], self.model.geom_bodyid[g2]
        mine = (self.bodies[i], self.twins[i])
        return bool((np.isin(b1, mine) & self._hand_geom[g2]).any()
                    or (np.isin(b2, mine) & self._hand_geom[g1]).any())

    def lowest_point(self, data: mujoco.MjData, i: int) -> float:
        """Height (m) of object ``i``'s lowest vertex above the floor."""
        return min(float((data.geom_xpos[g][2] + v @ data.geom_xmat[g].reshape(3, 3)[2]).min())
                   for g, v in self._verts[i])

    def lifted(self, data: mujoco.MjData, i: int) -> bool:
        """Object ``i`` is held by the hand, unclamped, its lowest point above OUT_HEIGHT."""
        return (self.state[i] == OFF and data.xpos[self.bodies[i], 2] > OUT_HEIGHT
                and self.touches_hand(data, i) and self.lowest_point(data, i) > OUT_HEIGHT)

    def in_drawer(self, data: mujoco.MjData, i: int) -> bool:
        """Object ``i`` is in its clamp, or lies inside the drawer's walls below the rim."""
        if self.state[i] != OFF:
            return True
        (x0, x1), (y0, y1) = WALL_BOUNDS
        x, y, z = data.xpos[self.bodies[i]]
        inside = x0 < x < x1 and y0 < y < y1
        return inside and (z < RIM_HEIGHT or self.lowest_point(data, i) < RIM_HEIGHT)


# --- The scripted agent's path: segments of actuator targets. --------------------------------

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


def _ramp(start: np.ndarray, stop: np.ndarray, steps: int) -> np.ndarray:
    """Targets moving linearly from ``start`` (16,) to ``stop`` (16,): (steps, 16)."""
    w = (np.arange(1, steps + 1) / steps)[:, None]
    return start + w * (stop - start)


def _move(name: str, cur: np.ndarray, slides, speed: float,
          pose: np.ndarray | None = None) -> Segment:
    """Ramp the targets ``cur`` (16,) to ``slides`` (3,) m at ``speed`` m/s (joints to ``pose``)."""
    stop = (cur if pose is None else pose).copy()
    stop[SLIDES] = slides
    dist = float(np.abs(stop[SLIDES] - cur[SLIDES]).max())
    return Segment(name, _ramp(cur, stop, max(1, int(np.ceil(dist / speed / scene.TIMESTEP)))))


def approach(drawer: Drawer, i: int, cur: np.ndarray) -> list[Segment]:
    """Lift to travel height (the hand relaxing to rest), travel above compartment ``i``'s
    dock, descend, and rest there."""
    dock = drawer.dock(i)
    segs = [_move(f"lift_{i}", cur, (*cur[SLIDES][:2], 0.0), VERTICAL_SPEED, rest_pose())]
    segs.append(_move(f"travel_{i}", segs[-1].ctrl[-1], (*dock[:2], 0.0), TRAVEL_SPEED))
    segs.append(_move(f"descend_{i}", segs[-1].ctrl[-1], dock, VERTICAL_SPEED))
    segs.append(Segment(f"dock_{i}", np.repeat(segs[-1].ctrl[-1:], DOCK_STEPS, axis=0)))
    return segs


def explore(drawer: Drawer, i: int, cur: np.ndarray,
            steps: int = routine.DEFAULT_STEPS) -> list[Segment]:
    """Approach object ``i`` and run the exploration routine from its dock (touch recorded)."""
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
    lift = _ramp(ctrl[-1], up, LIFT_STEPS)
    lift[:, SLIDE_Z] = np.maximum(lift[:, SLIDE_Z], ctrl[-1, SLIDE_Z] + 2 * LIFT_INTENT)
    return approach(drawer, i, cur) + [
        Segment(f"grasp_{i}", ctrl), Segment(f"lift_out_{i}", lift),
        Segment(f"hold_{i}", np.repeat(up[None], HOLD_STEPS, axis=0))]


# --- Identification: the Identifier protocol and the oracle. ----------------------------------

class Identifier(Protocol):
    """What the agent needs: one space where a query image and explored touch are compared."""

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Embedding of query images: (B, 64, 64) uint8 -> (B, D)."""

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Embedding of episode-averaged touch: (B, 19) N -> (B, D)."""


class OracleIdentifier:
    """A perfect f1 from ground truth, the upper bound: an image's touch is its object's template.

    The template of each candidate is its mean touch over ``episodes`` exploration episodes in
    the standard scene (random z-rotations). An image is matched to the nearest (pixel L2) of
    ``gallery`` rendered z-rotations of every candidate; embed is touch standardised by the
    templates' per-sensor mean and std.
    """

    def __init__(self, objects, episodes: int = 5, gallery: int = 36, seed: int = 0,
                 steps: int = routine.DEFAULT_STEPS, nthread: int | None = None):
        rng = np.random.default_rng(seed)
        self.names = [o.name for o in objects]
        self.templates = np.stack([
            simulate.run_episodes(o, scene.random_poses(rng, episodes), steps, nthread)
            .touch.mean(axis=(0, 1)) for o in objects])
        angles = np.linspace(0.0, 2 * np.pi, gallery, endpoint=False)
        self.gallery = np.concatenate([
            simulate.object_images(scene.build_model(o), np.stack([scene.z_rotation(a)
                                                                    for a in angles]))
            for o in objects]).reshape(len(objects) * gallery, -1).astype(np.float32)
        self.gallery_label = np.repeat(np.arange(len(objects)), gallery)
        self.mean = self.templates.mean(axis=0)
        self.std = np.maximum(self.templates.std(axis=0), STD_FLOOR)

    def recognise(self, images: np.ndarray) -> np.ndarray:
        """Index of the candidate each image (B, 64, 64) uint8 shows: (B,) int."""
        flat = check_images(images).reshape(len(images), -1).astype(np.float32)
        dist = (self.gallery ** 2).sum(1)[None] - 2.0 * flat @ self.gallery.T  # + |flat|^2
        return self.gallery_label[dist.argmin(axis=1)]

    def predict_touch(self, images: np.ndarray) -> np.ndarray:
        """The template of the object each image shows: (B, 64, 64) uint8 -> (B, 19) N."""
        return self.templates[self.recognise(images)]

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Touch standardised by the templates' statistics: (B, 19) N -> (B, 19)."""
        return (np.asarray(touch, np.float64) - self.mean) / self.std

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """The standardised template of the object each image shows: (B, 64, 64) -> (B, 19)."""
        return self.embed_touch(self.predict_touch(images))


class CheckpointIdentifier:
    """The learned models of a checkpoint: query image -> f1 -> f2's embedded haptics; explored
    touch -> f2's embedded haptics (the paper's rule, nearest in embedded space)."""

    def __init__(self, directory, objects):
        from darkdrawer.models import load_checkpoint

        self.checkpoint = load_checkpoint(
            directory, expect_sensor_names=list(hand.TOUCH_SENSORS),
            expect_hand_hash=hand.hand_hash(), expect_object_set_hash=objects.content_hash())

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """f2's embedded haptics of averaged touch: (B, 19) N -> (B, 250)."""
        from darkdrawer.evaluate import embed

        return embed(self.checkpoint.f2, np.asarray(touch, np.float32))

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Embedded haptics of f1's predicted touch: (B, 64, 64) uint8 -> (B, 250)."""
        return self.embed_touch(self.checkpoint.f1.predict_touch(check_images(images)))


def check_images(images: np.ndarray) -> np.ndarray:
    """Return ``images`` if they are (B, 64, 64) uint8, else raise a clear ValueError."""
    images = np.asarray(images)
    size = render.IMAGE_SIZE
    if images.dtype != np.uint8 or images.ndim != 3 or images.shape[1:] != (size, size):
        raise ValueError(f"query images must be ({size}, {size}) uint8 grayscale (a batch: "
                         f"(B, {size}, {size})), got shape {images.shape} dtype {images.dtype}")
    return images


def choose(identifier: Identifier, query: np.ndarray,
           touch: np.ndarray) -> tuple[int, np.ndarray]:
    """Object whose embedded touch (p, 19) is nearest the query's: its index, distances (p,)."""
    q = np.asarray(identifier.embed_query(check_images(query[None])), np.float64)
    emb = np.asarray(identifier.embed_touch(np.asarray(touch, np.float32)), np.float64)
    dist = np.linalg.norm(emb - q, axis=1)
    return int(dist.argmin()), dist


# --- Retrieval: sample a problem, explore every compartment, choose, grasp, judge. -----------

VIDEO_STRIDE = 8  # control steps per video frame
VIDEO_FPS = 25  # frames / s: twice real time
VIDEO_SIZE = (640, 480)  # px
INSET = 128  # px, the query image in the video's top-right corner


@dataclass(frozen=True)
class Trial:
    """One retrieval problem: which object lies in which compartment, and which one is wanted."""

    objects: tuple[str, ...]  # names in path order; object i lies in compartments[i]
    compartments: tuple[int, ...]
    poses: np.ndarray  # (p, 4) quaternions (w, x, y, z) the objects are dropped in
    target: int | None  # index of the wanted object; None: unknown (a user's query image)
    query_pose: np.ndarray | None  # (4,) pose of the rendered query image; None: given image


def sample_trial(names: list[str], p: int, rng: np.random.Generator,
                 target: str | None = None) -> Trial:
    """Draw p distinct objects (``target`` among them if given) into random compartments."""
    check_p(p, len(names))
    others = [n for n in names if n != target]
    chosen = list(rng.choice(others, p - (target is not None), replace=False))
    if target is not None:
        chosen.insert(int(rng.integers(p)), target)
    compartments = path_order(rng.choice(MAX_OBJECTS, p, replace=False).tolist())
    poses = scene.random_poses(rng, p)
    index = chosen.index(target) if target is not None else int(rng.integers(p))
    return Trial(tuple(str(n) for n in chosen), tuple(int(c) for c in compartments), poses,
                 index, scene.random_poses(rng, 1)[0])


def query_image(obj: ObjectModel, pose: np.ndarray) -> np.ndarray:
    """The dataset's image of ``obj`` in ``pose`` (4,), from the exploration scene: (64, 64)."""
    return simulate.object_images(scene.build_model(obj), pose[None])[0]


def query_images(objects, trials: list[Trial]) -> list[np.ndarray]:
    """Each trial's query image of its target, one renderer per object: (64, 64) uint8 each."""
    out: list = [None] * len(trials)
    by_target: dict[str, list[int]] = {}
    for k, t in enumerate(trials):
        by_target.setdefault(t.objects[t.target], []).append(k)
    for name, ks in by_target.items():
        poses = np.stack([trials[k].query_pose for k in ks])
        for k, image in zip(ks, simulate.object_images(scene.build_model(objects[name]), poses),
                            strict=True):
            out[k] = image
    return out


def inset_query(frame: np.ndarray, image: np.ndarray) -> np.ndarray:
    """The frame (H, W, 3) with the query image (64, 64), enlarged and framed, top right."""
    big = np.kron(image, np.ones((INSET // image.shape[0],) * 2, np.uint8))
    out = frame.copy()
    out[6:INSET + 14, -INSET - 14:-6] = 255
    out[10:INSET + 10, -INSET - 10:-10] = big[..., None]
    return out


def run(drawer: Drawer, data: mujoco.MjData, segments: list[Segment],
        on_step=None) -> dict[int, np.ndarray]:
    """Execute ``segments``; return the episode-averaged touch (19,) N of each explored object."""
    touch = {}
    for seg in segments:
        total = np.zeros(drawer.model.nsensordata)
        for ctrl in seg.ctrl:
            drawer.step(data, ctrl)
            if seg.explores >= 0:
                total += data.sensordata
            if on_step is not None:
                on_step(data)
        if seg.explores >= 0:
            touch[seg.explores] = total / len(seg.ctrl)
    return touch


def run_trial(objects, trial: Trial, query: np.ndarray, identifier: Identifier,
              steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig = DrawerConfig(),
              frames: list | None = None) -> dict:
    """Explore every compartment, choose one by touch, grasp it, lift it out: the decision.

    With ``frames`` (a list), video frames with the query inset are appended to it.
    """
    drawer = Drawer([objects[n] for n in trial.objects], list(trial.compartments), trial.poses,
                    cfg)
    data = mujoco.MjData(drawer.model)
    drawer.reset(data)
    if frames is None:
        return _run_trial(drawer, data, trial, query, identifier, steps)
    with render.FigureRenderer(drawer.model, *VIDEO_SIZE, camera=DRAWER_CAMERA,
                               show_sites=False) as renderer:
        def on_step(data: mujoco.MjData) -> None:
            if round(data.time / drawer.model.opt.timestep) % VIDEO_STRIDE == 0:
                frames.append(inset_query(renderer.frame(data), query))

        on_step(data)
        return _run_trial(drawer, data, trial, query, identifier, steps, on_step)


def _run_trial(drawer: Drawer, data: mujoco.MjData, trial: Trial, query: np.ndarray,
               identifier: Identifier, steps: int, on_step=None) -> dict:
    path = exploration(drawer, steps)
    touch = run(drawer, data, path, on_step)
    measured = np.stack([touch[i] for i in range(len(trial.objects))])
    chosen, dist = choose(identifier, query, measured)
    retrieval = grasp(drawer, chosen, path[-1].ctrl[-1])
    run(drawer, data, retrieval, on_step)
    path += retrieval
    unstable = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    grasped = not unstable and drawer.lifted(data, chosen) and all(
        drawer.in_drawer(data, j) for j in range(len(trial.objects)) if j != chosen)
    known = trial.target is not None
    identified = chosen == trial.target if known else None
    return {"objects": list(trial.objects), "compartments": list(trial.compartments),
            "target": trial.objects[trial.target] if known else None,
            "chosen": trial.objects[chosen], "chosen_compartment": trial.compartments[chosen],
            "distances": [round(float(x), 4) for x in dist], "identified": identified,
            "grasped": bool(grasped), "success": bool(identified and grasped) if known else None,
            "unstable": bool(unstable), "sim_steps": sum(len(seg.ctrl) for seg in path)}


def split_objects(objects, split: str, target: str | None = None):
    """The ``split`` of ObjectSet ``objects``; a clear ValueError for a ``target`` not in it."""
    pool = objects.split(split)
    if target is not None and target not in pool.names:
        where = (f" (it is in the {objects[target].split!r} split)"
                 if target in objects.names else "")
        raise ValueError(f"unknown object {target!r} for split {split!r} of {objects.name!r}"
                         f"{where}; available: {', '.join(pool.names)}")
    return pool


def _rate(flags) -> float | None:
    flags = [f for f in flags if f is not None]
    return float(np.mean(flags)) if flags else None


def retrieve(objects, identifier: Identifier | None = None, p: int = 3, split: str = "novel",
             target: str | None = None, query: np.ndarray | None = None, trials: int = 1,
             seed: int = 0, video: str | None = None, progress: bool = True,
             steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig = DrawerConfig()) -> dict:
    """Retrieve by touch from drawers of ``p`` objects, ``trials`` times: decisions and rates.

    ``identifier`` defaults to an OracleIdentifier over the split. ``target`` (a name) is put
    in every drawer; ``query`` (64, 64) uint8 replaces the rendered image of the target (with
    no target, the trials are scored by grasp alone). ``video``: MP4 of the first trial.
    """
    from darkdrawer.progress import progress as progress_bar

    pool = split_objects(objects, split, target)
    check_p(p, len(pool))
    if query is not None:
        query = check_images(np.asarray(query)[None])[0]
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    identifier = identifier if identifier is not None else OracleIdentifier(pool, seed=seed)
    start = time.perf_counter()
    problems = [sample_trial(pool.names, p, np.random.default_rng([seed, k]), target)
                for k in range(trials)]
    if query is None:
        images = query_images(pool, problems)
    else:
        images = [query] * trials
        if target is None:  # the user's image of an unknown object: grasps alone are scored
            problems = [dataclasses.replace(t, target=None, query_pose=None) for t in problems]
    decisions, frames = [], []
    with progress_bar(trials, "retrieve", "trial", enabled=progress) as bar:
        for k, (trial, image) in enumerate(zip(problems, images, strict=True)):
            decisions.append(run_trial(pool, trial, image, identifier, steps, cfg,
                                       frames if video is not None and k == 0 else None))
            bar.update(1)
    seconds = time.perf_counter() - start
    identified = [d["identified"] for d in decisions]
    result = {
        "object_set": objects.name, "split": split, "p": p, "trials": trials, "seed": seed,
        "steps": steps, "chance": 1.0 / p,
        "identification_accuracy": _rate(identified),
        "grasp_success_given_identified": _rate(
            [d["grasped"] for d in decisions if d["identified"]]),
        "overall_success": _rate([d["success"] for d in decisions]),
        "grasp_success": _rate([d["grasped"] for d in decisions]),
        "seconds_per_trial": seconds / trials,
        "sim_steps_per_trial": float(np.mean([d["sim_steps"] for d in decisions])),
        "decisions": decisions, "video": None,
    }
    if video is not None:
        result["video"] = str(render.write_video(frames, video, VIDEO_FPS))
    return result
