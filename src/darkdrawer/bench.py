"""``darkdrawer bench``: generation and env speed against MuJoCo's own limits, in one run.

A thin layer like ``pipeline`` and ``envs``: it times the dataset stage and the envs."""

from __future__ import annotations

import dataclasses
import resource
import shutil
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import zarr

from darkdrawer import processes
from darkdrawer.dataset import stages
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.dataset.store import ARRAYS
from darkdrawer.objects import load_object_set
from darkdrawer.options import LOCAL, RunOptions
from darkdrawer.sim import hand, probe, routine, scene, simulate


def _rollout_run(objects, episodes: int, steps: int, workers: int, seed: int):
    """A run of ``mujoco.rollout`` alone over every object's episodes; calling it gives its
    steps/s."""
    controls = routine.controls(steps)
    rng = np.random.default_rng(seed)
    models = [scene.build_model(o) for o in objects.objects]
    poses = [scene.random_poses(rng, episodes) for _ in models]

    def run() -> float:
        start = time.perf_counter()
        with simulate.Rollouts(min(workers, episodes)) as pool:
            for model, p in zip(models, poses, strict=True):
                pool.run(model, p, controls)
        return len(models) * episodes * steps / (time.perf_counter() - start)
    return run


def _python_loop_run(objects, episodes: int, steps: int):
    """A Gymnasium-style loop (set the action, step, read the sensors, each step); calling it
    gives its steps/s."""
    controls = routine.controls(steps)
    models = [scene.build_model(o) for o in objects.objects]
    datas = [scene.initial_state(m, scene.z_rotation(0.0)) for m in models]

    def run() -> float:
        start = time.perf_counter()
        for model, data in zip(models, datas, strict=True):
            for _ in range(episodes):
                mujoco.mj_resetData(model, data)
                for ctrl in controls:
                    data.ctrl[:] = ctrl
                    mujoco.mj_step(model, data)
                    _ = data.sensordata.copy()
        return len(models) * episodes * steps / (time.perf_counter() - start)
    return run


def _cpu_timed(run, seconds: list[float]):
    """``run``, appending the CPU seconds of this process (all its threads) each call takes."""
    def call() -> float:
        start = resource.getrusage(resource.RUSAGE_SELF)
        rate = run()
        end = resource.getrusage(resource.RUSAGE_SELF)
        seconds.append(end.ru_utime + end.ru_stime - start.ru_utime - start.ru_stime)
        return rate
    return call


def interleaved(runs: dict, rounds: int) -> dict[str, np.ndarray]:
    """Each run's rate in each round, the runs taking turns (A B C, A B C, ...) so that the
    machine's drift falls on all alike: ``runs`` maps name -> a call giving a rate, the result
    name -> (rounds,) rates."""
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            rates[name].append(run())
    return {name: np.array(r) for name, r in rates.items()}


def spread(name: str, ratios: np.ndarray) -> dict:
    """``name``: the median of per-round ratios (R,), with ``name_min`` and ``name_max``."""
    return {name: round(float(np.median(ratios)), 3),
            f"{name}_min": round(float(ratios.min()), 3),
            f"{name}_max": round(float(ratios.max()), 3)}


