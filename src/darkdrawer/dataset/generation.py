"""Dataset generation: parallel, resumable, deterministic, on this machine or a Ray cluster.

Episode ``i`` is object ``i // E``'s episode ``i % E``; its pose comes from a seed derived from
(seed, object, episode, attempt) alone, so the arrays do not depend on the number of workers,
the executor or interruptions. Units are chunk-aligned: whoever simulates a unit writes its
chunks and nothing else, then the driver alone records its checksums and marks it done; after
a crash, rerunning the same command redoes only unfinished units. Executors: ``local`` (this
machine: mujoco.rollout's threads, a writer thread rendering beside them) or ``ray`` (one task
per unit on a Ray cluster, each writing its own chunks). Backends: MuJoCo's C engine, or
MuJoCo Warp (sim/warp_backend.py).
"""

from __future__ import annotations

import json
import queue
import threading
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
import zarr
from zarr.codecs import BloscCodec

import darkdrawer
from darkdrawer import cluster, processes
from darkdrawer.dataset import integrity, location
from darkdrawer.dataset.location import StoreError
from darkdrawer.dataset.store import ARRAYS, SCHEMA, SCHEMA_VERSION
from darkdrawer.drawer.episodes import draw_placement, free_episode
from darkdrawer.objects import ObjectSet, check_folder_options, load_object_set
from darkdrawer.options import LOCAL, RunOptions
from darkdrawer.progress import progress
from darkdrawer.sim import hand, routine, scene, simulate, warp_backend
from darkdrawer.sim.render import IMAGE_SIZE, ObjectImager

FORCE_LIMIT = 1000.0  # N: a touch force beyond this is a simulation blow-up, not contact
MAX_ATTEMPTS = 8  # simulations of one episode before generation gives up
SCENES = ("fixed", "drawer-free")  # the paper's exploration scene; the free drawer's


@dataclass(frozen=True)
class GenerateConfig:
    """What a dataset is: together with the package version it fixes every stored byte."""

    object_set: str = "default"
    episodes_per_object: int = 500
    steps: int = routine.DEFAULT_STEPS
    seed: int = 0
    rotation: str = "z"  # "z" (the paper) or "full"
    unit_size: int = 50  # episodes per unit of work and per chunk
    max_force: float = FORCE_LIMIT  # N
    decompose: str = "auto"  # how a folder set's meshes become convex parts (auto|coacd|none)
    scene: str = "fixed"  # one of SCENES: "fixed" (the paper's) or "drawer-free"
    backend: str = "c"  # the physics: "c" (mujoco.rollout) or "warp" (MuJoCo Warp, batched)

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.episodes_per_object < 1:
            raise ValueError(f"episodes_per_object must be >= 1, got {self.episodes_per_object}")
        if self.steps < len(routine.ROUTINE):
            raise ValueError(f"steps must be >= {len(routine.ROUTINE)}, got {self.steps}")
        if self.rotation not in ("z", "full"):
            raise ValueError(f"rotation must be 'z' or 'full', got {self.rotation!r}")
        if self.unit_size < 1:
            raise ValueError(f"unit_size must be >= 1, got {self.unit_size}")
        if not self.max_force > 0:
            raise ValueError(f"max_force must be > 0, got {self.max_force}")
        check_folder_options(decompose=self.decompose)
        if self.scene not in SCENES:
            raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {self.scene!r}")
        warp_backend.check_backend(self.backend)
        if self.backend == "warp" and self.scene != "fixed":
            raise ValueError("the warp backend simulates the fixed scene only (the free "
                             "drawer's agent steps in Python)")


def episode_seed(seed: int, obj: int, episode: int, attempt: int = 0) -> int:
    """The seed of one episode's pose, derived from its coordinates alone: a uint64."""
    sequence = np.random.SeedSequence([seed, obj, episode, attempt])
    return int(sequence.generate_state(1, np.uint64)[0])


