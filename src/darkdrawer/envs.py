"""Gymnasium environments: retrieval from the drawer, and free exploration of one object.

``darkdrawer/DrawerRetrieval-v0`` (DrawerRetrievalEnv, drawer/env.py) is the whole task: the
drawer with p objects, the query image of one of them, touch and proprioception only; ground
truth comes once, at the episode's end. ``darkdrawer/Explore-v0`` (ExploreEnv) is the
dataset's exploration scene, one object on its ball joint, for research on learned
exploration.

Keyword arguments choose the object set, the split, p and a seed (which seeds the first
reset; ``reset(seed=...)`` as usual otherwise). Both act by the 16 actuator targets (rad, m;
within their ctrlrange) at 0.01 s a step and observe the 19 touch forces (N) and ``qpos``
(sim/observe.py). Both are deterministic: the same seed gives the same episode. In
``gymnasium.make_vec(..., vectorization_mode="async")``, pass ``vector_kwargs={"context":
"forkserver"}`` (or "spawn") once this process has rendered (a DrawerRetrieval reset renders
its query image): workers forked after EGL hang.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from darkdrawer.drawer.env import SEARCH_HEIGHT, SEARCH_RADIUS, DrawerRetrievalEnv
from darkdrawer.objects import load_object_set
from darkdrawer.sim import hand, observe, render, routine, scene

__all__ = ["SEARCH_HEIGHT", "SEARCH_RADIUS", "DrawerRetrievalEnv", "ExploreEnv", "simulate_image"]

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
        self.observation_space = spaces.Dict({"touch": observe.touch_space(),
                                              "qpos": observe.qpos_space(slide)})
        self.model = scene.build_model(self.pool[obj or self.pool.names[0]])
        self.action_space = observe.action_space(self.model)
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
        self._qpos = observe.hand_qpos_index(self.model)
        pose = scene.random_poses(self.np_random, 1, self.rotation)[0]
        self.data = scene.initial_state(self.model, pose)
        self._io = observe.HandIO(self.data, self._qpos, (self._qlow, self._qhigh))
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
        obs, info = self._obs(), self._info(self._t)
        reward = float(self.reward_fn(obs, info)) if self.reward_fn is not None else 0.0
        return obs, reward, False, info["unstable"] or self._t >= self.steps, info

    def _info(self, steps: int) -> dict:
        info = {**self._info_now, "steps": steps, "unstable": self._io.unstable(),
                "pose": self._info_now["pose"].copy()}  # arrays copied: the caller's to change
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
    return render.thread_imager(model).image(pose)
