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
from darkdrawer.drawer.episodes import FreeExplorer, draw_placement
from darkdrawer.drawer.scene import DRAWER_CAMERA
from darkdrawer.objects import load_object_set
from darkdrawer.sim import hand, observe, primitives, render, routine
from darkdrawer.sim import scene as scene_lib

__all__ = ["ACTIONS", "SCENES", "SEARCH_HEIGHT", "SEARCH_RADIUS", "DrawerRetrievalEnv",
           "ExploreEnv", "simulate_image"]

SCENES = ("clamped", "free")  # the dataset's scene (on its ball joint), or lying free in the drawer
ACTIONS = ("targets", "primitives")  # 16 actuator targets a step, or one grid primitive


class ExploreEnv(gym.Env):
    """Explore one object for ``steps`` control steps, held as in the dataset (``scene``
    "clamped") or lying free as it fell in a compartment of the drawer ("free").

    ``actions`` "targets": each step applies the 16 actuator targets for 0.01 s and observes
    the touch (19,) and ``qpos`` (25,). "primitives": each step is one grid primitive
    (sim/primitives.py: MultiDiscrete kind, dx, dy, dz), ``primitive_steps`` control steps
    about the routine's start, and observes its touch (primitive_steps, 19) N; the free scene offers
    primitives only, its hand docked where the felt aim docks for the routine. ``run(primitive)``
    moves through any Primitive (of any length) and returns its touch.

    ``reward_fn(obs, info) -> float`` is an optional reward hook (information gain, say); the
    reward is 0 without it. ``info["object"]`` names the object, ``info["label"]`` indexes it
    in the split; with ``image=True``, ``info["image"]`` is its 64x64 image in the episode's
    pose.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": render.VIDEO_FPS}

    def __init__(self, object_set: str = "default", split: str = "all", obj: str | None = None,
                 seed: int | None = None, steps: int = routine.DEFAULT_STEPS, rotation: str = "z",
                 reward_fn: Callable[[dict, dict], float] | None = None, image: bool = False,
                 render_mode: str | None = None, scene: str = "clamped",
                 actions: str = "targets", primitive_steps: int = primitives.PRIMITIVE_STEPS):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        for name, value, allowed in (("scene", scene, SCENES), ("actions", actions, ACTIONS)):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")
        if (scene, actions) == ("free", "targets"):
            raise ValueError("the free scene acts by primitives (actions='primitives'); for "
                             "actuator targets in the drawer, use DrawerRetrieval-v0")
        self.objects = load_object_set(object_set)
        self.pool = self.objects.split(split)
        if obj is not None:
            self.pool[obj]  # noqa: B018 - a KeyError that lists the names
        scene_lib.random_poses(np.random.default_rng(0), 0, rotation)  # checks ``rotation``
        self.obj_name, self.steps, self.rotation = obj, int(steps), rotation
        self.reward_fn, self.image, self.render_mode = reward_fn, image, render_mode
        if primitive_steps < 1:
            raise ValueError(f"primitive_steps must be >= 1, got {primitive_steps}")
        self.scene, self.actions, self.primitive_steps = scene, actions, int(primitive_steps)
        if actions == "targets":
            slide = dict.fromkeys((s for s, _ in hand.SLIDES), hand.SLIDE_RANGE)
            self.observation_space = spaces.Dict({"touch": observe.touch_space(),
                                                  "qpos": observe.qpos_space(slide)})
            self._qlow, self._qhigh = (self.observation_space["qpos"].low,
                                       self.observation_space["qpos"].high)
        else:
            self.observation_space = spaces.Dict({"touch": spaces.Box(
                0.0, np.inf, (self.primitive_steps, len(hand.TOUCH_SENSORS)), np.float32)})
        self.model = scene_lib.build_model(self.pool[obj or self.pool.names[0]])
        self.action_space = (observe.action_space(self.model) if actions == "targets"
                             else spaces.MultiDiscrete(primitives.GRID_SHAPE))
        self.data: mujoco.MjData | None = None
        self._renderer = None
        self._info_now: dict = {}
        self._seed = seed

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Pick the object (``options["object"]``, else the constructor's, else at random) and
        a random pose (free: a drop pose and offset, then the hand docked); the hand at rest."""
        super().reset(seed=seed if seed is not None else self._seed)
        self._seed = None  # the constructor's seed seeds the first reset only
        name = (options or {}).get("object", self.obj_name)
        if name is not None:
            self.pool[name]  # noqa: B018 - a KeyError that lists the names
        label = (self.pool.names.index(name) if name is not None
                 else int(self.np_random.integers(len(self.pool))))
        obj = self.pool.objects[label]
        if self.scene == "free":
            self._free = FreeExplorer(obj, *draw_placement(self.np_random, self.rotation))
            self.model, self.data, pose = self._free.model, self._free.data, self._free.pose
        else:
            self.model = scene_lib.build_model(obj)
            pose = scene_lib.random_poses(self.np_random, 1, self.rotation)[0]
            self.data = scene_lib.initial_state(self.model, pose)
            self._io = observe.HandIO(self.data, observe.hand_qpos_index(self.model),
                                      (self._qlow, self._qhigh) if self.actions == "targets"
                                      else (-np.inf, np.inf))
            self._last = None  # the last primitive's targets (16,)
        self._t = 0
        self._info_now = {"object": obj.name, "label": label, "pose": pose}
        if self.image:
            self._info_now["image"] = simulate_image(scene_lib.build_model(obj), pose)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        obs = (self._obs() if self.actions == "targets"
               else {"touch": np.zeros(self.observation_space["touch"].shape, np.float32)})
        return obs, self._info(0)

    def step(self, action):
        """Actions "targets": apply the 16 actuator targets for one control step (0.01 s).
        "primitives": move through the grid primitive ``action`` (4,)."""
        if self.data is None:
            raise RuntimeError("call reset() before step()")
        if self.actions == "primitives":
            obs = {"touch": self.run(primitives.from_grid(action, self.primitive_steps))}
            info = self._info(self._t)
            over = self._t + self.primitive_steps > self.steps  # no room for another
        else:
            self._io.act(action)
            mujoco.mj_step(self.model, self.data)
            self._t += 1
            obs, info = self._obs(), self._info(self._t)
            over = self._t >= self.steps
        reward = float(self.reward_fn(obs, info)) if self.reward_fn is not None else 0.0
        return obs, reward, False, info["unstable"] or over, info

    def run(self, primitive: primitives.Primitive, frames: list | None = None) -> np.ndarray:
        """Move through ``primitive`` (actions "primitives"): its touch (steps, 19) float32 N;
        with ``frames``, a rendered frame appended to it at the video's rate."""
        if self.actions != "primitives":
            raise RuntimeError("run() moves through primitives: make the env with "
                               "actions='primitives'")
        if self.data is None:
            raise RuntimeError("call reset() before run()")
        done, self._t = self._t, self._t + primitive.steps
        each = round(1 / (render.VIDEO_FPS * self.model.opt.timestep))  # steps a frame
        film = None if frames is None else (lambda: frames.append(self.render()))
        if self.scene == "free":
            return self._free.run(primitive, each, film, done)
        ctrl = primitives.controls([primitive], self._last)
        self._last = primitive.target()
        touch = np.empty((len(ctrl), len(hand.TOUCH_SENSORS)), np.float32)
        for t, c in enumerate(ctrl):
            self._io.act(c)
            mujoco.mj_step(self.model, self.data)
            touch[t] = self._io.touch
            if film is not None and (done + t + 1) % each == 0:
                film()
        return touch

    def _info(self, steps: int) -> dict:
        unstable = (self._free.unstable() if self.scene == "free" else self._io.unstable())
        info = {**self._info_now, "steps": steps, "unstable": unstable,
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
            camera = DRAWER_CAMERA if self.scene == "free" else scene_lib.SCENE_CAMERA
            self._renderer = render.FigureRenderer(self.model, camera=camera, show_sites=False)
        return self._renderer.frame(self.data)

    def close(self):
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def simulate_image(model: mujoco.MjModel, pose: np.ndarray) -> np.ndarray:
    """The dataset's 64x64 grayscale image of the scene's object in ``pose`` (4,)."""
    return render.thread_imager(model).image(pose)
