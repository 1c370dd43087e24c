"""Simulating a store's episodes: per object on MuJoCo's C engine, or batched on MuJoCo Warp.

A simulator's ``start(object index, episodes)`` starts them and returns a call giving touch
(k, T, 19) N, poses (k, 4), seeds (k,) and attempts (k,), so that the next unit's physics runs
while the last one's are checked; each episode's pose comes from its seed (episode_seed), an
unstable episode is simulated again with the next derived seed. The clamped mode's scene (the
paper's, ``fixed``) runs in mujoco.rollout's threads, the free drawer's (``drawer-free``) in
processes.
"""

from __future__ import annotations

import numpy as np

from darkdrawer.dataset import stages
from darkdrawer.dataset.config import FORCE_LIMIT, GenerateConfig
from darkdrawer.dataset.location import StoreError
from darkdrawer.drawer.episodes import draw_placement, free_episode
from darkdrawer.drawer.mode import scene_mode
from darkdrawer.sim import hand, routine, scene, simulate, warp_backend

MAX_ATTEMPTS = 8  # simulations of one episode before generation gives up


def episode_seed(seed: int, obj: int, episode: int, attempt: int = 0) -> int:
    """The seed of one episode's pose, derived from its coordinates alone: a uint64."""
    sequence = np.random.SeedSequence([seed, obj, episode, attempt])
    return int(sequence.generate_state(1, np.uint64)[0])


def episode_problems(touch: np.ndarray, state: np.ndarray, timestep: float,
                     max_force: float = FORCE_LIMIT) -> list[str]:
    """Why each episode is unusable ('' if fine): touch (B, T, 19), states (B, T, nstate)."""
    finite = np.isfinite(touch).all(axis=(1, 2)) & np.isfinite(state).all(axis=(1, 2))
    peak = np.where(finite, touch.max(axis=(1, 2), initial=0.0), 0.0)
    steady = np.isclose(np.diff(state[:, :, 0], axis=1), timestep, rtol=1e-6,
                        atol=1e-9).all(axis=1)
    return ["non-finite values" if not f
            else f"touch force {m:.0f} N beyond {max_force:.0f} N" if m > max_force
            else "MuJoCo reset the simulation (instability warning)" if not s
            else "" for f, m, s in zip(finite, peak, steady, strict=True)]


def _simulate_episodes(keys: list[tuple[int, int]], cfg: GenerateConfig, batch):
    """Start simulating episodes given as (object, episode); return a call that waits for them,
    re-simulating unstable ones with derived seeds, and gives touch (k, T, 19), poses (k, 4),
    seeds (k,) and attempts (k,).

    ``batch(objects, seeds)`` starts the episodes of those seeds, each of its object (k,), and
    returns a call giving touch (k, T, 19), the poses (k, 4) to store and whether each is
    usable (k,).
    """
    count = len(keys)
    attempts = np.zeros(count, np.uint8)
    seeds = np.zeros(count, np.uint64)
    owner = np.array([obj for obj, _ in keys], np.int64)

    def attempt(todo: np.ndarray):
        if attempts[todo].max() >= MAX_ATTEMPTS:
            raise StoreError(f"episodes {[keys[i] for i in todo]} (object, episode) stayed "
                             f"unstable after {MAX_ATTEMPTS} attempts")
        with stages.stage("prepare"):
            for i in todo:
                seeds[i] = episode_seed(cfg.seed, *keys[i], int(attempts[i]))
        return batch(owner[todo], seeds[todo])

    first = attempt(np.arange(count)) if count else None

    def finish():
        touch = np.zeros((count, cfg.steps, len(hand.TOUCH_SENSORS)), np.float32)
        poses = np.zeros((count, 4))
        todo, pending = np.arange(count), first
        while len(todo):
            sensor, pose, ok = pending()
            with stages.stage("checks"):
                touch[todo[ok]], poses[todo] = sensor[ok], pose
            attempts[todo] += 1
            todo = todo[~ok]
            if len(todo):
                pending = attempt(todo)
        return touch, poses, seeds, attempts
    return finish


def _done(result):
    """A started batch that is already finished: the call giving ``result``."""
    return lambda: result


class PerObject:
    """A simulator on MuJoCo's C engine, one object at a time: the paper scene in ``nthread``
    rollout threads (kept until close()), the next object's episodes starting while the last
    one's are checked; the free drawer's scene in ``pool``'s processes."""

    def __init__(self, cfg: GenerateConfig, objects: dict, nthread: int, pool):
        self.cfg, self.objects, self.pool = cfg, objects, pool
        self.controls = routine.controls(cfg.steps, routine.named(cfg.routine))
        self.rollouts = (simulate.Rollouts(nthread, timer=lambda: stages.stage("simulate"))
                         if scene_mode(cfg.scene).clamped else None)

    def start(self, obj_index: int, episodes: range):
        """Start ``episodes`` of object ``obj_index``; the call returned waits for them and
        gives touch, poses, seeds and attempts."""
        cfg, obj = self.cfg, self.objects[obj_index]
        batch = (_fixed_batch(scene.build_model(obj), self.controls, cfg, self.rollouts)
                 if self.rollouts is not None else _free_batch(obj, cfg, self.pool))
        return _simulate_episodes([(obj_index, e) for e in episodes], cfg,
                                  lambda _, seeds: batch(seeds))

    def close(self) -> None:
        """Stop the rollout threads."""
        if self.rollouts is not None:
            self.rollouts.close()