def episode_problems(touch: np.ndarray, state: np.ndarray, timestep: float,
                     max_force: float = FORCE_LIMIT) -> list[str]:
    """Why each episode is unusable ('' if fine): touch (B, T, 19), states (B, T, nstate)."""
    problems = []
    for b in range(len(touch)):
        if not (np.isfinite(touch[b]).all() and np.isfinite(state[b]).all()):
            problems.append("non-finite values")
        elif touch[b].max(initial=0.0) > max_force:
            problems.append(f"touch force {touch[b].max():.0f} N beyond {max_force:.0f} N")
        elif not np.allclose(np.diff(state[b, :, 0]), timestep, rtol=1e-6, atol=1e-9):
            problems.append("MuJoCo reset the simulation (instability warning)")
        else:
            problems.append("")
    return problems


def _store_attrs(cfg: GenerateConfig, objects: ObjectSet) -> dict:
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "package_version": darkdrawer.__version__,
        "mujoco_version": mujoco.__version__,
        "config": asdict(cfg),
        "object_set": {
            "name": objects.name,
            "names": objects.names,
            "splits": [o.split for o in objects.objects],
            "families": [o.family for o in objects.objects],
            "content_hash": objects.content_hash(),
        },
        "sensor_names": list(hand.TOUCH_SENSORS),
        "hand_hash": hand.hand_hash(),
        "hand_version": hand.HAND_VERSION,
        "routine": {"name": routine.ROUTINE_NAME, "version": routine.ROUTINE_VERSION,
                    "phases": routine.phase_bounds(cfg.steps)},
        "timestep_s": scene.TIMESTEP,
        "scene": cfg.scene,
        "backend": cfg.backend,
        "complete": False,
    }


def _identity(attrs: dict) -> dict:
    """The parts of the attributes that must match for a store to be resumed."""
    keys = ("schema_version", "package_version", "config", "object_set", "hand_hash", "routine")
    return json.loads(json.dumps({k: attrs.get(k) for k in keys}))


