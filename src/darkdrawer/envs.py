"""Gymnasium environments: retrieval from the drawer, and free exploration of one object.

``darkdrawer/DrawerRetrieval-v0`` (DrawerRetrievalEnv) is the whole task: the drawer of
drawer.py with p objects, the query image of one of them, touch and proprioception only.
``darkdrawer/Explore-v0`` (ExploreEnv) is the dataset's exploration scene, one object on its
ball joint, for research on learned exploration.

Keyword arguments choose the object set, the split, p and a seed (which seeds the first
reset; ``reset(seed=...)`` as usual otherwise). Both act by the 16 actuator targets (rad, m;
within their ctrlrange) at 0.01 s a step and observe the 19 touch forces (N) and ``qpos``:
the hand's 22 joint angles then its 3 slides (m, relative to home), clipped to the joint
ranges padded by QPOS_MARGIN. Both are deterministic: the same seed gives the same episode.
Every step returns new arrays and dicts, the caller's to keep and change; ``darkdrawer bench``
times the step against its physics alone. In ``gymnasium.make_vec(..., vectorization_mode=
"async")``, pass ``vector_kwargs={"context": "forkserver"}`` (or "spawn") once this process has
rendered (a DrawerRetrieval reset renders its query image): workers forked after EGL hang.

Retrieval semantics (drawer/scene.py: the modes, the clamp rule of the clamped mode): the
agent declares its choice by lifting an object out. The episode terminates with reward 1 as
soon as the target is held by the hand, unclamped, its lowest point above drawer.OUT_HEIGHT,
while every other object is still in the drawer; it terminates with reward 0 if another object
is lifted out or any object leaves the drawer. It truncates at ``max_steps`` or if the physics
becomes unstable (``info["unstable"]``). ``mode`` (a drawer Mode or its name) is "clamped"
(objects held at their compartment's clamp point while the hand rests at its dock) or "free"
(objects lie where they fell, offset and rotated at random).

No observation is privileged: the query image (64, 64, 1) uint8, the touch and the hand's own
joints are what a robot would have. ``shaping`` > 0 adds a potential-based term (which leaves
the optimal policy unchanged), shaping * (phi(s') - phi(s)), phi = the number of compartments
searched so far, a compartment counting as searched once the mount has been lowered within
SEARCH_RADIUS of its dock (horizontally) and below SEARCH_HEIGHT: computed from the hand's
own slides and the fixed geometry alone. ``info["docks"]`` (6, 3) are the six compartments'
dock slide targets in the clamped mode, fixture geometry an agent may use. The rest of
``info`` (the objects, their compartments, the target, the clamps) is ground truth for
evaluation: an agent that identifies by touch must not read it.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from darkdrawer import drawer
from darkdrawer.objects import load_object_set
from darkdrawer.sim import hand, render, routine, scene
from darkdrawer.sim.render import inset_image

QPOS_MARGIN = 0.3  # rad or m beyond a joint's range that a qpos observation may reach
SEARCH_RADIUS = 0.04  # m, mount to a dock (horizontally) for a compartment to count as searched
SEARCH_HEIGHT = 0.005  # m, the mount at most this far above the clamped dock's height


def _qpos_space(slide_range) -> spaces.Box:
    """Box of the hand's 22 joint angles (rad) then its 3 slides (m)."""
    ranges = [hand.JOINT_RANGES[j] for j in hand.JOINT_NAMES] + [slide_range[s] for s, _ in
                                                                hand.SLIDES]
    r = np.array(ranges, np.float64)
    return spaces.Box((r[:, 0] - QPOS_MARGIN).astype(np.float32),
                      (r[:, 1] + QPOS_MARGIN).astype(np.float32), dtype=np.float32)


def _action_space(model: mujoco.MjModel) -> spaces.Box:
    """Box of the 16 actuator targets, the actuators' ctrlrange."""
    r = model.actuator_ctrlrange
    return spaces.Box(r[:, 0].astype(np.float32), r[:, 1].astype(np.float32), dtype=np.float32)