def _poses(seeds: np.ndarray, rotation: str) -> np.ndarray:
    """Each episode's start pose from its seed: (k, 4)."""
    return np.stack([scene.random_poses(np.random.default_rng(s), 1, rotation)[0]
                     for s in seeds])


def _fixed_batch(model, controls, cfg: GenerateConfig, rollouts: simulate.Rollouts):
    """Start the paper scene's episodes of ``model`` for given seeds in mujoco.rollout's
    threads."""
    def batch(seeds: np.ndarray):
        with stages.stage("prepare"):
            poses = _poses(seeds, cfg.rotation)
            running = rollouts.submit(model, poses, controls)

        def finish():
            state, sensor = running.result()
            with stages.stage("checks"):
                problems = episode_problems(sensor, state, model.opt.timestep, cfg.max_force)
            return sensor, poses, np.array([p == "" for p in problems], bool)
        return finish
    return batch


def _free_batch(obj, cfg: GenerateConfig, pool):
    """The drawer-free scene's episodes of ``obj`` for given seeds, in ``pool``'s processes;
    the poses are those at the routine's start."""
    def batch(seeds: np.ndarray):
        tasks = [(obj, *draw_placement(np.random.default_rng(s), cfg.rotation), cfg.steps,
                  cfg.routine, cfg.aim) for s in seeds]
        with stages.stage("simulate"):
            touch, poses, stable = zip(*pool.map(_free_task, tasks), strict=True)
        touch = np.stack(touch)
        ok = np.array(stable) & (touch.max(axis=(1, 2), initial=0.0) <= cfg.max_force)
        return _done((touch, np.stack(poses), ok))
    return batch


def _free_task(task):
    return free_episode(*task)


def unit_span(unit: int, cfg: GenerateConfig, n: int) -> tuple[int, int]:
    """The episodes [start, stop) of ``unit``."""
    return unit * cfg.unit_size, min((unit + 1) * cfg.unit_size, n)


def unit_objects(unit: int, cfg: GenerateConfig, n: int) -> range:
    """The object indices with episodes in ``unit``."""
    start, stop = unit_span(unit, cfg, n)
    e = cfg.episodes_per_object
    return range(start // e, (stop - 1) // e + 1)


class WarpGroups:
    """A simulator for the warp backend: an object's first request simulates every episode
    that ``units`` hold of it and of the objects after it, as many as fit one launch
    (warp_backend.fits), one world each; later requests are served from that (results do not
    depend on the batch: each world is its own)."""

    def __init__(self, cfg: GenerateConfig, units: np.ndarray, n: int, objects: dict,
                 device: str):
        e = cfg.episodes_per_object
        self.pending: dict[int, list[int]] = {}
        for unit in units:
            start, stop = unit_span(int(unit), cfg, n)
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

    def start(self, obj_index: int, episodes: range):
        """``episodes`` of object ``obj_index`` (simulated now, with its group): the call
        returned gives touch, poses, seeds and attempts."""
        cfg = self.cfg
        if obj_index not in self.cached:
            group = self._group(obj_index)
            keys = [(k, ep) for k in group for ep in self.pending[k]]
            controls = routine.controls(cfg.steps, routine.named(cfg.routine))

            def batch(owners: np.ndarray, seeds: np.ndarray):
                poses = _poses(seeds, cfg.rotation)
                kinds = np.searchsorted(group, owners)
                with stages.stage("simulate"):
                    sensor, ok = warp_backend.rollout_touch_objects(
                        [self.objects[k] for k in group], kinds, poses, controls, self.device)
                return _done((sensor, poses, ok & (sensor.max(axis=(1, 2), initial=0.0)
                                                   <= cfg.max_force)))

            arrays = _simulate_episodes(keys, cfg, batch)()
            owner = np.array([k for k, _ in keys])
            self.cached = {k: tuple(a[owner == k] for a in arrays) for k in group}
        rows = np.searchsorted(self.pending[obj_index], np.asarray(episodes))
        return _done(tuple(a[rows] for a in self.cached[obj_index]))


def start_unit(unit: int, cfg: GenerateConfig, n: int, objects: dict, simulator):
    """Start simulating ``unit``; the call returned waits for it and gives its blocks (one per
    object). ``objects`` maps index -> object, ``simulator.start(obj_index, episodes)`` starts
    episodes and returns a call giving touch, poses, seeds and attempts."""
    e = cfg.episodes_per_object
    start, stop = unit_span(unit, cfg, n)
    started = []
    for obj_index in unit_objects(unit, cfg, n):
        lo, hi = max(start, obj_index * e), min(stop, (obj_index + 1) * e)
        started.append((obj_index, hi - lo, simulator.start(
            obj_index, range(lo - obj_index * e, hi - obj_index * e))))

    def finish() -> list[dict]:
        blocks = []
        for obj_index, count, running in started:
            touch, poses, seeds, attempts = running()
            model = scene.build_model(objects[obj_index])  # cached: the imager renders from it
            blocks.append({"model": model, "touch": touch, "pose": poses, "seed": seeds,
                           "attempts": attempts, "object": np.full(count, obj_index, np.int32)})
        return blocks
    return finish


def simulate_unit(unit: int, cfg: GenerateConfig, n: int, objects: dict,
                  simulator) -> list[dict]:
    """The simulated blocks (one per object) of ``unit``: start_unit's, waited for."""
    return start_unit(unit, cfg, n, objects, simulator)()
