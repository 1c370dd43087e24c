"""Exploration episodes on MuJoCo Warp: one world per episode, batched, on a GPU or on Warp's
CPU device; the same model, routine and controls as the C rollout (sim/simulate.py).

``pip install "darkdrawer[gpu]"`` brings mujoco-warp and warp-lang; without them, asking for
the backend fails with one line saying so. Contact solvers differ in detail between the two
engines: ``darkdrawer bench --backend warp`` measures how close the touch is.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from darkdrawer.devices import check_device
from darkdrawer.sim import scene

BACKENDS = ("c", "warp")  # c: MuJoCo's C engine through mujoco.rollout (the default)
INSTALL = 'pip install "darkdrawer[gpu]"'
NCONMAX = 128  # contacts per world (the C engine's most over the default objects: 35)
NJMAX = 640  # constraint rows per world (the C engine's most: 152)
MAX_WORLDS = 2048  # worlds per launch: bounds the device memory of one launch


class BackendError(RuntimeError):
    """A backend or device that cannot run here."""


def check_backend(backend: str) -> None:
    """Raise ValueError unless ``backend`` is one of BACKENDS."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


@functools.cache
def _modules():
    try:
        import warp  # noqa: PLC0415 - optional dependency

        warp.config.log_level = warp.LOG_WARNING  # before mujoco_warp initialises Warp: no
        # banner and no line per kernel module on stdout
        import mujoco_warp  # noqa: PLC0415
    except ImportError:
        raise BackendError(f"the warp backend needs MuJoCo Warp: {INSTALL}") from None
    from darkdrawer.sim import _warp_kernels  # noqa: PLC0415 - needs warp

    return warp, mujoco_warp, _warp_kernels


def require_warp() -> None:
    """Raise BackendError (with the line that installs it) unless MuJoCo Warp imports."""
    _modules()


def warp_device(device: str = "auto") -> str:
    """The Warp device for ``device`` ("auto": cuda when Warp sees a GPU, else cpu)."""
    check_device(device)
    wp = _modules()[0]
    if device == "cuda" and not wp.is_cuda_available():
        raise BackendError("device cuda asked for, but Warp sees no CUDA device here")
    return "cuda" if device == "cuda" or (device == "auto" and wp.is_cuda_available()) else "cpu"


def rollout_touch(model: mujoco.MjModel, poses: np.ndarray, controls: np.ndarray,
                  device: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Open-loop episodes, one Warp world each (at most MAX_WORLDS a launch): poses (B, 4),
    controls (T, nu) -> touch (B, T, 19) float32 N and whether each stayed finite (B,) bool."""
    if not len(poses):
        return np.zeros((0, len(controls), model.nsensordata), np.float32), np.zeros(0, bool)
    parts = [_rollout(model, poses[i:i + MAX_WORLDS], controls, device)
             for i in range(0, len(poses), MAX_WORLDS)]
    return (np.concatenate([t for t, _ in parts]), np.concatenate([ok for _, ok in parts]))


def _rollout(model: mujoco.MjModel, poses: np.ndarray, controls: np.ndarray,
             device: str) -> tuple[np.ndarray, np.ndarray]:
    """rollout_touch for one launch of len(poses) worlds."""
    wp, mjw, kernels = _modules()
    poses = np.asarray(poses, np.float64)
    nworld, steps = len(poses), len(controls)
    start = scene.initial_state(model, np.array([1.0, 0.0, 0.0, 0.0]))
    adr = model.jnt_qposadr[model.joint(scene.OBJECT_JOINT).id]
    qpos = np.tile(start.qpos, (nworld, 1))
    qpos[:, adr:adr + 4] = poses  # only the pose differs between episodes' start states
    with wp.ScopedDevice(warp_device(device)):
        m = mjw.put_model(model)
        m.opt.deterministic = int(mjw.DeterminismType.ALL)
        m.opt.warn_overflow = int(mjw.OverflowType.ALL & ~mjw.OverflowType.ITERATIONS
                                  & ~mjw.OverflowType.LS_ITERATIONS)  # as the C engine: silent
        d = mjw.put_data(model, start, nworld=nworld, nconmax=NCONMAX, njmax=NJMAX)
        wp.copy(d.qpos, wp.array(qpos, dtype=float))
        ctrl = wp.array(np.asarray(controls, np.float32), dtype=float)
        touch = wp.zeros((nworld, steps, model.nsensordata), dtype=float)
        overflow = wp.zeros(nworld, dtype=int)
        for k in range(steps):
            wp.launch(kernels.set_ctrl, dim=(nworld, model.nu), inputs=[ctrl, k, d.ctrl])
            mjw.step(m, d)
            wp.launch(kernels.record, dim=(nworld, model.nsensordata),
                      inputs=[d.sensordata, k, touch])
            wp.launch(kernels.gather_overflow, dim=nworld, inputs=[d.overflow, overflow])
        out = touch.numpy()
        bits = int(np.bitwise_or.reduce(overflow.numpy()))
        final = d.qpos.numpy()
    serious = bits & ~int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)
    if serious:
        raise BackendError(f"MuJoCo Warp overflowed its buffers ({mjw.OverflowType(serious)!r}); "
                           f"raise NCONMAX ({NCONMAX}) or NJMAX ({NJMAX}) in "
                           "darkdrawer.sim.warp_backend")
    ok = np.isfinite(out).all(axis=(1, 2)) & np.isfinite(final).all(axis=1)
    return out.astype(np.float32), ok
