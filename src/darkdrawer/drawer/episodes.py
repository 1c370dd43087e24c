"""The free mode's training episodes: one object resting free in a compartment of the drawer,
found and explored by the agent exactly as in a free-mode trial.

Each episode drops the object in a random z-rotation at a random offset (up to FREE_OFFSET)
from the centre of compartment EPISODE_COMPARTMENT, settles it, and runs the agent's free-mode
visit (``Agent.locate``, ``Agent.aim_dock``, then the routine; aim "hand": ``Agent.felt_reach``,
then the routine in hand, ``Agent.feel_in_hand``; the routine runs even in the rare episode
where the descent felt nothing, since the label is known). The stored pose is the object's
orientation when the hand moves to the routine's start (to the grasp), so that its image is
the one a query shows. The physics depends on (object, pose, offset) alone, so episodes are
independent of one another and of how many processes run them.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from darkdrawer.drawer.agent import Agent, Hand
from darkdrawer.drawer.env import DrawerRetrievalEnv
from darkdrawer.drawer.layout import FREE_OFFSET
from darkdrawer.drawer.mode import FREE
from darkdrawer.drawer.policy import AIMS, policy_for
from darkdrawer.drawer.scene import Drawer, DrawerConfig
from darkdrawer.lru import LruCache
from darkdrawer.objects import ObjectModel
from darkdrawer.sim import primitives, routine, scene

EPISODE_COMPARTMENT = 4  # row 1, middle column: the hand touches no wall from any compartment
CACHE_SIZE = 8  # compiled one-object drawers kept (episodes visit objects in order)
_DRAWERS: LruCache[Drawer] = LruCache(CACHE_SIZE)


def _drawer(obj: ObjectModel) -> Drawer:
    """The compiled free drawer holding ``obj`` alone in EPISODE_COMPARTMENT (cached)."""
    return _DRAWERS.get(scene.object_key(obj), lambda: Drawer(
        [obj], [EPISODE_COMPARTMENT], scene.random_poses(np.random.default_rng(0), 1),
        DrawerConfig(mode=FREE)))


def draw_placement(rng: np.random.Generator, rotation: str = "z") -> tuple[np.ndarray, np.ndarray]:
    """A drop pose (4,) quaternion and an offset (2,) m from the compartment's centre."""
    return scene.random_poses(rng, 1, rotation)[0], rng.uniform(-FREE_OFFSET, FREE_OFFSET, 2)


def placed(obj: ObjectModel, pose: np.ndarray, offset: np.ndarray, explorer=None,
           **policy) -> tuple[Agent, mujoco.MjData, Drawer]:
    """``obj`` dropped in pose ``pose`` (4,) at ``offset`` (2,) m from EPISODE_COMPARTMENT's
    centre and settled, with an agent of the free mode's policy (``policy`` overrides; its
    ``explorer``, agent.Explorer) at home: the agent, the simulation's data and the drawer."""
    drawer = _drawer(obj)
    data = mujoco.MjData(drawer.model)
    qpos = drawer.model.qpos0.copy()
    qpos[drawer.free_pos[0, :2]] += offset  # from the compartment's centre, as compiled
    qpos[drawer.free_quat[0]] = pose
    drawer.reset(data, qpos)
    env, obs = DrawerRetrievalEnv.around(drawer, data)  # no target: the episode only runs
    agent = Agent(Hand(env, obs), drawer.cfg, policy_for(drawer.cfg.mode, **policy), explorer)
    return agent, data, drawer


def free_episode(obj: ObjectModel, pose: np.ndarray, offset: np.ndarray,
                 steps: int = routine.DEFAULT_STEPS, explore: str = routine.ROUTINE_NAME,
                 aim: str = AIMS[0], explorer=None) -> tuple[np.ndarray, np.ndarray, bool]:
    """One free-mode episode, explored with the routine named ``explore`` (or by ``explorer``'s
    primitives, agent.Explorer) about where ``aim`` (policy.AIMS) puts it: touch (steps, 19)
    float32 N, the pose (4,) at the routine's start, and whether the simulation stayed
    stable."""
    if aim == "hand":
        agent, data, drawer = placed(obj, pose, offset, steps=steps, routine=explore, aim=aim)
        reach = agent.felt_reach(EPISODE_COMPARTMENT, agent.locate(EPISODE_COMPARTMENT))
        start = data.xquat[drawer.bodies[0]].copy()  # the label's pose: the harness's
        start /= np.linalg.norm(start)
        touch = agent.feel_in_hand(reach)
    else:
        docked = FreeExplorer(obj, pose, offset, aim, explorer, steps=steps, routine=explore)
        agent, data, start = docked.agent, docked.data, docked.pose
        touch = (agent.routine_at(docked.dock) if explorer is None
                 else agent.explore_at(docked.dock))
    stable = not scene.unstable(data)
    return touch, start, bool(stable and np.isfinite(touch).all())


class FreeExplorer:
    """The free scene docked for an exploration: ``obj`` dropped (``placed``), found and docked
    at as the agent of aim ``aim`` docks for its routine (``policy`` overrides, ``explorer``
    the agent's); then each ``run`` moves through a primitive about that dock as the routine
    would. ``free_episode`` explores from here."""

    def __init__(self, obj: ObjectModel, pose: np.ndarray, offset: np.ndarray,
                 aim: str = "felt", explorer=None, **policy):
        self.agent, self.data, drawer = placed(obj, pose, offset, explorer, aim=aim, **policy)
        self.model = drawer.model
        self.dock = self.agent.aim_dock(EPISODE_COMPARTMENT,
                                        self.agent.locate(EPISODE_COMPARTMENT))
        start = self.data.xquat[drawer.bodies[0]]
        self.pose = start / np.linalg.norm(start)  # (4,) the object's, as the routine starts
        self.agent.lower_to(self.dock)
        self._last = None  # the last primitive's targets (16,), about the dock

    def run(self, primitive: primitives.Primitive, each: int = 1,
            then: Callable[[], None] | None = None, done: int = 0) -> np.ndarray:
        """Move through ``primitive``: its touch (steps, 19) float32 N; ``then()`` after every
        step whose count from the episode's ``done`` steps is a multiple of ``each`` (a film's
        frames), the same motion."""
        ctrl = self.agent.primitive_at(self.dock, primitive, self._last)
        self._last = primitive.target()
        if then is None:
            return self.agent.play(ctrl, record=True)
        cuts = [c - done for c in range(done + each - done % each, done + len(ctrl) + 1, each)]
        touch = []
        for start, end in zip([0, *cuts], [*cuts, len(ctrl)], strict=True):
            if end == start:  # the primitive ended on a frame
                continue
            touch.append(self.agent.play(ctrl[start:end], record=True))
            if end in cuts:
                then()
        return np.concatenate(touch)

    def unstable(self) -> bool:
        """Whether the simulation has gone unstable."""
        return scene.unstable(self.data)
