"""The scripted agent: search every compartment by touch, explore what it finds, grasp, lift out.

The agent is a policy over what a robot has, by construction: its body (Hand) holds nothing but
a drawer env's ``step`` (env.py) and its observations (the query image, the 19 touch forces,
the hand's own joints), the hand's own model (HandModel: where its sensors and fingertips are
for given joints, with no drawer in it) and the fixture geometry every drawer shares
(layout.py, scene.py: compartment centres, heights, docks). It never holds a simulator handle,
so it cannot read which compartments are occupied, which object lies where, or any pose; the
env ends the episode (EpisodeOver) when the target is out, or another object is.

From rest at home it visits all six compartments along a snake (``search``):

- clamped: lift to travel height, travel, descend to the compartment's dock, rest while the
  clamp (if there is an object) raises it, then run the routine (routine.controls). Nothing
  felt during the whole routine (not its palm press alone): the compartment is empty.
- free: travel above the compartment with the fingers half curled (CLAW, the five tips
  pointing down) and descend the tips over its centre until the first touch (``locate``),
  then, if nothing was felt, beside it (LOCATE_ROWS). Nothing felt down to LOCATE_CLEARANCE
  above the floor in any descent: the compartment is empty. Otherwise the hand lifts, opens
  and runs the routine about the compartment's centre, or (the policy's aim "felt") about
  where the claw's FEEL_GRID descents found the object, as the free-mode training data of
  its identifier did; the object's centre taken at FREE_CENTRE_HEIGHT. Aim "hand": it grasps
  the object there and runs the routine in hand instead (``feel_in_hand``), then puts it back.

Once every compartment is searched it ``decide``s: the compartment whose touch embeds nearest
the query image, after exploring the nearest two again while they are within the policy's
margin of each other (up to its ``explorations``); with an in-hand check (identify.InHandCheck)
it then feels the nearest two in hand (``feel_in_hand``: grasped, lifted a few centimetres
inside the drawer, the routine in hand, put back) and the check's model chooses between them.

To retrieve the chosen compartment's object it ``reach``es it: clamped, it returns to that
compartment's dock; free, exploring may have pushed the object a few centimetres, so the claw
probes a 3 x 3 grid about the centre (``feel``) for where the object lies and how tall it is.
It then runs its mode's grasp from there (grasping.py: the clamped grasp from the dock, the
free grasp placed by the hand's own kinematics at what was felt), lifts the object out and
holds it up. When nothing is felt in the hand at the end of the hold, it feels for the object
again and grasps again, up to the policy's ``attempts`` in all, a portfolio's grasps in turn
(clamped, the clamp hands the object over once: the attempts after the first are the policy's
``fallback``, the free grasp where the claw feels the object the clamp let go); by touch
(``touch_grasp``), it lifts only what the thumb and two fingers feel, lets go on a slip, and
moves each attempt after what it felt.
Every setting is the agent's Policy (policy.py).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

import mujoco
import numpy as np

from darkdrawer.drawer.grasping import (
    CLOSE_STEPS,
    WEDGE_STEPS,
    ByHeight,
    FreeGrasp,
    Grasp,
    Portfolio,
)
from darkdrawer.drawer.identify import embed_query, embed_touch, nearest
from darkdrawer.drawer.layout import (
    DRAWER_SLIDE_RANGE,
    HOME_OFFSET,
    MAX_OBJECTS,
    SLIDE_Z,
    SLIDES,
    compartment_centres,
    hand_home,
    path_order,
    rest_pose,
)
from darkdrawer.drawer.policy import Policy, policy_for
from darkdrawer.drawer.scene import LIFT_INTENT, RAISE_STEPS, DrawerConfig, dock_slides
from darkdrawer.sim import hand, observe, primitives, routine, scene

TRAVEL_SPEED = 0.35  # m/s, horizontal travel between compartments
VERTICAL_SPEED = 0.25  # m/s, lifting and descending
LOCATE_SPEED = 0.12  # m/s, the free mode's descent onto an object
DOCK_STEPS = RAISE_STEPS + 20  # control steps at a dock: the clamp raises, the object settles
EMPTY_FORCE = 0.05  # N, total touch never above this: nothing there
CONTACT_FORCE = 0.05  # N, total touch above this stops the free mode's descent
# the locating hand: fingers half curled, thumb opposed, so that the five tips point down
CLAW = {f"{f}_MCP": 0.8 for f in hand.FINGERS} | {"thumb_ABD": 1.45, "thumb_MCP": 0.75,
                                                  "thumb_PIP": 0.75}
CLAW_TIPS = (-0.024, -0.201, -0.062)  # m, the claw's fingertips' centre from the mount (kinematics)
LOCATE_ROWS = (0.0, 0.025, -0.025)  # m, y offsets of successive descents over a compartment
LOCATE_CLEARANCE = 0.006  # m, the tips above the floor at a descent's end
FREE_CENTRE_HEIGHT = 0.065  # m, free mode: height of the object centre the routine is run about
HOVER = 0.04  # m, lift above the first contact before moving to the dock
FEEL_GRID = tuple((dx, dy) for dy in (-0.03, 0.0, 0.03) for dx in (-0.04, 0.0, 0.04))  # m
FEEL_START = 0.15  # m above the floor: each probe of ``feel`` starts above every object
FEEL_ABOVE = 0.05  # m: aiming, each probe starts this far above the top ``locate`` found
LIFT_Z = 0.20  # m, slide_z target of the lift: the mount 20 cm above travel height
LIFT_STEPS = 80  # control steps of the lift
HOLD_STEPS = 100  # control steps the object is held up before success is judged
# the grasp by touch (Policy.touch_grasp): lift only when the thumb and GRIP_FINGERS fingers
# each feel more than GRIP_FORCE; lift over TOUCH_LIFT_STEPS, and stop, lower and let go when
# the digits' touch falls below SLIP_FRACTION of what it was when the lift began; then grasp
# again from what the close felt: SHIFT towards the digits that touched, or DEEPER (a fraction
# of the felt height) lower when none did
GRIP_FORCE = 0.1  # N
GRIP_FINGERS = 2
TOUCH_LIFT_STEPS = 160
SLIP_FRACTION = 0.2
SHIFT = 0.01  # m
DEEPER = 0.15
RELEASE_RISE = 0.03  # m the hand rises while it opens to put an object back
FLEXION = [hand.CONTROLS.index(j) for j in ("thumb_MCP", "thumb_PIP", "thumb_DIP", "index_MCP",
                                            "middle_MCP", "ring_MCP", "pinky_MCP")]
THUMB = [k for k, n in enumerate(hand.TOUCH_SENSORS) if n.startswith("S_thumb")]
FINGER_SENSORS = [[k for k, n in enumerate(hand.TOUCH_SENSORS) if n.startswith(f"S_{f}_")]
                  for f in hand.FINGERS]
DIGITS = THUMB + [k for f in FINGER_SENSORS for k in f]


class EpisodeOver(Exception):
    """The env ended the episode (terminated or truncated): the agent stops acting."""


class HandModel:
    """The hand alone, mounted at home in the drawer's slide ranges: the agent's own kinematics
    (where its sensors and fingertips are for given joints), with no drawer and no objects."""

    def __init__(self):
        spec = scene.new_spec()
        hand.add_hand(spec, tuple(hand_home()), slide_range=DRAWER_SLIDE_RANGE)
        self.model = m = spec.compile()
        self.data = mujoco.MjData(m)
        self.limits = m.actuator_ctrlrange.T.copy()  # (2, 16) its actuators' range
        self._qpos = observe.hand_qpos_index(m)
        self._hinges = self._qpos[:len(hand.JOINT_NAMES)]
        self._sites = m.sensor_objid[[m.sensor(name).id for name in hand.TOUCH_SENSORS]]
        self._mount = m.body("hand_mount").id
        self._tips = [self._sites[hand.TOUCH_SENSORS.index(f"S_{f}_distal")]
                      for f in ("thumb", "index", "middle")]

    def sensor_positions(self, qpos: np.ndarray) -> np.ndarray:
        """Where the 19 touch sensors are with the joints and slides at ``qpos`` (25,) (the
        observation's layout): (19, 3) m, world frame."""
        d = self.data
        d.qpos[self._qpos] = qpos
        mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self._sites].copy()

    def _tips_at(self, pose: np.ndarray) -> np.ndarray:
        """The thumb's, index's and middle finger's tips (3, 3) m, world frame, with the joints
        at targets ``pose`` (16,) and the slides at home."""
        m, d = self.model, self.data
        angles = hand.joint_angles(dict(zip(hand.CONTROLS, pose, strict=True)))
        d.qpos[:] = m.qpos0
        d.qpos[self._hinges] = [angles[j] for j in hand.JOINT_NAMES]
        mujoco.mj_kinematics(m, d)
        return d.site_xpos[self._tips]

    def pinch_point(self, pose: np.ndarray) -> np.ndarray:
        """Where the point midway between the thumb's tip and the index and middle tips would
        be, from the mount, with the joints at targets ``pose`` (16,): (3,) m."""
        thumb, index, middle = self._tips_at(pose)
        return (thumb + (index + middle) / 2) / 2 - self.data.xpos[self._mount]


