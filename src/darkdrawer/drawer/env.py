"""``darkdrawer/DrawerRetrieval-v0``: retrieve the object of a query image from a dark drawer.

The drawer of scene.py with p objects; the agent observes the query image (64, 64, 1) uint8,
the 19 touch forces and the hand's own joints (sim/observe.py) and acts by the 16 actuator
targets at 0.01 s a step. ``info["docks"]`` (6, 3) are the six compartments' dock slide
targets (clamped mode) and ``info["centres"]`` (6, 2) m their centres: fixture geometry an
agent may use. Nothing else in a step's ``info`` says where anything is: the objects, their
compartments, the target and the clamps are ground truth, given once, in the last step's
``info["outcome"]`` (and by ``outcome()``, the evaluation call), never while the agent acts.

The agent declares its choice by lifting an object out. The episode terminates with reward 1
once the target has been ``retrieved`` (held by the hand, unclamped, its lowest point above
OUT_HEIGHT, every other object still in the drawer) for SUCCESS_HOLD consecutive steps; with
reward 0 as soon as another object is lifted out or any object leaves the drawer. It truncates
at ``max_steps`` or if the physics becomes unstable (``info["unstable"]``). ``mode`` (a Mode or
its name) is "clamped" or "free" (mode.py).

``shaping`` > 0 adds a potential-based term (which leaves the optimal policy unchanged),
shaping * (phi(s') - phi(s)), phi = the number of compartments searched so far, a compartment
counting as searched once the mount has been lowered within SEARCH_RADIUS of its dock
(horizontally) and below SEARCH_HEIGHT: computed from the hand's own slides and the fixed
geometry alone. Harnesses that build their own drawer (retrieval.py, episodes.py) hand it to
``start`` instead of ``reset``; the agent is the same. Every step returns new arrays and
dicts, the caller's to keep and change; ``darkdrawer bench`` times the step against its
physics alone.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from darkdrawer.drawer.layout import (
    DRAWER_SLIDE_RANGE,
    MAX_OBJECTS,
    RIM_HEIGHT,
    check_p,
    compartment_centres,
)
from darkdrawer.drawer.mode import Mode
from darkdrawer.drawer.scene import DRAWER_CAMERA, Drawer, DrawerConfig, dock_slides
from darkdrawer.drawer.trial import Trial, query_image, sample_trial, split_objects, trial_drawer
from darkdrawer.objects import ObjectSet, load_object_set
from darkdrawer.sim import hand, observe, render
from darkdrawer.sim.render import inset_image

SEARCH_RADIUS = 0.04  # m, mount to a dock (horizontally) for a compartment to count as searched
SEARCH_HEIGHT = 0.005  # m, the mount at most this far above the clamped dock's height
SUCCESS_HOLD = 50  # control steps (0.5 s) the target must stay retrieved: a drop is no success
MAX_STEPS = 24_000  # control steps (240 s) of an episode by default


def _heights(data: mujoco.MjData, bodies: np.ndarray) -> np.ndarray:
    """A live view (p,) m of ``data.xpos``'s heights of ``bodies``, evenly spaced ids (the
    drawer adds each object, then its held twin if any)."""
    picked = slice(bodies[0], bodies[-1] + 1, int(bodies[1] - bodies[0]) if len(bodies) > 1 else 1)
    if not np.array_equal(np.arange(len(data.xpos))[picked], bodies):
        raise ValueError(f"object bodies {bodies} are not evenly spaced")
    return data.xpos[picked, 2]


class DrawerRetrievalEnv(gym.Env):
    """Retrieve the object shown in the query image from a dark drawer of ``p`` objects."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": render.VIDEO_FPS}

    def __init__(self, object_set: str | ObjectSet = "default", split: str = "novel",
                 p: int | None = 3,
                 seed: int | None = None, max_steps: int | None = None, shaping: float = 0.0,
                 render_mode: str | None = None, mode: Mode | str = "clamped",
                 cfg: DrawerConfig | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.objects = (object_set if isinstance(object_set, ObjectSet)
                        else load_object_set(object_set))
        self.pool = self.objects.split(split)
        if p is not None:  # None: a harness's env, which only ``start``s given drawers
            check_p(p, len(self.pool))
        self.p, self.split, self.shaping = p, split, float(shaping)
        self.cfg = cfg or DrawerConfig(mode=mode)
        self.cfg.validate()
        self.max_steps = max_steps or MAX_STEPS
        self._docks = np.stack([dock_slides(c, self.cfg) for c in range(MAX_OBJECTS)])
        self._centres = compartment_centres()
        self.render_mode = render_mode
        self.observation_space = spaces.Dict({
            "query": spaces.Box(0, 255, (render.IMAGE_SIZE, render.IMAGE_SIZE, 1), np.uint8),
            "touch": observe.touch_space(),
            "qpos": observe.qpos_space(DRAWER_SLIDE_RANGE),
        })
        lo, hi = zip(*(r for _, r in hand.JOINT_ACTUATORS), strict=True)
        slides = [DRAWER_SLIDE_RANGE[s] for s, _ in hand.SLIDES]
        self.action_space = spaces.Box(
            np.array([*lo, *(s[0] for s in slides)], np.float32),
            np.array([*hi, *(s[1] for s in slides)], np.float32), dtype=np.float32)
        self._qbounds = (self.observation_space["qpos"].low, self.observation_space["qpos"].high)
        self.drawer: Drawer | None = None
        self.data: mujoco.MjData | None = None
        self.trial: Trial | None = None
        self._renderer: render.FigureRenderer | None = None
        self._query = np.zeros((render.IMAGE_SIZE, render.IMAGE_SIZE, 1), np.uint8)
        self._steps, self._phi, self._seed = 0, 0.0, seed
        self._searched = np.zeros(MAX_OBJECTS, bool)
        self._nsearched = 0
        self._dock_top = float(self._docks[:, 2].max())  # m, the highest dock's slide_z

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw a drawer (options: ``target`` name; or a whole ``trial``, Trial, and its
        ``query`` image (64, 64) uint8), settle it, render the query image."""
        super().reset(seed=seed if seed is not None else self._seed)
        self._seed = None  # the constructor's seed seeds the first reset only
        options = options or {}
        trial = options.get("trial")
        if trial is None:
            if self.p is None:
                raise ValueError("this env has no p: reset it with options={'trial': ...}")
            target = options.get("target")
            split_objects(self.objects, self.split, target)
            trial = sample_trial(self.pool.names, self.p, self.np_random, target)
        query = options.get("query")
        if query is None and trial.target is not None:
            query = query_image(self.pool[trial.objects[trial.target]], trial.query_pose)
        drawer, data = trial_drawer(self.pool, trial, self.cfg)
        return self.start(drawer, data, trial, query)

    @classmethod
    def around(cls, drawer: Drawer, data: mujoco.MjData, trial: Trial | None = None,
               query: np.ndarray | None = None, **kwargs) -> tuple[DrawerRetrievalEnv, dict]:
        """An env started in a harness's ``drawer`` and its reset ``data`` (``trial`` None: its
        objects in their compartments, no target), ``kwargs`` to the constructor: the env and
        its first observation."""
        if trial is None:
            trial = Trial(tuple(o.name for o in drawer.objects), tuple(drawer.compartments),
                          None, None, None)
        env = cls(ObjectSet("drawer", tuple(drawer.objects)), split="all", p=None,
                  cfg=drawer.cfg, **kwargs)
        return env, env.start(drawer, data, trial, query)[0]

    def start(self, drawer: Drawer, data: mujoco.MjData, trial: Trial,
              query: np.ndarray | None) -> tuple[dict, dict]:
        """Begin an episode in a harness's drawer ``drawer`` and its reset ``data``, holding
        ``trial``'s objects (``trial.target`` None: no target, the episode never ends),
        with ``query`` (64, 64) uint8 (None: blank): the first observation and info."""
        self.drawer, self.data, self.trial = drawer, data, trial
        self._query = (np.zeros_like(self._query) if query is None
                       else np.asarray(query, np.uint8).reshape(self._query.shape).copy())
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._io = observe.HandIO(data, observe.hand_qpos_index(drawer.model), self._qbounds)
        self._slide_z = int(drawer.slide_qpos[2])
        target = trial.target
        self._others = [j for j in range(len(trial.objects)) if j != target]
        self._object_z = _heights(data, drawer.bodies)
        self._searched[:], self._nsearched = False, 0
        self._held = 0  # consecutive steps the target has been retrieved
        self._ever_lifted = False  # the target was lifted out at some step
        self._end: str | None = None  # "success", "other", "unstable", "time limit"
        self._steps, self._phi = 0, self._potential()
        return self._obs(), self._info()

    def step(self, action):
        """Apply the 16 actuator targets for one control step (0.01 s)."""
        if self.drawer is None:
            raise RuntimeError("call reset() before step()")
        d, data = self.drawer, self.data
        d.step(data, action)  # MuJoCo clamps each target to its ctrlrange; so does the rule
        self._steps += 1
        unstable = self._io.unstable()
        success = failed = False
        target = self.trial.target
        # the cheap test first: success and failure both need an object's centre above the rim
        if (target is not None and not unstable
                and any(map(RIM_HEIGHT.__lt__, self._object_z.tolist()))):
            above = data.xpos[d.bodies, 2] > RIM_HEIGHT
            lifted = bool(above[target] and d.lifted(data, target))
            self._ever_lifted |= lifted
            self._held = self._held + 1 if lifted and d.retrieved(data, target) else 0
            success = self._held >= SUCCESS_HOLD
            failed = not success and any(
                d.lifted(data, j) or not (d.in_drawer(data, j) or d.touches_hand(data, j))
                for j in self._others if above[j])
        else:
            self._held = 0
        reward = float(success)
        if self.shaping:
            phi = self._potential()
            reward += self.shaping * (phi - self._phi)
            self._phi = phi
        terminated = bool(success or failed)
        # no target (a harness's training episode): the episode runs until the harness stops
        timed_out = target is not None and not terminated and self._steps >= self.max_steps
        truncated = bool((unstable and target is not None) or timed_out)
        info = self._info()
        info["unstable"] = unstable
        if terminated or truncated:
            self._end = ("success" if success else "other" if failed
                         else "unstable" if unstable else "time limit")
            info["outcome"] = self.outcome()
        return self._obs(), reward, terminated, truncated, info

    @property
    def elapsed(self) -> int:
        """Control steps of this episode so far."""
        return self._steps

    def outcome(self) -> dict:
        """Ground truth, for evaluation once the agent has acted: the objects (names) and their
        compartments, the target, how the episode ended so far (``end``: "success", "other"
        (another object lifted or knocked out), "unstable", "time limit", or None: not
        ended by the env), whether the target was ever lifted out, the steps, and the objects
        ``retrieved`` now (scene.Drawer.retrieved)."""
        t, d = self.trial, self.drawer
        return {"objects": list(t.objects), "compartments": list(t.compartments),
                "target": None if t.target is None else t.objects[t.target],
                "end": self._end, "success": self._end == "success",
                "target_lifted": self._ever_lifted, "steps": self._steps,
                "retrieved": [n for i, n in enumerate(t.objects) if d.retrieved(self.data, i)]}

    def _potential(self) -> float:
        """Compartments searched so far, from the hand's own slides and the fixed docks."""
        qpos = self.data.qpos
        # the cheap test first: a mount this high above the highest dock is near none
        if qpos[self._slide_z] - self._dock_top < SEARCH_HEIGHT:
            off = qpos[self.drawer.slide_qpos] - self._docks
            self._searched |= ((np.hypot(off[:, 0], off[:, 1]) < SEARCH_RADIUS)
                               & (off[:, 2] < SEARCH_HEIGHT))
            self._nsearched = int(self._searched.sum())
        return float(self._nsearched)

    def _obs(self) -> dict:
        touch, qpos = self._io.hand()
        return {"query": self._query.copy(), "touch": touch, "qpos": qpos}

    def _info(self) -> dict:
        return {"docks": self._docks.copy(), "centres": self._centres.copy(),
                "steps": self._steps, "searched": self._nsearched}

    def render(self):
        """RGB frame (480, 640, 3) uint8 of the drawer with the query image inset."""
        if self.render_mode != "rgb_array" or self.drawer is None:
            return None
        if self._renderer is None:
            self._renderer = render.FigureRenderer(self.drawer.model, camera=DRAWER_CAMERA,
                                                   show_sites=False)
        return inset_image(self._renderer.frame(self.data), self._query[..., 0])

    def close(self):
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