def _touch_space() -> spaces.Box:
    return spaces.Box(0.0, np.inf, (len(hand.TOUCH_SENSORS),), np.float32)


class _HandIO:
    """An episode's actions in and observations out, through live views of its MjData."""

    def __init__(self, data: mujoco.MjData, index: np.ndarray, bounds: tuple, qbounds: tuple):
        self.ctrl, self.qpos, self.touch = data.ctrl, data.qpos, data.sensordata
        self.bad = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # its .number: live too
        self.index, (self.low, self.high), (self.qlow, self.qhigh) = index, bounds, qbounds

    def act(self, action) -> np.ndarray:
        """``data.ctrl`` (16,) set to ``action`` (16,) clipped to the bounds, in place."""
        self.ctrl[:] = action
        return self.ctrl.clip(self.low, self.high, out=self.ctrl)

    def unstable(self) -> bool:
        """scene.unstable(data): MuJoCo has reset the data for a bad acceleration."""
        return self.bad.number > 0

    def hand(self) -> tuple[np.ndarray, np.ndarray]:
        """Touch (19,) N and qpos ``index`` (25,) clipped to the qpos bounds, float32, in new
        arrays: what a step returns is the caller's to keep."""
        qpos = self.qpos.take(self.index).astype(np.float32)
        return self.touch.astype(np.float32), qpos.clip(self.qlow, self.qhigh, out=qpos)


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

    def __init__(self, object_set: str = "default", split: str = "novel", p: int = 3,
                 seed: int | None = None, max_steps: int | None = None, shaping: float = 0.0,
                 render_mode: str | None = None, mode: drawer.Mode | str = "clamped",
                 cfg: drawer.DrawerConfig | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.objects = load_object_set(object_set)
        self.pool = self.objects.split(split)
        drawer.check_p(p, len(self.pool))
        self.p, self.split, self.shaping = p, split, float(shaping)
        self.cfg = cfg or drawer.DrawerConfig(mode=mode)
        self.cfg.validate()
        self.max_steps = max_steps or 1200 * drawer.MAX_OBJECTS + 1000
        self._docks = np.stack([drawer.dock_slides(c, self.cfg) for c in range(drawer.MAX_OBJECTS)])
        self.render_mode = render_mode
        self.observation_space = spaces.Dict({
            "query": spaces.Box(0, 255, (render.IMAGE_SIZE, render.IMAGE_SIZE, 1), np.uint8),
            "touch": _touch_space(),
            "qpos": _qpos_space(drawer.DRAWER_SLIDE_RANGE),
        })
        lo, hi = zip(*(r for _, r in hand.JOINT_ACTUATORS), strict=True)
        slides = [drawer.DRAWER_SLIDE_RANGE[s] for s, _ in hand.SLIDES]
        self.action_space = spaces.Box(
            np.array([*lo, *(s[0] for s in slides)], np.float32),
            np.array([*hi, *(s[1] for s in slides)], np.float32), dtype=np.float32)
        self._low = self.action_space.low.astype(np.float64)
        self._high = self.action_space.high.astype(np.float64)
        self._qlow, self._qhigh = (self.observation_space["qpos"].low,
                                   self.observation_space["qpos"].high)
        self.drawer: drawer.Drawer | None = None
        self.data: mujoco.MjData | None = None
        self.trial: drawer.Trial | None = None
        self._renderer: render.FigureRenderer | None = None
        self._query = np.zeros((render.IMAGE_SIZE, render.IMAGE_SIZE, 1), np.uint8)
        self._steps, self._phi, self._seed = 0, 0.0, seed
        self._searched = np.zeros(drawer.MAX_OBJECTS, bool)
        self._nsearched = 0
        self._dock_top = float(self._docks[:, 2].max())  # m, the highest dock's slide_z

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw a drawer (options: ``target`` name), settle it, render the query image."""
        super().reset(seed=seed if seed is not None else self._seed)
        self._seed = None  # the constructor's seed seeds the first reset only
        options = options or {}
        target = options.get("target")
        drawer.split_objects(self.objects, self.split, target)
        self.trial = drawer.sample_trial(self.pool.names, self.p, self.np_random, target)
        self.drawer, self.data = drawer.trial_drawer(self.pool, self.trial, self.cfg)
        d = self.drawer
        self._query = drawer.query_image(self.pool[self.trial.objects[self.trial.target]],
                                         self.trial.query_pose)[..., None]
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._obs_qpos = np.concatenate([d.hand_qpos, d.slide_qpos])
        self._slide_z = int(d.slide_qpos[2])
        self._others = [j for j in range(self.p) if j != self.trial.target]
        self._io = _HandIO(self.data, self._obs_qpos, (self._low, self._high),
                           (self._qlow, self._qhigh))
        self._object_z = _heights(self.data, d.bodies)
        self._static = {"objects": list(self.trial.objects),
                        "compartments": list(self.trial.compartments),
                        "target": self.trial.objects[self.trial.target], "docks": self._docks}
        self._searched[:], self._nsearched = False, 0
        self._steps, self._phi = 0, self._potential()
        return self._obs(), self._info()

    def step(self, action):
        """Apply the 16 actuator targets for one control step (0.01 s)."""
        if self.drawer is None:
            raise RuntimeError("call reset() before step()")
        d, data = self.drawer, self.data
        d.step(data, self._io.act(action))
        self._steps += 1
        unstable = self._io.unstable()
        success = failed = False
        # the cheap test first: success and failure both need an object's centre above the rim
        if not unstable and any(map(drawer.RIM_HEIGHT.__lt__, self._object_z.tolist())):
            target = self.trial.target
            above = data.xpos[d.bodies, 2] > drawer.RIM_HEIGHT
            success = bool(above[target] and d.retrieved(data, target))
            failed = not success and any(
                d.lifted(data, j) or not (d.in_drawer(data, j) or d.touches_hand(data, j))
                for j in self._others if above[j])
        reward = float(success)
        if self.shaping:
            phi = self._potential()
            reward += self.shaping * (phi - self._phi)
            self._phi = phi
        terminated = bool(success or failed)
        truncated = bool(unstable or (not terminated and self._steps >= self.max_steps))
        info = self._info()
        info["success"], info["unstable"] = success, unstable
        return self._obs(), reward, terminated, truncated, info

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
        s = self._static  # copied: a user may keep and change what a call returns
        return {"objects": list(s["objects"]), "compartments": list(s["compartments"]),
                "target": s["target"], "docks": s["docks"].copy(),
                "clamps": self.drawer.state.copy(), "steps": self._steps,
                "searched": self._nsearched}

    def render(self):
        """RGB frame (480, 640, 3) uint8 of the drawer with the query image inset."""
        if self.render_mode != "rgb_array" or self.drawer is None:
            return None
        if self._renderer is None:
            self._renderer = render.FigureRenderer(self.drawer.model,
                                                   camera=drawer.DRAWER_CAMERA, show_sites=False)
        return inset_image(self._renderer.frame(self.data), self._query[..., 0])

    def close(self):
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class ExploreEnv(gym.Env):
    """Explore one object held as in the dataset (the exploration scene) for ``steps`` steps.

    ``reward_fn(obs, info) -> float`` is an optional reward hook (information gain, say); the
    reward is 0 without it. ``info["object"]`` names the object, ``info["label"]`` indexes it
    in the split; with ``image=True``, ``info["image"]`` is its 64x64 image in the episode's
    pose.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": render.VIDEO_FPS}

    def __init__(self, object_set: str = "default", split: str = "all", obj: str | None = None,
                 seed: int | None = None, steps: int = routine.DEFAULT_STEPS, rotation: str = "z",
                 reward_fn: Callable[[dict, dict], float] | None = None, image: bool = False,
                 render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.objects = load_object_set(object_set)
        self.pool = self.objects.split(split)
        if obj is not None:
            self.pool[obj]  # noqa: B018 - a KeyError that lists the names
        scene.random_poses(np.random.default_rng(0), 0, rotation)  # checks ``rotation``
        self.obj_name, self.steps, self.rotation = obj, int(steps), rotation
        self.reward_fn, self.image, self.render_mode = reward_fn, image, render_mode
        slide = dict.fromkeys((s for s, _ in hand.SLIDES), hand.SLIDE_RANGE)
        self.observation_space = spaces.Dict({"touch": _touch_space(),
                                              "qpos": _qpos_space(slide)})
        self.model = scene.build_model(self.pool[obj or self.pool.names[0]])
        self.action_space = _action_space(self.model)
        self._low = self.action_space.low.astype(np.float64)
        self._high = self.action_space.high.astype(np.float64)
        self._qlow, self._qhigh = (self.observation_space["qpos"].low,
                                   self.observation_space["qpos"].high)
        self.data: mujoco.MjData | None = None
        self._renderer = None
        self._info_now: dict = {}
        self._seed = seed

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Pick the object (unless fixed) and a random pose; the hand at home at rest."""
        super().reset(seed=seed if seed is not None else self._seed)
        self._seed = None  # the constructor's seed seeds the first reset only
        label = (self.pool.names.index(self.obj_name) if self.obj_name is not None
                 else int(self.np_random.integers(len(self.pool))))
        obj = self.pool.objects[label]
        self.model = scene.build_model(obj)
        self._qpos = np.array([self.model.joint(j).qposadr[0] for j in hand.JOINT_NAMES
                               + tuple(s for s, _ in hand.SLIDES)])  # hand, then slides
        pose = scene.random_poses(self.np_random, 1, self.rotation)[0]
        self.data = scene.initial_state(self.model, pose)
        self._io = _HandIO(self.data, self._qpos, (self._low, self._high),
                           (self._qlow, self._qhigh))
        self._t = 0
        self._info_now = {"object": obj.name, "label": label, "pose": pose}
        if self.image:
            self._info_now["image"] = simulate_image(self.model, pose)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return self._obs(), self._info(0)

    def step(self, action):
        """Apply the 16 actuator targets for one control step (0.01 s)."""
        if self.data is None:
            raise RuntimeError("call reset() before step()")
        self._io.act(action)
        mujoco.mj_step(self.model, self.data)
        self._t += 1
        obs = self._obs()
        info = self._info(self._t)
        reward = float(self.reward_fn(obs, info)) if self.reward_fn is not None else 0.0
        return obs, reward, False, bool(self._t >= self.steps or info["unstable"]), info

    def _info(self, steps: int) -> dict:
        info = {**self._info_now, "steps": steps, "unstable": self._io.unstable()}
        info["pose"] = info["pose"].copy()  # arrays copied: the caller's to change
        if self.image:
            info["image"] = info["image"].copy()
        return info

    def _obs(self) -> dict:
        touch, qpos = self._io.hand()
        return {"touch": touch, "qpos": qpos}

    def render(self):
        """RGB frame (480, 640, 3) uint8 of the hand and the object."""
        if self.render_mode != "rgb_array" or self.data is None:
            return None
        if self._renderer is None:
            self._renderer = render.FigureRenderer(self.model, show_sites=False)
        return self._renderer.frame(self.data)

    def close(self):
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def simulate_image(model: mujoco.MjModel, pose: np.ndarray) -> np.ndarray:
    """The dataset's 64x64 grayscale image of the scene's object in ``pose`` (4,)."""
    with render.ObjectImager(model) as imager:
        return imager.image(pose)
