"""Exploration episodes: batched physics through ``mujoco.rollout``, and a plain reference loop."""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from darkdrawer.objects import ObjectModel
from darkdrawer.processes import cores
from darkdrawer.sim import routine, scene
from darkdrawer.sim.render import thread_imager

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class Episodes:
    """A batch of exploration episodes of one object."""

    touch: np.ndarray  # (B, T, 19) float32, N
    image: np.ndarray  # (B, 64, 64) uint8
    pose: np.ndarray  # (B, 4) quaternion (w, x, y, z)


def initial_states(model: mujoco.MjModel, poses: np.ndarray) -> np.ndarray:
    """Full physics states at the start of episodes in ``poses`` (B, 4): (B, nstate)."""
    data = scene.initial_state(model, np.array([1.0, 0.0, 0.0, 0.0]))
    pose_qpos = data.joint(scene.OBJECT_JOINT).qpos  # a view into data.qpos
    states = np.empty((len(poses), mujoco.mj_stateSize(model, STATE_SPEC)))
    for state, pose in zip(states, poses, strict=True):
        pose_qpos[:] = pose  # only the pose differs between episodes' start states
        mujoco.mj_getState(model, data, state, STATE_SPEC)
    return states


class Rollouts:
    """mujoco.rollout's thread pool, its MjData and the tiled controls kept across batches, so
    that a run of batches pays for them once; batches run one after another in a thread of
    their own, so that the caller prepares the next while one runs (``submit``); ``with`` or
    close() stops the threads."""

    def __init__(self, nthread: int | None = None, timer=nullcontext):
        self.nthread = max(1, nthread or cores())
        self._timer = timer  # a context manager factory around each batch's physics
        self._pool = rollout.Rollout(nthread=self.nthread)
        self._runner = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rollout")
        self._model, self._datas = None, []
        self._controls, self._tiled = None, np.zeros((0, 0, 0))

    def submit(self, model: mujoco.MjModel, poses: np.ndarray,
               controls: np.ndarray) -> Future:
        """Start open-loop episodes: poses (B, 4), controls (T, nu); the Future gives states
        (B, T, nstate) and touch (B, T, 19) float64, both new arrays (``controls`` must not
        change between calls; the batches run in the order submitted)."""
        count, steps = len(poses), len(controls)
        if controls.ndim != 2 or controls.shape[1] != model.nu:
            raise ValueError(f"controls must be (T, {model.nu}), got {controls.shape}")
        if model is not self._model:  # a running batch keeps its own list
            self._model = model
            self._datas = [mujoco.MjData(model) for _ in range(self.nthread)]
        if controls is not self._controls or len(self._tiled) < count:
            self._controls = controls
            self._tiled = np.ascontiguousarray(np.broadcast_to(
                controls, (max(count, len(self._tiled)), *controls.shape)), np.float64)
        states = initial_states(model, poses)
        state = np.empty((count, steps, states.shape[1]))
        sensordata = np.empty((count, steps, model.nsensordata))
        datas, tiled = self._datas, self._tiled[:count]

        def run() -> tuple[np.ndarray, np.ndarray]:
            with self._timer():
                if count:  # every shape and type is right by construction: no checks, no copies
                    self._pool.rollout([model] * count, datas, states, tiled, nstep=steps,
                                       skip_checks=True, state=state, sensordata=sensordata)
            return state, sensordata
        return self._runner.submit(run)

    def run(self, model: mujoco.MjModel, poses: np.ndarray,
            controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``submit``'s episodes, waited for: states (B, T, nstate), touch (B, T, 19)."""
        return self.submit(model, poses, controls).result()

    def close(self) -> None:
        """Stop the threads (after the batches submitted)."""
        self._runner.shutdown()
        self._pool.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def rollout_episodes(model: mujoco.MjModel, poses: np.ndarray, controls: np.ndarray,
                     nthread: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop episodes in C++ threads: poses (B, 4) -> states (B, T, nstate), touch (B, T, 19).
    """
    with Rollouts(min(nthread or cores(), max(1, len(poses)))) as pool:
        return pool.run(model, poses, controls)


def touch_rollout(model: mujoco.MjModel, poses: np.ndarray, controls: np.ndarray,
                  nthread: int | None = None) -> np.ndarray:
    """Touch forces of open-loop episodes run in C++ threads: poses (B, 4) -> (B, T, 19) N."""
    return rollout_episodes(model, poses, controls, nthread)[1].astype(np.float32)


def touch_loop(model: mujoco.MjModel, poses: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Reference: the same episodes stepped one by one from Python: (B, T, 19) N."""
    out = np.empty((len(poses), len(controls), model.nsensordata), np.float32)
    for b, pose in enumerate(poses):
        data = scene.initial_state(model, pose)
        for t, ctrl in enumerate(controls):
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data)
            out[b, t] = data.sensordata
    return out


def object_images(model: mujoco.MjModel, poses: np.ndarray) -> np.ndarray:
    """Grayscale images of the object alone in each pose (B, 4): (B, 64, 64) uint8 (this
    thread's imager: render.thread_imager)."""
    return thread_imager(model).images(poses)


def run_episodes(obj: ObjectModel, poses: np.ndarray, steps: int = routine.DEFAULT_STEPS,
                 nthread: int | None = None,
                 cfg: scene.SceneConfig = scene.SceneConfig(),
                 explore: str = routine.ROUTINE_NAME) -> Episodes:
    """Explore ``obj`` once per pose (B, 4) with the routine named ``explore``: touch, image
    and pose per episode."""
    model = scene.build_model(obj, cfg)
    touch = touch_rollout(model, poses, routine.controls(steps, routine.named(explore)),
                          nthread)
    return Episodes(touch=touch, image=object_images(model, poses), pose=np.asarray(poses))
