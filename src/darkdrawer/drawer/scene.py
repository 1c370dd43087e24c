"""The drawer's scene: p objects in compartments (layout.py), the clamps, success tests.

Each compartment holds at most one object, dropped in a random z-rotation and settled under
gravity as a free body (in the free mode also at a random horizontal offset of up to
FREE_OFFSET from the compartment's centre).

Two modes (mode.py). ``free``: no clamps; the objects lie where they settled and the hand finds,
explores and grasps them there (they may slide or tip). ``clamped`` reproduces the paper's
dataset conditions with clamps: there the object is held translationally fixed at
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
  so exploration touch matches the exploration scene's (a connect alone is a soft
  constraint). Raised, the object is out
  of the reach of the floor, the dividers and the neighbours while the routine runs, and a
  grasp can close under it without passing through the floor.
- lower: when the hand leaves the dock (LEAVE_HEIGHT above it, or half a pitch aside), the
  object is handed back to its free body, lowered to where it rested and let go.
- release: a grip that lifts (mean finger MCP target >= GRIP_CTRL and the slide_z target
  LIFT_INTENT above the mount) hands the object back and lets go at once: it is the hand's.
  The exploration routine never commands such a lift while gripping.

The rule reads the actuator targets as MuJoCo applies them, clipped to their ctrlrange.

Success tests: an object is ``lifted`` when it is held by the hand, unclamped, its lowest point
above OUT_HEIGHT; it is ``in_drawer`` while clamped or inside the walls below the rim.

What the agent may know is the fixed geometry alone: ``compartment_centres``, the heights
(CLAMP_HEIGHT, DIVIDER_HEIGHT, RIM_HEIGHT, the floor at 0) and ``dock_slides``; the Drawer's
own attributes (objects, compartments, clamp states) are the simulator's, never the agent's.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from darkdrawer.drawer.layout import (
    CLAMP_HEIGHT,
    DRAWER_SLIDE_RANGE,
    FREE_OFFSET,
    HOME_OFFSET,
    OUT_HEIGHT,
    PITCH,
    RIM_HEIGHT,
    SLIDE_Z,
    WALL_BOUNDS,
    add_drawer,
    compartment_centres,
    hand_home,
    rest_pose,
)
from darkdrawer.drawer.mode import CLAMPED, Mode, get_mode
from darkdrawer.objects import ObjectModel
from darkdrawer.sim import hand, scene

DROP_GAP = 0.003  # m, an object's lowest point starts this far above the floor
SETTLE_STEPS = 120  # control steps of settling before an episode (1.2 s)
RAISE_STEPS = 40  # control steps a clamp takes to raise (or lower) its object
DOCK_TOL = (0.01, 0.01)  # m, horizontal and vertical distance of the mount to a dock
GRIP_CTRL = 1.0  # rad, mean finger MCP target at or above which the hand grips
LIFT_INTENT = 0.03  # m, slide_z target this far above the mount while gripping: release
LEAVE_HEIGHT = 0.02  # m, mount above the dock at which a clamp lowers its object
REST_TOL = 0.02  # m, an object this close (horizontally) to its clamp point can be clamped
CLAMP_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)  # stiffer than MuJoCo's default: < 1 mm give
DRAWER_CAMERA = "drawer_cam"
HIDDEN_GROUP = 5  # geom group of whichever of an object and its held twin is switched off
OBJECT_COLOURS = ((0.82, 0.55, 0.30, 1), (0.35, 0.55, 0.80, 1), (0.55, 0.75, 0.40, 1),
                  (0.80, 0.40, 0.45, 1), (0.70, 0.60, 0.85, 1), (0.85, 0.80, 0.40, 1))
FINGER_MCP = [hand.ACTUATOR_NAMES.index(f"A_{f}_MCP") for f in hand.FINGERS]
OFF, RAISING, HOLDING, LOWERING = range(4)  # clamp states
# MuJoCo's coordinate layouts: a free joint's qpos is its position (m) then its quaternion, its
# qvel the linear (m/s) then the angular velocity (rad/s); a ball joint's qpos is a quaternion,
# its qvel an angular velocity; a connect's eq_data holds its anchor on body 1, then on body 2
FREE_POS, FREE_QUAT = slice(0, 3), slice(3, 7)
FREE_LINVEL, FREE_ANGVEL = slice(0, 3), slice(3, 6)
BALL_QUAT, BALL_ANGVEL = slice(0, 4), slice(0, 3)
CONNECT_ANCHOR2 = slice(3, 6)  # m, the connect's target point (world: no body 2)
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)
SNAPSHOT_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # all that stepping reads from MjData


@dataclass(frozen=True)
class DrawerConfig:
    """Physics options of the drawer scene."""

    mode: Mode | str = CLAMPED  # a Mode or its name (mode.MODES): held as its Mode
    density: float = scene.OBJECT_DENSITY  # kg / m^3
    clamp_height: float = CLAMP_HEIGHT  # m
    settle_steps: int = SETTLE_STEPS
    offset: float = FREE_OFFSET  # m, free mode: largest offset from a compartment's centre

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", get_mode(self.mode))  # a bad name: ValueError

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if not 0.0 <= self.offset <= min(PITCH) / 4:
            raise ValueError(f"offset must be between 0 and {min(PITCH) / 4} m, got {self.offset}")
        if self.settle_steps < 0:
            raise ValueError(f"settle_steps must be >= 0, got {self.settle_steps}")


def clamp_point(c: int, cfg: DrawerConfig = DrawerConfig()) -> np.ndarray:
    """Compartment ``c``'s clamp point (3,) m: its centre, ``cfg.clamp_height`` above the floor."""
    return np.array([*compartment_centres()[c], cfg.clamp_height])