@functools.cache
def hand_model() -> HandModel:
    """This process's one HandModel (compiled once: every call sets all it reads)."""
    return HandModel()


class Hand:
    """The agent's body: actuator targets into a drawer env (env.py), its observations out
    (touch, the hand's own joints), and the hand's own kinematics (HandModel). It holds no
    simulator handle: all it learns of the drawer comes through ``env.step``."""

    def __init__(self, env, obs: dict, on_step: Callable[[], None] | None = None):
        self._step, self._obs, self._on_step = env.step, obs, on_step
        self.body = hand_model()
        self.home = hand_home()
        self.limits = self.body.limits
        self.steps = 0
        self.ended = False  # the env has terminated or truncated the episode

    def step(self, ctrl: np.ndarray) -> np.ndarray:
        """One control step with targets ``ctrl`` (16,): the touch forces after it (19,) N;
        EpisodeOver once the env has ended the episode."""
        if self.ended:
            raise EpisodeOver
        self._obs, _, terminated, truncated, _ = self._step(ctrl)
        self.steps += 1
        if self._on_step is not None:
            self._on_step()
        if terminated or truncated:
            self.ended = True
            raise EpisodeOver
        return self._obs["touch"]

    def query(self) -> np.ndarray:
        """The query image the env shows: (64, 64) uint8."""
        return self._obs["query"][..., 0]

    def mount(self) -> np.ndarray:
        """Where the hand's mount is, from its slide joints: (3,) m, world frame."""
        return self.home + self._obs["qpos"][observe.SLIDE_OBS]

    def sensor_positions(self) -> np.ndarray:
        """Where the 19 touch sensors are, from the hand's own joints: (19, 3) m."""
        return self.body.sensor_positions(self._obs["qpos"])

    def pinch_point(self, pose: np.ndarray) -> np.ndarray:
        """HandModel.pinch_point: (3,) m from the mount for joint targets ``pose`` (16,)."""
        return self.body.pinch_point(pose)