def _create(where, cfg: GenerateConfig, objects: ObjectSet) -> zarr.Group:
    n = len(objects.objects) * cfg.episodes_per_object
    units = -(-n // cfg.unit_size)
    root = zarr.open_group(location.zarr_path(where), mode="w", zarr_format=3)
    blosc = (BloscCodec(cname="zstd", clevel=3, shuffle="bitshuffle"),)
    c, sensors, size = cfg.unit_size, len(hand.TOUCH_SENSORS), IMAGE_SIZE
    specs = {
        "touch": ((n, cfg.steps, sensors), "float32", (c, cfg.steps, sensors)),
        "image": ((n, size, size), "uint8", (c, size, size)),
        "object": ((n,), "int32", (c,)),
        "pose": ((n, 4), "float64", (c, 4)),
        "seed": ((n,), "uint64", (c,)),
        "attempts": ((n,), "uint8", (c,)),
    }
    for name, (shape, dtype, chunks) in specs.items():
        root.create_array(name, shape=shape, dtype=dtype, chunks=chunks, compressors=blosc,
                          fill_value=0)
    root.create_array("done", shape=(units,), dtype="bool", chunks=(1,), fill_value=False)
    integrity.create(root, units, ARRAYS)
    root.attrs.update(_store_attrs(cfg, objects))
    return root


def _reopen_damaged(path, root: zarr.Group, cfg: GenerateConfig,
                    objects: ObjectSet) -> zarr.Group:
    """A complete store with its damaged units (chunk checksums failing) marked not done."""
    if _identity(dict(root.attrs)) != _identity(_store_attrs(cfg, objects)):
        raise StoreError(f"{path}: --repair needs the store's own config "
                         f"({root.attrs.get('config')})")
    problems, note = integrity.verify(root)
    if note is not None:
        raise StoreError(f"{path}: {note}; there is nothing to repair against")
    for unit in sorted({u for u, _ in problems}):
        root["done"][unit] = False
    root.attrs["complete"] = False
    return root


def _open_for_writing(path, cfg: GenerateConfig, objects: ObjectSet, overwrite: bool,
                      repair: bool = False) -> zarr.Group:
    if not location.exists(path):
        return _create(path, cfg, objects)
    try:
        root = zarr.open_group(location.zarr_path(path), mode="r+")
        attrs = dict(root.attrs)
    except Exception as err:  # noqa: BLE001 - any unreadable store: report, never guess
        if overwrite:
            return _create(path, cfg, objects)
        raise StoreError(f"{path}: exists but is not a readable store ({err}); "
                         "pass --overwrite to replace it") from err
    if overwrite:
        return _create(path, cfg, objects)
    if attrs.get("complete") and repair:
        return _reopen_damaged(path, root, cfg, objects)
    if attrs.get("complete"):
        raise StoreError(f"{path}: a complete dataset is already there; pass --overwrite to "
                         "replace it")
    if _identity(attrs) != _identity(_store_attrs(cfg, objects)):
        raise StoreError(f"{path}: an unfinished dataset with another config is there "
                         f"({attrs.get('config')}); pass --overwrite to replace it")
    if integrity.CHECKSUM not in root:
        raise StoreError(f"{path}: an unfinished store of an older darkdrawer, without chunk "
                         "checksums; pass --overwrite to replace it")
    return root


def _simulate_episodes(keys: list[tuple[int, int]], cfg: GenerateConfig,
                       batch) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Simulate episodes given as (object, episode), re-simulating unstable ones with derived
    seeds: touch (k, T, 19), poses (k, 4), seeds (k,), attempts (k,).

    ``batch(objects, seeds)`` simulates the episodes of those seeds, each of its object (k,):
    touch (k, T, 19), the poses (k, 4) to store and whether each is usable (k,).
    """
    count = len(keys)
    attempts = np.zeros(count, np.uint8)
    seeds = np.zeros(count, np.uint64)
    poses = np.zeros((count, 4))
    touch = np.zeros((count, cfg.steps, len(hand.TOUCH_SENSORS)), np.float32)
    owner = np.array([obj for obj, _ in keys], np.int64)
    todo = np.arange(count)
    while len(todo):
        if attempts[todo].max() >= MAX_ATTEMPTS:
            raise StoreError(f"episodes {[keys[i] for i in todo]} (object, episode) stayed "
                             f"unstable after {MAX_ATTEMPTS} attempts")
        for i in todo:
            seeds[i] = episode_seed(cfg.seed, *keys[i], int(attempts[i]))
        sensor, pose, ok = batch(owner[todo], seeds[todo])
        touch[todo[ok]], poses[todo] = sensor[ok], pose
        attempts[todo] += 1
        todo = todo[~ok]
    return touch, poses, seeds, attempts


class _PerObject:
    """A simulator on MuJoCo's C engine, one object at a time: the paper scene in ``nthread``
    rollout threads, the free drawer's scene in ``pool``'s processes."""

    def __init__(self, cfg: GenerateConfig, objects: dict, nthread: int, pool):
        self.cfg, self.objects, self.nthread, self.pool = cfg, objects, nthread, pool

    def __call__(self, obj_index: int, episodes: range):
        cfg, obj = self.cfg, self.objects[obj_index]
        batch = (_fixed_batch(scene.build_model(obj), routine.controls(cfg.steps), cfg,
                              self.nthread) if cfg.scene == "fixed"
                 else _free_batch(obj, cfg, self.pool))
        return _simulate_episodes([(obj_index, e) for e in episodes], cfg,
                                  lambda _, seeds: batch(seeds))


def _poses(seeds: np.ndarray, rotation: str) -> np.ndarray:
    """Each episode's start pose from its seed: (k, 4)."""
    return np.stack([scene.random_poses(np.random.default_rng(s), 1, rotation)[0]
                     for s in seeds])


def _fixed_batch(model, controls, cfg: GenerateConfig, nthread: int):
    """The paper scene's episodes of ``model`` for given seeds, in mujoco.rollout's threads."""
    def batch(seeds: np.ndarray):
        poses = _poses(seeds, cfg.rotation)
        state, sensor = simulate.rollout_episodes(model, poses, controls, nthread)
        problems = episode_problems(sensor, state, model.opt.timestep, cfg.max_force)
        return sensor, poses, np.array([p == "" for p in problems], bool)
    return batch


def _free_batch(obj, cfg: GenerateConfig, pool):
    """The drawer-free scene's episodes of ``obj`` for given seeds, in ``pool``'s processes;
    the poses are those at the routine's start."""
    def batch(seeds: np.ndarray):
        tasks = [(obj, *draw_placement(np.random.default_rng(s), cfg.rotation), cfg.steps)
                 for s in seeds]
        touch, poses, stable = zip(*pool.map(_free_task, tasks), strict=True)
        touch = np.stack(touch)
        ok = np.array(stable) & (touch.max(axis=(1, 2), initial=0.0) <= cfg.max_force)
        return touch, np.stack(poses), ok
    return batch


def _free_task(task):
    return free_episode(*task)


class _Imagers:
    """One ObjectImager at a time, rebuilt when the model changes (EGL contexts are per thread)."""

    def __init__(self):
        self.imager, self.model = None, None

    def images(self, model, poses: np.ndarray) -> np.ndarray:
        """Object images of ``model`` in ``poses`` (k, 4): (k, 64, 64) uint8."""
        if model is not self.model:
            self.close()
            self.imager, self.model = ObjectImager(model), model
        return np.stack([self.imager.image(p) for p in poses])

    def close(self) -> None:
        if self.imager is not None:
            self.imager.close()
        self.imager, self.model = None, None


def _unit_span(unit: int, cfg: GenerateConfig, n: int) -> tuple[int, int]:
    """The episodes [start, stop) of ``unit``."""
    return unit * cfg.unit_size, min((unit + 1) * cfg.unit_size, n)


def _unit_objects(unit: int, cfg: GenerateConfig, n: int) -> range:
    """The object indices with episodes in ``unit``."""
    start, stop = _unit_span(unit, cfg, n)
    e = cfg.episodes_per_object
    return range(start // e, (stop - 1) // e + 1)


class _WarpGroups:
    """A simulator for the warp backend: an object's first request simulates every episode
    that ``units`` hold of it and of the objects after it, as many as fit one launch
    (warp_backend.fits), one world each; later requests are served from that (results do not
    depend on the batch: each world is its own)."""

    def __init__(self, cfg: GenerateConfig, units: np.ndarray, n: int, objects: dict,
                 device: str):
        e = cfg.episodes_per_object
        self.pending: dict[int, list[int]] = {}
        for unit in units:
            start, stop = _unit_span(int(unit), cfg, n)
            for i in range(start, stop):
                self.pending.setdefault(i // e, []).append(i % e)
        self.cfg, self.objects, self.device = cfg, objects, device
        self.cached: dict[int, tuple] = {}

    def _group(self, first: int) -> list[int]:
        """``first`` and the pending objects after it that fit one launch with it."""
        order = sorted(k for k in self.pending if k >= first)
        group = [order[0]]
        for k in order[1:]:
            if not warp_backend.fits([self.objects[g] for g in (*group, k)],
                                     sum(len(self.pending[g]) for g in (*group, k))):
                break
            group.append(k)
        return group

    def __call__(self, obj_index: int, episodes: range):
        cfg = self.cfg
        if obj_index not in self.cached:
            group = self._group(obj_index)
            keys = [(k, ep) for k in group for ep in self.pending[k]]
            controls = routine.controls(cfg.steps)

            def batch(owners: np.ndarray, seeds: np.ndarray):
                poses = _poses(seeds, cfg.rotation)
                kinds = np.searchsorted(group, owners)
                sensor, ok = warp_backend.rollout_touch_objects(
                    [self.objects[k] for k in group], kinds, poses, controls, self.device)
                return sensor, poses, ok & (sensor.max(axis=(1, 2), initial=0.0)
                                            <= cfg.max_force)

            arrays = _simulate_episodes(keys, cfg, batch)
            owner = np.array([k for k, _ in keys])
            self.cached = {k: tuple(a[owner == k] for a in arrays) for k in group}
        rows = np.searchsorted(self.pending[obj_index], np.asarray(episodes))
        return tuple(a[rows] for a in self.cached[obj_index])


def _simulate_unit(unit: int, cfg: GenerateConfig, n: int, objects: dict,
                   simulator) -> list[dict]:
    """The simulated blocks (one per object) of ``unit``; ``objects`` maps index -> object,
    ``simulator(obj_index, episodes)`` gives touch, poses, seeds and attempts."""
    e = cfg.episodes_per_object
    start, stop = _unit_span(unit, cfg, n)
    blocks = []
    for obj_index in _unit_objects(unit, cfg, n):
        lo, hi = max(start, obj_index * e), min(stop, (obj_index + 1) * e)
        touch, poses, seeds, attempts = simulator(obj_index,
                                                  range(lo - obj_index * e, hi - obj_index * e))
        model = scene.build_model(objects[obj_index])  # cached: the imager renders from it
        blocks.append({"model": model, "touch": touch, "pose": poses, "seed": seeds,
                       "attempts": attempts, "object": np.full(hi - lo, obj_index, np.int32)})
    return blocks


def _write_unit(root: zarr.Group, unit: int, span: tuple[int, int], blocks: list[dict],
                imagers: _Imagers) -> np.ndarray:
    """Render ``unit``'s images, write its chunks (whole chunks it owns, nothing else) and
    return their checksums (len(ARRAYS),) uint64."""
    arrays = {k: np.concatenate([b[k] for b in blocks]) for k in ARRAYS if k != "image"}
    arrays["image"] = np.concatenate([imagers.images(b["model"], b["pose"]) for b in blocks])
    start, stop = span
    with zarr.config.set({"array.write_empty_chunks": True}):  # every chunk a key, zeros too
        for name, values in arrays.items():
            root[name][start:stop] = values
    return integrity.unit_checksums(root, unit, ARRAYS)


def _mark_done(root: zarr.Group, unit: int, sums: np.ndarray) -> None:
    """Record a unit's checksums, then mark it done (the driver's write, after the unit's)."""
    root[integrity.CHECKSUM][unit] = sums
    root["done"][unit] = True


class _Writer(threading.Thread):
    """Renders the images of simulated units and writes them to the store, beside the physics.

    The EGL contexts live in this thread; the main thread keeps ``mujoco.rollout`` busy.
    """

    def __init__(self, root: zarr.Group, bar):
        super().__init__(daemon=True)
        self.root, self.bar = root, bar
        self.queue: queue.Queue = queue.Queue(maxsize=2)
        self.error: BaseException | None = None

    def run(self) -> None:
        imagers = _Imagers()
        try:
            while (item := self.queue.get()) is not None:
                unit, span, blocks = item
                _mark_done(self.root, unit, _write_unit(self.root, unit, span, blocks, imagers))
                self.bar.update(span[1] - span[0])
        except BaseException as err:  # noqa: BLE001 - handed to the main thread
            self.error = err
            while self.queue.get() is not None:  # drain so the producer never blocks
                pass
        finally:
            imagers.close()

    def put(self, item) -> None:
        """Queue one simulated unit (or None to finish); re-raise a writer failure."""
        if self.error is not None:
            raise self.error
        self.queue.put(item)


def _run_local(root: zarr.Group, cfg: GenerateConfig, objects: ObjectSet, units: np.ndarray,
               nthread: int, bar, device: str) -> None:
    """Simulate ``units`` here (mujoco.rollout's threads, or processes for the free scene)
    while a writer thread renders and writes them."""
    n = len(objects.objects) * cfg.episodes_per_object
    by_index = dict(enumerate(objects.objects))
    pool = processes.pool(nthread) if cfg.scene == "drawer-free" else None
    simulator = (_WarpGroups(cfg, units, n, by_index, device) if cfg.backend == "warp"
                 else _PerObject(cfg, by_index, nthread, pool))
    writer = _Writer(root, bar)
    writer.start()
    try:
        for unit in units:
            blocks = _simulate_unit(int(unit), cfg, n, by_index, simulator)
            writer.put((int(unit), _unit_span(int(unit), cfg, n), blocks))
    finally:
        writer.queue.put(None)
        writer.join()
        if pool is not None:
            pool.shutdown()
    if writer.error is not None:
        raise writer.error


def _ray_unit(task: tuple) -> tuple[int, int, np.ndarray]:
    """One unit on a Ray worker: simulate (one thread), render, write its chunks; return
    (unit, episodes, checksums) for the driver to mark done."""
    cfg, store, unit, n, objects = task
    root = zarr.open_group(store, mode="r+")
    imagers = _Imagers()
    try:
        blocks = _simulate_unit(unit, cfg, n, objects,
                                _PerObject(cfg, objects, 1, processes.InProcess()))
        span = _unit_span(unit, cfg, n)
        return unit, span[1] - span[0], _write_unit(root, unit, span, blocks, imagers)
    finally:
        imagers.close()


def _run_ray(root: zarr.Group, where, cfg: GenerateConfig, objects: ObjectSet,
             units: np.ndarray, bar, address: str | None, workers: int | None) -> None:
    """Run ``units`` as Ray tasks that write their own chunks; the driver marks them done."""
    if str(where).startswith("memory://"):
        raise StoreError("a memory:// store lives in one process; the ray executor's workers "
                         "need a store they can reach (a shared folder or object storage)")
    cluster.connect(address, num_cpus=workers)  # a local Ray of ``workers`` CPUs, if started
    n = len(objects.objects) * cfg.episodes_per_object
    store = location.zarr_path(where)
    tasks = ((cfg, store, int(u), n, {i: objects.objects[i] for i in _unit_objects(int(u), cfg, n)})
             for u in units)
    window = 2 * cluster.cpus(address)
    for unit, count, sums in cluster.run_tasks(_ray_unit, tasks, window=window, address=address):
        _mark_done(root, unit, sums)
        bar.update(count)


def generate(cfg: GenerateConfig, out, options: RunOptions = LOCAL, overwrite: bool = False,
             show_progress: bool = True, repair: bool = False):
    """Generate (or resume) the dataset ``cfg`` into the Zarr store ``out`` (a path or an
    fsspec URL) on ``options.executor`` ("local": ``options.workers`` threads here; "ray": one
    task per unit on the Ray cluster at ``options.address``, or on a local Ray of that many
    CPUs when None); return ``out``. ``repair``: regenerate the units of a complete store whose
    chunks fail their checksums. ``options.device``: where the warp backend runs ("auto": a GPU
    when Warp sees one), recorded in the store."""
    cfg.validate()
    options.validate()
    executor, address, workers, device = (options.executor, options.address, options.workers,
                                          options.device)
    if executor == "ray":
        cluster.require_ray()
        if cfg.backend == "warp":
            raise ValueError("the warp backend runs on this machine's executor (local) only")
    if cfg.backend == "warp":
        device = warp_backend.warp_device(device)
    objects = load_object_set(cfg.object_set, decompose=cfg.decompose)
    out = location.normalize(out)
    guard = location.lock(out)
    try:
        root = _open_for_writing(out, cfg, objects, overwrite, repair)
        if cfg.backend == "warp":
            _record_device(out, root, device)
        done = root["done"][:]
        n = len(objects.objects) * cfg.episodes_per_object
        todo = np.flatnonzero(~done)
        left = sum(stop - start for start, stop in (_unit_span(int(u), cfg, n) for u in todo))
        with progress(n, "generate", "episode", initial=n - left, enabled=show_progress) as bar:
            if executor == "ray":
                _run_ray(root, out, cfg, objects, todo, bar, address, workers)
            else:
                _run_local(root, cfg, objects, todo, workers or simulate.default_threads(), bar,
                           device)
        _finalize(root)
    finally:
        guard.close()
    return out


def _record_device(path, root: zarr.Group, device: str) -> None:
    """Record the warp backend's device; refuse to mix devices in one store."""
    started = root.attrs.get("backend_device", device)
    if started != device:
        raise StoreError(f"{path}: generation started on the {started} device; resuming on "
                         f"{device} would mix two devices' arithmetic (--device {started})")
    root.attrs["backend_device"] = device


def _finalize(root: zarr.Group) -> None:
    """Mark the store complete and record per-sensor statistics of episode-averaged touch."""
    mean = _mean_touch(root)
    attempts = root["attempts"][:]
    root.attrs.update({
        "complete": True,
        "resimulated_episodes": int((attempts > 1).sum()),
        "stats": {
            "mean_touch_mean": mean.mean(0).tolist(),
            "mean_touch_std": mean.std(0).tolist(),
            "mean_touch_max": mean.max(0).tolist(),
            "touched_fraction": (mean > 1e-6).mean(0).tolist(),
        },
    })


def _mean_touch(root: zarr.Group) -> np.ndarray:
    """Episode-averaged touch of every episode, read chunk by chunk: (N, 19) N."""
    touch = root["touch"]
    step = touch.chunks[0]
    return np.concatenate([
        touch[i:i + step].mean(axis=1, dtype=np.float64) for i in range(0, touch.shape[0], step)
    ]) if touch.shape[0] else np.zeros((0, touch.shape[2]))