def dock_slides(c: int, cfg: DrawerConfig = DrawerConfig()) -> np.ndarray:
    """Slide targets (3,) m that put the hand at the exploration home of compartment ``c``'s
    clamp point: fixed geometry, the same whether or not the compartment is occupied."""
    return clamp_point(c, cfg) + HOME_OFFSET - hand_home()





def _lowest(obj: ObjectModel) -> float:
    """Depth (m) of the object's lowest vertex below its centre."""
    return float(-min(p.vertices[:, 2].min() for p in obj.parts))


def build_spec(objects: list[ObjectModel], compartments: list[int], poses: np.ndarray,
               cfg: DrawerConfig = DrawerConfig(),
               offsets: np.ndarray | None = None) -> mujoco.MjSpec:
    """The drawer with ``objects[i]`` in compartment ``compartments[i]``, in poses (p, 4);
    free mode: at ``offsets`` (p, 2) m from the compartments' centres (none: at the centres)."""
    cfg.validate()
    spec = scene.new_spec()
    spec.modelname = "darkdrawer_drawer"
    add_drawer(spec)
    centres = compartment_centres()[list(compartments)]
    if not cfg.mode.clamped and offsets is not None:
        centres = centres + np.asarray(offsets).reshape(len(objects), 2)
    for i, (obj, centre, c, pose) in enumerate(zip(objects, centres, compartments, poses,
                                                    strict=True)):
        body = spec.worldbody.add_body(name=f"object_{i}", quat=list(pose),
                                       pos=[*centre, _lowest(obj) + DROP_GAP])
        joint = body.add_freejoint(name=f"object_{i}_free")
        joint.damping = [scene.OBJECT_DAMPING, 0.0, 0.0]  # as the exploration scene's ball
        joint.frictionloss = scene.OBJECT_FRICTIONLOSS
        joint.armature = scene.OBJECT_ARMATURE
        scene.add_object_geoms(spec, body, obj, prefix=f"object_{i}",
                               rgba=OBJECT_COLOURS[i % len(OBJECT_COLOURS)])
        for geom in body.geoms:
            geom.density = cfg.density
        if not cfg.mode.clamped:
            continue
        # an object whose centre rests above the clamp height (none in the default set) is
        # never clamped: the hand explores it where it stands
        _add_twin(spec, body, i, clamp_point(c, cfg))
        spec.add_equality(name=f"clamp_{i}", type=mujoco.mjtEq.mjEQ_CONNECT, name1=f"object_{i}",
                          objtype=mujoco.mjtObj.mjOBJ_BODY, active=False, data=[0.0] * 12,
                          solimp=list(CLAMP_SOLIMP))
    hand.add_hand(spec, tuple(hand_home()), slide_range=DRAWER_SLIDE_RANGE)
    spec.worldbody.add_camera(name=DRAWER_CAMERA, pos=[0.03, -0.80, 0.72], fovy=45.0,
                              xyaxes=[1, 0, 0, 0, 0.62, 0.78])
    spec.worldbody.add_light(pos=[0.2, -0.4, 1.0], dir=[-0.2, 0.4, -1.0], diffuse=[0.6] * 3)
    return spec