def _env_rates(env, steps: int, seed: int, blocks: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Steps/s of ``env.step`` under random actions (resets, which build a new scene, not
    timed), and of the same physics alone: mj_step with the same actions from the same
    state on the env's model, both on this one thread, in alternating blocks so that drift
    cancels: (blocks,) each."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    space = env.action_space
    actions = rng.uniform(space.low, space.high, (steps, *space.shape)).astype(np.float32)
    u = env.unwrapped
    env_rate, physics_rate = [], []
    for block in np.array_split(actions, blocks):
        model = u.drawer.model if hasattr(u, "drawer") else u.model
        data = mujoco.MjData(model)
        mujoco.mj_copyData(data, model, u.data)  # the env's state before its block
        env_time = 0.0
        for action in block:
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            env_time += time.perf_counter() - start
            if terminated or truncated:
                env.reset()
        start = time.perf_counter()
        for action in block:
            data.ctrl[:] = action
            mujoco.mj_step(model, data)
        physics_rate.append(len(block) / (time.perf_counter() - start))
        env_rate.append(len(block) / env_time)
    return np.array(env_rate), np.array(physics_rate)


def _reset_ms(env, resets: int, seed: int) -> float:
    """The median milliseconds of ``resets`` seeded resets of ``env``."""
    times = []
    for k in range(resets):
        start = time.perf_counter()
        env.reset(seed=seed + k)
        times.append(time.perf_counter() - start)
    return round(1e3 * float(np.median(times)), 2)


def bench_envs(steps: int = 5000, seed: int = 0, resets: int = 10) -> dict:
    """Each Gymnasium env's steps/s with random actions against its physics alone, one core:
    medians of alternating blocks, and the ratio's median, min and max over the blocks; and
    the median time of a reset (a new episode: its scene built, its query image drawn)."""
    from darkdrawer.envs import DrawerRetrievalEnv, ExploreEnv  # noqa: PLC0415 - gymnasium

    out = {}
    for name, env in (("explore", ExploreEnv()),
                      ("drawer_clamped", DrawerRetrievalEnv(p=3)),
                      ("drawer_free", DrawerRetrievalEnv(p=3, mode="free"))):
        rate, physics = _env_rates(env, steps, seed)
        reset_ms = _reset_ms(env, resets, seed)
        env.close()
        out.update({f"env_{name}_steps_per_s": round(float(np.median(rate))),
                    f"env_{name}_physics_steps_per_s": round(float(np.median(physics))),
                    **spread(f"env_{name}_over_physics", rate / physics),
                    f"env_{name}_reset_ms": reset_ms})
    return out


VECTOR_ENVS = {"explore": ("darkdrawer/Explore-v0", {}),
               "drawer_free": ("darkdrawer/DrawerRetrieval-v0", {"p": 3, "mode": "free"})}


def _stepping(step, actions: np.ndarray, per_step: int):
    """A call stepping ``step`` through ``actions`` (T, ...) once, giving env steps/s
    (``per_step`` env steps a call of ``step``)."""
    def run() -> float:
        start = time.perf_counter()
        for action in actions:
            step(action)
        return len(actions) * per_step / (time.perf_counter() - start)
    return run


def bench_vector_envs(num_envs: int = 2, steps: int = 1000, seed: int = 0,
                      rounds: int = 3) -> dict:
    """Env steps/s (all copies together) of ``gymnasium.make_vec`` with ``num_envs`` copies,
    sync and async (forkserver workers), against ``num_envs`` single envs stepped in turn in
    this process, under the same random actions (steps, num_envs, 16), taking turns over
    ``rounds``: medians, and each mode's ratio to the singles (median, min, max)."""
    import gymnasium as gym  # noqa: PLC0415 - only the envs need it

    import darkdrawer  # noqa: F401, PLC0415 - registers the envs

    out: dict = {"vector_num_envs": num_envs}
    for name, (env_id, kwargs) in VECTOR_ENVS.items():
        singles = [gym.make(env_id, **kwargs) for _ in range(num_envs)]
        for k, env in enumerate(singles):
            env.reset(seed=seed + k)
        space = singles[0].action_space
        actions = np.random.default_rng(seed).uniform(
            space.low, space.high, (steps, num_envs, *space.shape)).astype(np.float32)

        def single_step(action, envs=singles) -> None:
            for env, a in zip(envs, action, strict=True):
                if any(env.step(a)[2:4]):
                    env.reset()

        vectors = {mode: gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode,
                                      vector_kwargs={"context": "forkserver"}
                                      if mode == "async" else None, **kwargs)
                   for mode in ("sync", "async")}
        for venv in vectors.values():
            venv.reset(seed=seed)
        runs = {"singles": _stepping(single_step, actions, num_envs),
                **{mode: _stepping(venv.step, actions, num_envs)
                   for mode, venv in vectors.items()}}
        rates = interleaved(runs, rounds)
        for env in [*singles, *vectors.values()]:
            env.close()
        out.update({f"vec_{name}_{run}_steps_per_s": round(float(np.median(r)))
                    for run, r in rates.items()})
        for mode in vectors:
            out.update(spread(f"vec_{name}_{mode}_over_singles", rates[mode] / rates["singles"]))
    return out


def _timed_generate(cfg: GenerateConfig, out: Path, options: RunOptions) -> float:
    """Seconds ``generate`` takes to write ``cfg`` into ``out`` as ``options`` say (what is
    there removed first, untimed: the time is generation's, not a deletion's)."""
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    generate(cfg, out, options, show_progress=False)
    return time.perf_counter() - start


SCALE_EPISODES = 1_000_000  # the next experiment: 10,000 shapes x 100 episodes