@dataclass
class Reach:
    """Where a grasp starts: the dock (clamped), or where the object was felt (free)."""

    dock: np.ndarray | None = None  # (3,) m slide targets, clamped mode
    at: np.ndarray | None = None  # (2,) m, world frame: the object felt there (free mode)
    top: float | None = None  # m above the floor: its top as felt (free mode)


@dataclass
class Found:
    """What the agent learnt at one compartment."""

    compartment: int
    touch: np.ndarray | None  # (T, 19) N of the exploration; None: felt empty


def free_attempt(grasp: FreeGrasp | Portfolio | ByHeight, attempt: int,
                 reach: Reach) -> FreeGrasp:
    """The free grasp of the ``attempt``-th try (1, 2, ...) at the object felt at ``reach``: a
    grasp's by its regrasp rule, a portfolio's in turn, a height-chosen one's for its height."""
    if isinstance(grasp, ByHeight):
        grasp = grasp.at(reach.top)
    return grasp.attempt(attempt)


def ramp(start: np.ndarray, stop: np.ndarray, steps: int) -> np.ndarray:
    """Targets moving linearly from ``start`` (16,) to ``stop`` (16,): (steps, 16)."""
    w = (np.arange(1, steps + 1) / steps)[:, None]
    return start + w * (stop - start)


def move_ctrl(cur: np.ndarray, slides, speed: float,
              pose: np.ndarray | None = None) -> np.ndarray:
    """Ramp the targets ``cur`` (16,) to ``slides`` (3,) m at ``speed`` m/s (joints to ``pose``)."""
    stop = (cur if pose is None else pose).copy()
    stop[SLIDES] = slides
    dist = float(np.abs(stop[SLIDES] - cur[SLIDES]).max())
    return ramp(cur, stop, max(1, int(np.ceil(dist / speed / scene.TIMESTEP))))