def _add_twin(spec: mujoco.MjSpec, body, i: int, point) -> None:
    """The held twin of object ``i``: its geoms on the dataset's ball joint at ``point`` (3,) m,
    its compartment's clamp point.

    Compiled colliding (so that its body passes MuJoCo's broad phase), it is switched off
    (no collisions, hidden) by the Drawer until the clamp holds the object.
    """
    twin = spec.worldbody.add_body(name=f"held_{i}", pos=list(point))
    twin.add_joint(name=f"held_{i}_ball", type=mujoco.mjtJoint.mjJNT_BALL,
                   damping=scene.OBJECT_DAMPING, frictionloss=scene.OBJECT_FRICTIONLOSS,
                   armature=scene.OBJECT_ARMATURE)
    for geom in body.geoms:
        twin.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=geom.meshname,
                      density=scene.OBJECT_DENSITY, rgba=list(geom.rgba),
                      friction=list(geom.friction), group=HIDDEN_GROUP,
                      contype=geom.contype, conaffinity=geom.conaffinity)


def _coords(start: np.ndarray, part: slice) -> np.ndarray:
    """Indices (n, k) of the ``part`` of each joint's coordinates, which begin at ``start`` (n,)."""
    return start[:, None] + np.arange(part.start, part.stop)


class Drawer:
    """One drawer episode's compiled scene: indices, clamp points, clamp rule, success tests."""

    def __init__(self, objects: list[ObjectModel], compartments: list[int], poses: np.ndarray,
                 cfg: DrawerConfig = DrawerConfig(), offsets: np.ndarray | None = None):
        self.objects, self.compartments, self.cfg = list(objects), list(compartments), cfg
        self.model = m = build_spec(self.objects, self.compartments, poses, cfg,
                                    offsets).compile()
        n = len(objects)
        self.clamped = cfg.mode.clamped
        self.bodies = np.array([m.body(f"object_{i}").id for i in range(n)])
        free = [m.joint(f"object_{i}_free").id for i in range(n)]
        # (p, k) qpos / qvel indices of each object's free body and of its held twin's ball
        self.free_pos = _coords(m.jnt_qposadr[free], FREE_POS)
        self.free_quat = _coords(m.jnt_qposadr[free], FREE_QUAT)
        self._free_linvel = _coords(m.jnt_dofadr[free], FREE_LINVEL)
        self._free_angvel = _coords(m.jnt_dofadr[free], FREE_ANGVEL)
        self.slide_qpos = np.array([m.jnt_qposadr[m.joint(s).id] for s, _ in hand.SLIDES])
        self.hand_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in hand.JOINT_NAMES])
        self._slide_z_qpos = m.jnt_qposadr[m.joint("slide_z").id]
        self._ctrl_range = m.actuator_ctrlrange.T.copy()  # (2, nu) the targets' low and high
        self.home = hand_home()
        self.clamp_points = np.stack([clamp_point(c, cfg) for c in self.compartments])
        self._dock_mounts = self.clamp_points + HOME_OFFSET  # (p, 3) m, mount at each dock
        # the same as Python floats, for the cheap tests of update_clamps (the same arithmetic)
        self._home = [float(h) for h in self.home]
        self._slides = [int(i) for i in self.slide_qpos]
        self._dock_xy = [(float(x), float(y)) for x, y, _ in self._dock_mounts]
        self._dock_z = float(self._dock_mounts[0, 2])  # every dock's: one clamp height
        self.rest_points = self.clamp_points.copy()
        self.state = np.zeros(n, int)
        self.progress = np.zeros(n)
        self._busy = False  # some clamp is not OFF, or was engaging at the last step
        self._hand_geom = m.geom_contype == hand.HAND_CONTYPE
        self._geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self.bodies]
        self._verts = [[(g, m.mesh_vert[m.mesh_vertadr[m.geom_dataid[g]]:][
            :m.mesh_vertnum[m.geom_dataid[g]]]) for g in geoms] for geoms in self._geoms]
        self._mine = [{int(b)} for b in self.bodies]
        if not self.clamped:
            return
        self.twins = np.array([m.body(f"held_{i}").id for i in range(n)])
        self._mine = [{int(b), int(t)} for b, t in zip(self.bodies, self.twins, strict=True)]
        self.eqs = np.array([m.equality(f"clamp_{i}").id for i in range(n)])
        ball = [m.joint(f"held_{i}_ball").id for i in range(n)]
        self._ball_quat = _coords(m.jnt_qposadr[ball], BALL_QUAT)
        self._ball_angvel = _coords(m.jnt_dofadr[ball], BALL_ANGVEL)
        self._twin_geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self.twins]
        self._collide = (m.geom_contype[self._geoms[0][0]], m.geom_conaffinity[self._geoms[0][0]])
        for i in range(n):
            self._show_twin(i, False)

    def reset(self, data: mujoco.MjData, qpos: np.ndarray | None = None) -> None:
        """Reset ``data`` (to ``qpos`` (nq,) if given), settle the objects with the hand at rest
        at home, clamps off."""
        mujoco.mj_resetData(self.model, data)
        if qpos is not None:
            data.qpos[:] = qpos
        for i in range(len(self.objects) if self.clamped else 0):
            self._show_twin(i, False)
        self.state[:], self.progress[:], self._busy = OFF, 0.0, False
        data.ctrl[:] = rest_pose()
        mujoco.mj_forward(self.model, data)
        mujoco.mj_step(self.model, data, nstep=self.cfg.settle_steps)
        data.time = 0.0
        mujoco.mj_forward(self.model, data)

    def snapshot(self, data: mujoco.MjData) -> tuple:
        """Everything that evolves in an episode: ``data``'s integration state and the clamps'
        (their rule's state, the twins' switches and anchors in the model)."""
        state = np.empty(mujoco.mj_stateSize(self.model, SNAPSHOT_STATE))
        mujoco.mj_getState(self.model, data, state, SNAPSHOT_STATE)
        m = self.model
        return (state, self.state.copy(), self.progress.copy(), self.rest_points.copy(),
                self._busy, m.geom_contype.copy(), m.geom_conaffinity.copy(),
                m.geom_group.copy(), m.eq_data.copy())

    def restore(self, data: mujoco.MjData, snap: tuple) -> None:
        """Put ``data`` and the clamps back where ``snapshot`` found them."""
        m = self.model
        state, self.state[:], self.progress[:], self.rest_points[:], self._busy, \
            m.geom_contype[:], m.geom_conaffinity[:], m.geom_group[:], m.eq_data[:] = snap
        mujoco.mj_setState(m, data, state, SNAPSHOT_STATE)
        mujoco.mj_forward(m, data)

    def mount(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the hand mount (3,) m."""
        return self.home + data.qpos[self.slide_qpos]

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
        data.qpos[self._ball_quat[i]] = data.qpos[self.free_quat[i]]
        data.qvel[self._ball_angvel[i]] = data.qvel[self._free_angvel[i]]
        self._show_twin(i, True)

    def _unhold(self, data: mujoco.MjData, i: int) -> None:
        """Hand object ``i`` back from its twin: at the clamp point, its orientation and spin."""
        data.qpos[self.free_pos[i]] = self.clamp_points[i]
        data.qpos[self.free_quat[i]] = data.qpos[self._ball_quat[i]]
        data.qvel[self._free_linvel[i]] = 0.0
        data.qvel[self._free_angvel[i]] = data.qvel[self._ball_angvel[i]]
        data.qpos[self._ball_quat[i]] = IDENTITY_QUAT
        data.qvel[self._ball_angvel[i]] = 0.0
        self._show_twin(i, False)

    def update_clamps(self, data: mujoco.MjData) -> None:
        """Engage, raise, hold, lower or release each clamp (rule in the module docstring)."""
        if not self.clamped:
            return
        if not self._busy and not self._may_dock(data):
            return  # every clamp off and the hand away from every dock: nothing to do
        offset = self.mount(data) - self._dock_mounts  # (p, 3) m
        dxy = np.hypot(offset[:, 0], offset[:, 1])
        ctrl = data.ctrl.clip(*self._ctrl_range)  # the targets as MuJoCo applies them
        gripping = ctrl[FINGER_MCP].mean() >= GRIP_CTRL
        docked = (dxy < DOCK_TOL[0]) & (np.abs(offset[:, 2]) < DOCK_TOL[1]) & (not gripping)
        near = (offset[:, 2] <= LEAVE_HEIGHT) & (dxy < min(PITCH) / 2)
        busy = np.flatnonzero(docked | (self.state != OFF))
        self._busy = bool(len(busy))
        if not self._busy:
            return
        lifting = gripping and ctrl[SLIDE_Z] - data.qpos[self._slide_z_qpos] >= LIFT_INTENT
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
            self.model.eq_data[self.eqs[i], CONNECT_ANCHOR2] = ((1 - w) * self.rest_points[i]
                                                                + w * self.clamp_points[i])

    def _may_dock(self, data: mujoco.MjData) -> bool:
        """Whether the mount is within DOCK_TOL of some dock on each axis (docking needs it)."""
        qpos, (sx, sy, sz), (hx, hy, hz) = data.qpos, self._slides, self._home
        if abs(float(qpos[sz]) + hz - self._dock_z) >= DOCK_TOL[1]:
            return False
        x, y, tol = float(qpos[sx]) + hx, float(qpos[sy]) + hy, DOCK_TOL[0]
        return any(abs(x - dx) < tol and abs(y - dy) < tol for dx, dy in self._dock_xy)

    def touches_hand(self, data: mujoco.MjData, i: int) -> bool:
        """Whether object ``i`` (or its held twin) is in contact with the hand."""
        g1, g2 = data.contact.geom1[:data.ncon], data.contact.geom2[:data.ncon]
        b1, b2 = self.model.geom_bodyid[g1], self.model.geom_bodyid[g2]
        mine = list(self._mine[i])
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

    def retrieved(self, data: mujoco.MjData, i: int) -> bool:
        """The physics stayed stable, object ``i`` is ``lifted`` and every other one is still
        ``in_drawer``: a successful retrieval of ``i``."""
        return (not scene.unstable(data) and self.lifted(data, i)
                and all(self.in_drawer(data, j) for j in range(len(self.objects)) if j != i))

    def in_drawer(self, data: mujoco.MjData, i: int) -> bool:
        """Object ``i`` is in its clamp, or lies inside the drawer's walls below the rim."""
        if self.state[i] != OFF:
            return True
        (x0, x1), (y0, y1) = WALL_BOUNDS
        x, y, z = data.xpos[self.bodies[i]]
        inside = x0 < x < x1 and y0 < y < y1
        return inside and (z < RIM_HEIGHT or self.lowest_point(data, i) < RIM_HEIGHT)