def bench_executor(cfg: GenerateConfig, workers: int, address: str | None = None,
                   rounds: int = 3) -> dict:
    """End-to-end generation of ``cfg`` on Ray tasks against the local executor, interleaved
    over ``rounds``: episodes/s of each (medians), their ratio (median, min, max), whether the
    stores are equal, and the per-unit cost."""
    from darkdrawer import cluster  # noqa: PLC0415 - Ray is optional

    cluster.connect(address, num_cpus=workers)
    cpus = cluster.cpus(address)
    n = len(load_object_set(cfg.object_set, decompose=cfg.decompose).objects)
    episodes = n * cfg.episodes_per_object
    units = -(-episodes // cfg.unit_size)
    warm = dataclasses.replace(cfg, episodes_per_object=cfg.unit_size, steps=len(routine.ROUTINE))
    on_ray = RunOptions(executor="ray", address=address)
    with tempfile.TemporaryDirectory() as tmp:
        _timed_generate(warm, Path(tmp) / "warm.zarr", on_ray)
        rates = interleaved({
            "local": lambda: episodes / _timed_generate(cfg, Path(tmp) / "local.zarr",
                                                        RunOptions(workers=workers)),
            "ray": lambda: episodes / _timed_generate(cfg, Path(tmp) / "ray.zarr", on_ray),
        }, rounds)
        a, b = (zarr.open_group(str(Path(tmp) / f"{k}.zarr"), mode="r") for k in ("local", "ray"))
        same = all(np.array_equal(a[k][:], b[k][:]) for k in ARRAYS)
    ray = float(np.median(rates["ray"]))
    episode_cost = cpus / ray  # core-seconds per episode, all included
    return {
        "executor_units": units, "executor_unit_size": cfg.unit_size, "ray_cpus": cpus,
        "rounds": rounds,
        "local_episodes_per_s": round(float(np.median(rates["local"])), 1),
        "ray_episodes_per_s": round(ray, 1),
        **spread("ray_over_local", rates["ray"] / rates["local"]),
        "ray_store_equals_local": same,
        "ray_unit_core_seconds": round(episode_cost * cfg.unit_size, 3),
        "scale_estimate": (f"{SCALE_EPISODES:,} episodes of {cfg.steps} steps on N machines "
                           f"of C cores: about {SCALE_EPISODES * episode_cost:,.0f} / (N x C) s "
                           "(from this run's cost per episode; an estimate, not a "
                           "measurement)"),
    }


PAPER_EPISODES = 12_500  # the paper's dataset: 25 objects x 500 episodes


def touch_agreement(c_mean: np.ndarray, w_mean: np.ndarray, labels: np.ndarray,
                    seed: int = 0) -> dict:
    """How close two backends' episode-averaged touch of the same episodes is, (N, 19) N each:
    per-sensor correlation over episodes and relative error of the mean, and the accuracy of
    the probe's classifier trained on one backend's even episodes, tested on either's odd."""
    touched = (c_mean.mean(0) > 1e-3) | (w_mean.mean(0) > 1e-3)
    corr = [float(np.corrcoef(c_mean[:, i], w_mean[:, i])[0, 1]) if touched[i] else None
            for i in range(c_mean.shape[1])]
    rel = np.abs(w_mean.mean(0) - c_mean.mean(0)) / np.maximum(c_mean.mean(0), 1e-9)
    order = np.arange(len(labels))
    first = np.concatenate([order[labels == k][::2] for k in np.unique(labels)])
    second = np.setdiff1d(order, first)
    accuracy = {}
    for trained, features in (("c", c_mean), ("warp", w_mean)):
        clf = probe.classifier(seed).fit(features[first], labels[first])
        for tested, other in (("c", c_mean), ("warp", w_mean)):
            accuracy[f"{trained}_to_{tested}"] = round(
                float((clf.predict(other[second]) == labels[second]).mean()), 3)
    names = hand.TOUCH_SENSORS
    return {
        "sensor_correlation": {n: None if c is None else round(c, 3)
                               for n, c in zip(names, corr, strict=True)},
        "sensor_relative_error": {n: round(float(r), 3) if t else None
                                  for n, r, t in zip(names, rel, touched, strict=True)},
        "correlation_median": round(float(np.median([c for c in corr if c is not None])), 3),
        "total_relative_error": round(float(abs(w_mean.sum(1).mean() / c_mean.sum(1).mean()
                                                - 1)), 3),
        "identification": accuracy,
    }


def bench_backend(objects, episodes: int, steps: int, workers: int, device: str = "auto",
                  seed: int = 0) -> dict:
    """The warp backend against the C rollout on the same episodes, in one run: steps/s of
    each (Warp's kernel compilation timed apart), and the agreement of their touch."""
    from darkdrawer.sim import warp_backend  # noqa: PLC0415 - MuJoCo Warp is optional

    device = warp_backend.warp_device(device)
    controls = routine.controls(steps)
    rng = np.random.default_rng([seed, 2])
    models = [scene.build_model(o) for o in objects.objects]
    poses = [scene.random_poses(rng, episodes) for _ in models]
    start = time.perf_counter()
    warp_backend.rollout_touch(models[0], poses[0][:1], controls[:2], device)
    compile_s = time.perf_counter() - start
    c_s = warp_s = 0.0
    c_mean, w_mean = [], []
    for model, p in zip(models, poses, strict=True):
        start = time.perf_counter()
        c_touch = simulate.touch_rollout(model, p, controls, workers)
        c_s += time.perf_counter() - start
        start = time.perf_counter()
        w_touch, _ = warp_backend.rollout_touch(model, p, controls, device)
        warp_s += time.perf_counter() - start
        c_mean.append(c_touch.mean(1))
        w_mean.append(w_touch.mean(1))
    total = len(models) * episodes * steps
    labels = np.repeat(np.arange(len(models)), episodes)
    return {
        "warp_device": device, "warp_worlds": episodes,
        "warp_compile_s": round(compile_s, 1),
        "warp_steps_per_s": round(total / warp_s),
        "c_rollout_steps_per_s": round(total / c_s),
        "warp_over_c_rollout": round(c_s / warp_s, 3),
        "paper_dataset_estimate": (f"{PAPER_EPISODES:,} episodes of {steps} steps at this "
                                   f"rate: about {PAPER_EPISODES * steps * warp_s / total:,.0f} s"
                                   " of physics (an estimate, not a measurement)"),
        "agreement": touch_agreement(np.concatenate(c_mean), np.concatenate(w_mean), labels,
                                     seed),
    }


def bench(object_set: str = "default", episodes: int = 20, steps: int = routine.DEFAULT_STEPS,
          loop_episodes: int = 1, seed: int = 0, decompose: str = "auto", env_steps: int = 5000,
          backend: str = "c", rounds: int = 3, vector_envs: int = 2,
          options: RunOptions = LOCAL) -> dict:
    """Steps/s of rollout alone, of end-to-end generation and of a Python loop, taking turns
    over ``rounds`` (medians), their ratios (median, min, max over the rounds; of wall time,
    and of CPU time for generation over rollout) and where the
    last generation's time went (stages.py; ``generate_stage_wall_s`` its wall time);
    with ``env_steps`` > 0 also each env against its physics alone (bench_envs) and, with
    ``vector_envs`` > 0, that many copies in Gymnasium's vector envs against as many single
    envs (bench_vector_envs, env_steps / 5 steps each); with
    ``options.executor="ray"`` also generation on Ray against the local executor
    (bench_executor); with ``backend="warp"`` only the warp backend against the C rollout on
    ``options.device`` (bench_backend). Everything runs on ``options.workers`` (default: every
    core)."""
    options.validate()
    if vector_envs < 0:
        raise ValueError(f"vector_envs must be >= 0 (0: skip), got {vector_envs}")
    workers = options.workers or processes.cores()
    objects = load_object_set(object_set, decompose=decompose)
    if backend == "warp":
        return {"object_set": object_set, "objects": len(objects.objects),
                "episodes_per_object": episodes, "steps": steps, "workers": workers,
                **bench_backend(objects, episodes, steps, workers, options.device, seed)}
    for obj in objects.objects:  # compile (and cache) the models outside the timings
        scene.build_model(obj)
    cfg = GenerateConfig(object_set=object_set, episodes_per_object=episodes, steps=steps,
                         seed=seed, unit_size=episodes, decompose=decompose)
    total = len(objects.objects) * episodes * steps
    with tempfile.TemporaryDirectory() as tmp:
        breakdown = {}

        def generation() -> float:
            with stages.recording() as seconds:
                wall = _timed_generate(cfg, Path(tmp) / "bench.zarr", RunOptions(workers=workers))
            breakdown.update(seconds, wall=wall)  # the last round's
            return total / wall

        cpu: dict[str, list[float]] = {"rollout": [], "generate": []}
        rates = interleaved({"rollout": _cpu_timed(_rollout_run(objects, episodes, steps,
                                                                workers, seed), cpu["rollout"]),
                             "generate": _cpu_timed(generation, cpu["generate"]),
                             "loop": _python_loop_run(objects, loop_episodes, steps)}, rounds)
    return {
        "object_set": object_set,
        "objects": len(objects.objects),
        "episodes_per_object": episodes,
        "steps": steps,
        "workers": workers,
        "rounds": rounds,
        **{f"{name}_steps_per_s": round(float(np.median(rates[key])))
           for name, key in (("rollout", "rollout"), ("generate", "generate"),
                             ("python_loop", "loop"))},
        **spread("generate_over_rollout", rates["generate"] / rates["rollout"]),
        **spread("python_loop_over_rollout", rates["loop"] / rates["rollout"]),
        # core-seconds per step of the rollout over generation's: what the wall ratio
        # approaches on quiet cores, and steadier than it on a loaded machine
        **spread("generate_cpu_over_rollout", np.divide(cpu["rollout"], cpu["generate"])),
        **{f"generate_stage_{name}_s": round(value, 3) for name, value in breakdown.items()},
        **(bench_envs(env_steps, seed) if env_steps > 0 else {}),
        **(bench_vector_envs(vector_envs, max(1, env_steps // 5), seed, rounds)
           if env_steps > 0 and vector_envs > 0 else {}),
        **(bench_executor(cfg, workers, options.address, rounds)
           if options.executor == "ray" else {}),
    }
