"""Exploration episodes on MuJoCo Warp: one world per episode, batched, on a GPU or on Warp's
CPU device; the same model, routine and controls as the C rollout (sim/simulate.py).

``pip install "darkdrawer[gpu]"`` brings mujoco-warp and warp-lang; without them, asking for
the backend fails with one line saying so. Contact solvers differ in detail between the two
engines: ``darkdrawer bench --backend warp`` measures how close the touch is.
"""

from __future__ import annotations

import functools
import os

import mujoco
import numpy as np

from darkdrawer.devices import check_device
from darkdrawer.objects import ObjectModel
from darkdrawer.sim import scene

BACKENDS = ("c", "warp")  # c: MuJoCo's C engine through mujoco.rollout (the default)
INSTALL = 'pip install "darkdrawer[gpu]"'
CPU_FLAGS_VARIABLE = "DARKDRAWER_WARP_CPU_FLAGS"  # replaces Warp's CPU compiler flags
# (-march=native by default): what the capped-kernel test run (scripts/capped-kernels.sh) sets
NCONMAX = 128  # contacts per world (the C engine's most over the default objects: 35)
NJMAX = 640  # constraint rows per world (the C engine's most: 152)
MAX_WORLDS = 2048  # worlds per launch: bounds the device memory of one launch
MAX_PARTS = 48  # object parts (geoms) in one launch: every world's broadphase checks them all
PARKED_M = 10.0  # m: how far above its body another world's object parts are moved
# Model fields set per world in a launch of several objects (MuJoCo Warp batches them): these
# inertias of the world's own object, and ``geom_pos``, which parks the other objects' parts.
OWN_INERTIA = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass",
               "body_invweight0", "dof_invweight0")


class BackendError(RuntimeError):
    """A backend or device that cannot run here."""


def check_backend(backend: str) -> None:
    """Raise ValueError unless ``backend`` is one of BACKENDS."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


@functools.cache
def _warp():
    """Warp alone, configured (0.6 s here): enough to ask it for a device."""
    try:
        import warp  # noqa: PLC0415 - optional dependency
    except ImportError:
        raise BackendError(f"the warp backend needs MuJoCo Warp: {INSTALL}") from None
    warp.config.log_level = warp.LOG_WARNING  # before Warp initialises: no banner and no line
    # per kernel module on stdout
    if CPU_FLAGS_VARIABLE in os.environ:  # e.g. "" (a generic x86-64) for another CPU's code
        warp.config.cpu_compiler_flags = os.environ[CPU_FLAGS_VARIABLE]
    return warp


@functools.cache
def _modules():
    warp = _warp()
    try:
        import mujoco_warp  # noqa: PLC0415 - its kernels' modules: 3 s more here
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
    wp = _warp()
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


def groupable(obj: ObjectModel) -> bool:
    """Whether ``obj`` computes inside a launch of several objects exactly as in its own model:
    not when its body frame is its inertial frame (a fast path of MuJoCo that is per model)."""
    model = scene.build_model(obj)
    return not model.body_sameframe[model.body(scene.OBJECT_BODY).id]


def fits(objects: list[ObjectModel], worlds: int) -> bool:
    """Whether ``worlds`` episodes of ``objects`` fit one launch of rollout_touch_objects."""
    return worlds <= MAX_WORLDS and (len(objects) == 1 or (
        sum(len(o.parts) for o in objects) <= MAX_PARTS and all(map(groupable, objects))))


def rollout_touch_objects(objects: list[ObjectModel], kinds: np.ndarray, poses: np.ndarray,
                          controls: np.ndarray, device: str = "auto"
                          ) -> tuple[np.ndarray, np.ndarray]:
    """rollout_touch for episodes of several objects in one launch: episode b explores
    ``objects[kinds[b]]`` in ``poses[b]``. One model holds every object's parts; each world
    has its own object's inertias and parks the other objects' parts PARKED_M above, out of
    reach, so that it computes what the object's own model computes (tested bit for bit)."""
    if len(objects) == 1:
        return rollout_touch(scene.build_model(objects[0]), poses, controls, device)
    if not fits(objects, len(poses)):
        raise ValueError(f"{len(poses)} episodes of {len(objects)} objects do not fit one "
                         f"launch (at most {MAX_WORLDS} worlds, {MAX_PARTS} parts, none whose "
                         "body frame is its inertial frame)")
    union = ObjectModel(name="+".join(o.name for o in objects), split="train",
                        parts=tuple(p for o in objects for p in o.parts), family="union")
    model = scene.build_spec(union).compile()
    own = [scene.build_model(o) for o in objects]
    geoms = np.flatnonzero(model.geom_bodyid == model.body(scene.OBJECT_BODY).id)
    bounds = np.cumsum([0] + [len(o.parts) for o in objects])
    per_world = {name: np.stack([getattr(own[k], name) for k in kinds])
                 for name in OWN_INERTIA}
    parked = np.repeat(model.geom_pos[None], len(kinds), axis=0)
    for w, k in enumerate(kinds):
        others = np.setdiff1d(geoms, geoms[bounds[k]:bounds[k + 1]])
        parked[w, others, 2] += PARKED_M
    per_world["geom_pos"] = parked
    return _rollout(model, poses, controls, device, per_world)


def _rollout(model: mujoco.MjModel, poses: np.ndarray, controls: np.ndarray,
             device: str, per_world: dict[str, np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """rollout_touch for one launch of len(poses) worlds; ``per_world`` sets model fields
    (OWN_INERTIA, geom_pos) world by world, each (nworld, ...)."""
    wp, mjw, kernels = _modules()
    poses = np.asarray(poses, np.float64)
    nworld, steps = len(poses), len(controls)
    start = scene.initial_state(model, np.array([1.0, 0.0, 0.0, 0.0]))
    adr = model.jnt_qposadr[model.joint(scene.OBJECT_JOINT).id]
    qpos = np.tile(start.qpos, (nworld, 1))
    qpos[:, adr:adr + 4] = poses  # only the pose differs between episodes' start states
    with wp.ScopedDevice(warp_device(device)):
        m = mjw.put_model(model, batch_sizes={k: nworld for k in per_world or {}})
        for name, values in (per_world or {}).items():
            field = getattr(m, name)
            like = field.numpy()
            field.assign(values.reshape(like.shape).astype(like.dtype))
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