class Explorer(Protocol):
    """A learned exploration (exploration/): the next primitive from what each one felt."""

    def next(self, felt: list[tuple[primitives.Primitive, np.ndarray]],
             steps_left: int) -> primitives.Primitive | None:
        """The next primitive after ``felt`` (each primitive and its touch (steps, 19) N), or
        None to stop; it must fit ``steps_left``."""


class Agent:
    """The scripted searcher: ``search`` every compartment, then ``retrieve`` one."""

    def __init__(self, body: Hand, cfg: DrawerConfig | None = None,
                 policy: Policy | None = None, explorer: Explorer | None = None):
        self.hand, self.cfg = body, cfg or DrawerConfig()
        self.explorer = explorer  # free mode: explores by its primitives instead of the routine
        self.policy = policy or policy_for(self.cfg.mode)
        self.policy.validate(self.cfg.mode)
        # the exploration routine's targets (steps, 16) about home
        self.routine = routine.controls(self.policy.steps, routine.named(self.policy.routine))
        self.cur = rest_pose()
        self.found: list[Found] = []  # what search has felt so far
        self.explorations: list[int] = []  # decide: explorations of each explored compartment
        self.checked: dict[int, float] = {}  # check_in_hand: the checker's distances
        self.attempts = 0  # grasps retrieve has begun
        self.claw = rest_pose()  # the locating pose (16,): CLAW on the rest pose
        self.claw[[hand.ACTUATOR_NAMES.index(f"A_{k}") for k in CLAW]] = list(CLAW.values())

    # -- motion ---------------------------------------------------------------------------
    def play(self, ctrl: np.ndarray, record: bool = False,
             stop: Callable[[np.ndarray], bool] | None = None) -> np.ndarray | None:
        """Execute targets (n, 16), within the actuators' range (as MuJoCo would clamp them);
        the touch of each step (n, 19) when ``record``. With ``stop``, end after the first
        step whose touch (19,) it accepts."""
        ctrl = np.clip(ctrl, *self.hand.limits)
        out = np.empty((len(ctrl), len(hand.TOUCH_SENSORS)), np.float32) if record else None
        for t, c in enumerate(ctrl):
            touch = self.hand.step(c)
            self.cur = c
            if out is not None:
                out[t] = touch
            if stop is not None and stop(touch):
                return out[:t + 1] if out is not None else None
        return out

    def go(self, slides, speed: float, pose: np.ndarray | None = None, **kw):
        """Move the slide targets to ``slides`` (3,) m at ``speed`` m/s (joints to ``pose``)."""
        return self.play(move_ctrl(self.cur, slides, speed, pose), **kw)

    def rest(self, steps: int) -> None:
        """Hold the current targets for ``steps`` control steps."""
        self.play(np.repeat(self.cur[None], steps, axis=0))

    def above(self, xy, pose: np.ndarray) -> None:
        """Lift to travel height (joints to ``pose``), travel until the mount is above ``xy``."""
        self.go((*self.cur[SLIDES][:2], 0.0), VERTICAL_SPEED, pose)
        self.go((*np.subtract(xy, self.hand.home[:2]), 0.0), TRAVEL_SPEED)

    # -- search ---------------------------------------------------------------------------
    def search(self) -> list[Found]:
        """Visit every compartment in path order; what was felt at each (also kept in
        ``found`` as it goes, for a search the env ends early)."""
        self.found = []
        for c in path_order(range(MAX_OBJECTS)):
            self.found.append(self.visit(c))
        return list(self.found)

    def visit(self, c: int) -> Found:
        """Explore compartment ``c`` (or find it empty) by touch."""
        if self.cfg.mode.clamped:
            felt = self.routine_at(self.dock(c))
            return Found(c, None if felt.sum(axis=1).max() <= EMPTY_FORCE else felt)
        top = self.locate(c)
        return Found(c, None if top is None else self.explore_free(c, top))

    def dock(self, c: int) -> np.ndarray:
        """Clamped mode: travel to compartment ``c``'s dock, descend, rest while its clamp
        raises any object: the dock's slide targets (3,) m."""
        dock = dock_slides(c, self.cfg)
        self.above(dock[:2] + self.hand.home[:2], rest_pose())
        self.go(dock, VERTICAL_SPEED)
        self.rest(DOCK_STEPS)
        return dock

    def lower_to(self, slides: np.ndarray) -> None:
        """Free mode: open the hand while moving across above ``slides`` (3,) m, then descend."""
        self.go((*slides[:2], self.cur[SLIDES][2]), TRAVEL_SPEED, rest_pose())
        self.go(slides, VERTICAL_SPEED)

    def routine_at(self, dock: np.ndarray) -> np.ndarray:
        """Run the exploration routine about ``dock`` (3,) m slide targets: its touch (T, 19) N."""
        ctrl = self.routine.copy()
        ctrl[:, SLIDES] += dock
        return self.play(ctrl, record=True)

    def primitive_at(self, dock: np.ndarray, primitive: primitives.Primitive,
                     last: np.ndarray | None = None) -> np.ndarray:
        """Targets (steps, 16) of ``primitive`` about ``dock`` (3,) m, from the last one's
        targets ``last`` (16,) about it (None: the routine's start)."""
        ctrl = primitives.controls([primitive], last)
        ctrl[:, SLIDES] += dock
        return ctrl

    def explore_at(self, dock: np.ndarray) -> np.ndarray:
        """Explore about ``dock`` (3,) m by the explorer's primitives within the policy's steps:
        their touch (T, 19) N."""
        felt, last, left = [], None, self.policy.steps
        while (p := self.explorer.next(felt, left)) is not None and p.steps <= left:
            felt.append((p, self.play(self.primitive_at(dock, p, last), record=True)))
            last, left = p.target(), left - p.steps
        if not felt:
            raise ValueError(f"the explorer chose no primitive within {self.policy.steps} steps")
        return np.concatenate([t for _, t in felt])

    def probe(self, xy) -> np.ndarray | None:
        """Free mode: descend the claw at slide targets ``xy`` (2,) m until the first touch:
        that touch (19,) N, or None when nothing was felt down to LOCATE_CLEARANCE."""
        low = LOCATE_CLEARANCE - CLAW_TIPS[2] - self.hand.home[2]
        force = self.go((*xy, low), LOCATE_SPEED, record=True,
                        stop=lambda touch: touch.sum() > CONTACT_FORCE)[-1]
        return force if force.sum() > CONTACT_FORCE else None

    def tips_height(self) -> float:
        """Height (m above the floor) of the claw's tips, from the hand's own slides."""
        return float(self.hand.mount()[2] + CLAW_TIPS[2])

    def locate(self, c: int) -> float | None:
        """Free mode: descend the claw's tips over compartment ``c``'s centre (then beside it,
        LOCATE_ROWS) until they touch something: the tips' height then (m above the floor,
        about the object's top), or None (nothing there)."""
        centre = compartment_centres()[c]
        for dy in LOCATE_ROWS:
            self.above(centre + (0.0, dy) - CLAW_TIPS[:2], self.claw)
            if self.probe(self.cur[SLIDES][:2]) is not None:
                top = self.tips_height()
                up = self.cur[SLIDES].copy()
                up[2] += HOVER
                self.go(up, VERTICAL_SPEED)
                return top
        return None

    def free_dock(self, c: int, at: np.ndarray | None = None) -> np.ndarray:
        """Free mode: slide targets (3,) m of the routine's home about a point
        FREE_CENTRE_HEIGHT above ``at`` (2,) m, world frame (default compartment ``c``'s
        centre)."""
        xy = compartment_centres()[c] if at is None else at
        return np.array((*xy, FREE_CENTRE_HEIGHT)) + HOME_OFFSET - self.hand.home

    def feel(self, c: int, start: float) -> tuple[np.ndarray, float] | None:
        """Free mode: where the object in compartment ``c`` lies now, by claw descents on a
        FEEL_GRID about its centre, each from ``start`` m above the floor until the first
        touch: the centroid (2,) m of where they touched (each probe's force-weighted sensor
        position), and the highest touch (m above the floor); None if nothing was touched."""
        centre = compartment_centres()[c]
        high = start - CLAW_TIPS[2] - self.hand.home[2]
        self.above(centre - CLAW_TIPS[:2], self.claw)
        points, heights = [], []
        for dx, dy in FEEL_GRID:
            xy = centre + (dx, dy) - CLAW_TIPS[:2] - self.hand.home[:2]
            self.go((*self.cur[SLIDES][:2], high), VERTICAL_SPEED)
            self.go((*xy, high), TRAVEL_SPEED)
            force = self.probe(xy)
            if force is not None:
                points.append(force @ self.hand.sensor_positions()[:, :2] / force.sum())
                heights.append(self.tips_height())
        self.go((*self.cur[SLIDES][:2], high), VERTICAL_SPEED)
        if not points:
            return None
        return np.mean(points, axis=0), max(heights)

    def aim_dock(self, c: int, top: float | None = None) -> np.ndarray:
        """Free mode: the dock (3,) m slide targets the routine runs about at compartment
        ``c``: its centre's (aim "centre"), or the object's centroid's as ``felt_reach`` finds
        it (aim "felt", from the ``top`` ``locate`` found; the centre's where nothing is
        felt)."""
        if self.policy.aim == "centre":
            return self.free_dock(c)
        return self.free_dock(c, self.felt_reach(c, top).at)

    def explore_free(self, c: int, top: float | None = None) -> np.ndarray:
        """Free mode: aim at compartment ``c`` (aim_dock, from the ``top`` found), open the
        hand, move to the dock, run the routine: its touch (T, 19) N. Aim "hand": feel the
        object in hand instead (feel_in_hand, where the claw felt it)."""
        if self.policy.aim == "hand":
            return self.feel_in_hand(self.felt_reach(c, top))
        dock = self.aim_dock(c, top)
        self.lower_to(dock)
        return self.routine_at(dock) if self.explorer is None else self.explore_at(dock)

    def felt_reach(self, c: int, top: float | None = None) -> Reach:
        """Free mode: where the object in compartment ``c`` lies, by ``feel`` (each probe from
        FEEL_ABOVE over the ``top`` ``locate`` found, else from FEEL_START); nothing felt: the
        centre, FREE_CENTRE_HEIGHT."""
        felt = self.feel(c, FEEL_START if top is None else min(FEEL_START, top + FEEL_ABOVE))
        if felt is None:
            return Reach(at=compartment_centres()[c], top=FREE_CENTRE_HEIGHT)
        return Reach(at=felt[0], top=felt[1])

    def feel_in_hand(self, reach: Reach) -> np.ndarray:
        """Free mode: grasp the object at ``reach`` (the policy's first grasp), run the routine
        in hand (routine.held_controls: lifted a few centimetres, inside the drawer), put it
        back down and let go: the routine's touch (T, 19) N."""
        self.free_grasp(free_attempt(self.policy.grasp, 1, reach), reach)
        grip = self.cur.copy()
        touch = self.play(routine.held_controls(grip, self.policy.steps), record=True)
        self.put_back(grip)
        return touch

    def put_back(self, grip: np.ndarray) -> None:
        """Lower a held object to where the grip ``grip`` (16,) took it, open the digits'
        flexion (abduction kept, so that no digit sweeps across it) while rising RELEASE_RISE,
        then lift to travel height."""
        self.go(grip[SLIDES], VERTICAL_SPEED, grip)
        opened = grip.copy()
        opened[FLEXION] = 0.0
        opened[SLIDE_Z] += RELEASE_RISE
        self.play(ramp(self.cur, opened, CLOSE_STEPS // 2))
        self.go((*self.cur[SLIDES][:2], 0.0), VERTICAL_SPEED)

    # -- the choice -----------------------------------------------------------------------
    def decide(self, identifier) -> tuple[Found | None, dict[int, float]]:
        """Search every compartment, embed its touch and the query image observed, and choose
        the nearest: the chosen compartment's Found (None: all felt empty) and the distances by
        compartment. Sequentially (the policy's ``explorations``, ``margin`` and ``budget``):
        while the second nearest is within ``margin`` (relative) of the nearest, either has
        fewer than ``explorations`` explorations and the trial has used fewer than ``budget``
        control steps, both are explored again (one felt empty on a visit is explored no more);
        a compartment's embedding is the mean of its explorations'."""
        found = self.search()
        explored = [f for f in found if f.touch is not None]
        if not explored:
            return None, {}
        q = embed_query(identifier, self.hand.query())
        embeddings = [[e] for e in embed_touch(identifier, np.stack([f.touch for f in explored]))]
        settled = set()  # felt empty on a visit: explored no more, its embedding as it stands
        while True:
            k, dist = nearest(q, np.stack([np.mean(e, axis=0) for e in embeddings]))
            if len(explored) < 2:
                break
            pair = np.argsort(dist, kind="stable")[:2]
            again = [j for j in pair
                     if len(embeddings[j]) < self.policy.explorations and j not in settled]
            margin = self.policy.margin  # inf: never sure while explorations remain
            sure = np.isfinite(margin) and dist[pair[1]] - dist[pair[0]] >= margin * dist[pair[0]]
            spent = self.policy.budget is not None and self.hand.steps >= self.policy.budget
            if not again or sure or spent:
                break
            for j in again:
                touch = self.visit(explored[j].compartment).touch
                if touch is None:
                    settled.add(j)
                else:
                    embeddings[j].append(embed_touch(identifier, touch[None])[0])
        self.explorations = [len(e) for e in embeddings]
        checker = getattr(identifier, "checker", None)  # an InHandCheck's
        if checker is not None and len(explored) > 1:
            k = self.check_in_hand(checker, explored, dist)
        return explored[k], {f.compartment: float(x) for f, x in zip(explored, dist, strict=True)}

    def check_in_hand(self, checker, explored: list[Found], dist: np.ndarray) -> int:
        """Free mode: feel the objects of the nearest two of ``explored`` (by ``dist`` (p,))
        in hand, and choose between them by ``checker``'s distances from the query (kept in
        ``checked`` by compartment): the index in ``explored`` chosen."""
        if self.cfg.mode.clamped:
            raise ValueError("the in-hand check is the free mode's (the clamp holds the object)")
        pair = np.argsort(dist, kind="stable")[:2]
        touch = np.stack([self.feel_in_hand(self.felt_reach(explored[j].compartment))
                          for j in pair])
        i, near = nearest(embed_query(checker, self.hand.query()), embed_touch(checker, touch))
        self.checked = {explored[j].compartment: float(x) for j, x in zip(pair, near,
                                                                          strict=True)}
        return int(pair[i])

    # -- retrieval ------------------------------------------------------------------------
    def retrieve(self, found: Found, reach: Reach | None = None,
                 attempts: int | None = None) -> int:
        """Return to ``found``'s compartment (or start from ``reach``), grasp its object, lift
        it out, hold it up; try again (up to ``attempts``, default the mode's ``attempts``)
        while nothing is felt in the hand: the attempts made."""
        self.attempts = 0
        # the grasp by touch's corrections, each attempt's and then the next's: (shift (2,) m,
        # height fraction lower)
        self.corrections = [(np.zeros(2), 0.0)]
        for attempt in range(1, (attempts or self.policy.attempts) + 1):
            self.attempts = attempt  # kept as it goes, for an attempt the env ends
            if self.grasp(reach if reach is not None and attempt == 1
                          else self.reach(found, attempt), attempt):
                break
        return self.attempts

    def reach(self, found: Found, attempt: int = 1) -> Reach:
        """Clamped: dock at ``found``'s compartment; free (and a clamped policy's fallback, from
        the second ``attempt``): feel where its object is now (exploring may have moved it;
        nothing felt: the centre, FREE_CENTRE_HEIGHT)."""
        if self.cfg.mode.clamped and (attempt == 1 or self.policy.fallback is None):
            return Reach(dock=self.dock(found.compartment))
        return self.felt_reach(found.compartment)

    def grasp(self, reach: Reach, attempt: int = 1) -> bool:
        """Run the mode's grasp from ``reach`` (the ``attempt``-th; a portfolio's grasp in
        turn; a height-chosen one's for the height felt; clamped after the first, the policy's
        fallback), lift the object out, hold it up: whether the hand feels anything at the
        end."""
        grasp = self.policy.grasp
        if attempt > 1 and self.policy.fallback is not None:  # clamped: the object lies free
            grasp, attempt = self.policy.fallback, attempt - 1
        if isinstance(grasp, Grasp):
            self.play(grasp.controls(reach.dock))
        elif self.policy.touch_grasp:
            return self.touch_grasp(free_attempt(grasp, attempt, reach), reach)
        else:
            self.free_grasp(free_attempt(grasp, attempt, reach), reach)
        self.play(self.lift(LIFT_STEPS))
        return self.hold()

    def lift(self, steps: int) -> np.ndarray:
        """Targets (steps, 16) lifting the mount to LIFT_Z from where it is, the slide target
        from the first step on far enough above it (2 LIFT_INTENT) to release a clamp."""
        up = self.cur.copy()
        up[SLIDE_Z] = LIFT_Z
        lift = ramp(self.cur, up, steps)
        lift[:, SLIDE_Z] = np.maximum(lift[:, SLIDE_Z], self.cur[SLIDE_Z] + 2 * LIFT_INTENT)
        return lift

    def hold(self) -> bool:
        """Hold still for HOLD_STEPS: whether the hand feels anything at the end."""
        held = self.play(np.repeat(self.cur[None], HOLD_STEPS, axis=0), record=True)
        return bool(held[-1].sum() > CONTACT_FORCE)

    def touch_grasp(self, grasp: FreeGrasp, reach: Reach) -> bool:
        """Free mode, the grasp by touch: ``grasp`` from ``reach`` moved by the correction the
        attempts before learnt; lift only on the thumb's and GRIP_FINGERS fingers' touch,
        slowly, and let go on a slip; hold it up: whether the hand feels anything at the end.
        On a failure the next attempt's correction is set from what the close felt."""
        shift, deeper = self.corrections[-1]
        grasp = replace(grasp, height=float(np.clip(grasp.height - deeper, 0.05, 0.9)))
        closed = self.free_grasp(grasp, Reach(at=reach.at + shift, top=reach.top))
        thumb = closed[THUMB].sum() > GRIP_FORCE
        fingers = sum(closed[f].sum() > GRIP_FORCE for f in FINGER_SENSORS)
        if thumb and fingers >= GRIP_FINGERS and self.lift_watching(closed[DIGITS].sum()) \
                and self.hold():
            return True
        self.learn_from(thumb, fingers)
        self.let_go()
        return False

    def lift_watching(self, grip: float) -> bool:
        """Lift over TOUCH_LIFT_STEPS while the digits' touch stays above SLIP_FRACTION of
        ``grip`` (N, at the start): whether the lift ended holding."""
        felt = self.play(self.lift(TOUCH_LIFT_STEPS), record=True,
                         stop=lambda touch: touch[DIGITS].sum() < SLIP_FRACTION * grip)
        return len(felt) == TOUCH_LIFT_STEPS and felt[-1][DIGITS].sum() >= SLIP_FRACTION * grip

    def learn_from(self, thumb: bool, fingers: int) -> None:
        """The next attempt's correction from what a failed close felt: SHIFT along the
        pinch towards the side that alone touched (the thumb's or the fingers'), else (both
        touched and it slipped, or neither touched) DEEPER."""
        shift, deeper = self.corrections[-1]
        if thumb == (fingers > 0):
            correction = (shift, deeper + DEEPER)
        else:
            at = self.hand.sensor_positions()[:, :2]
            axis = (at[THUMB].mean(axis=0)
                    - at[FINGER_SENSORS[0] + FINGER_SENSORS[1]].mean(axis=0))
            axis /= max(float(np.linalg.norm(axis)), 1e-9)
            correction = (shift + SHIFT * (axis if thumb else -axis), deeper)
        self.corrections.append(correction)

    def let_go(self) -> None:
        """Open the hand where it is, then lift to travel height."""
        opened = rest_pose()
        opened[SLIDES] = self.cur[SLIDES]
        self.play(ramp(self.cur, opened, CLOSE_STEPS // 2))
        self.go((*self.cur[SLIDES][:2], 0.0), VERTICAL_SPEED)

    def free_grasp(self, grasp: FreeGrasp, reach: Reach) -> np.ndarray:
        """Free mode: preshape while crossing above the object felt, descend until the pinch
        point is at ``grasp.point``, close while pressing, wedge: the touch (19,) N at the
        end."""
        pre, grip, wedge = grasp.poses()
        slides = grasp.point(reach.at, reach.top) - self.hand.pinch_point(pre) - self.hand.home
        slides = np.clip(slides, *self.hand.limits[:, SLIDES])
        self.go((*slides[:2], self.cur[SLIDES][2]), TRAVEL_SPEED, pre)
        self.go(slides, VERTICAL_SPEED)
        for pose, steps in ((grip, CLOSE_STEPS), (wedge, WEDGE_STEPS)):
            target = pose.copy()
            target[SLIDES] = slides - (0.0, 0.0, grasp.press)
            touch = self.play(ramp(self.cur, target, steps), record=True)
        return touch[-1]
