"""`darkdrawer bench` and the speed it measures: compared runs take turns, ratios carry their
spread, the stage timers change no byte of a store, and generation's one GL context renders what
fresh ones do."""

from pathlib import Path

import numpy as np
import pytest

from darkdrawer import bench as benchmod
from darkdrawer.dataset import stages
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.options import RunOptions
from darkdrawer.sim import routine

TINY = GenerateConfig(episodes_per_object=2, steps=40, seed=5, unit_size=2)


def test_compared_runs_take_turns_round_after_round():
    calls = []

    def run(name, rate):
        def call():
            calls.append(name)
            return rate + len(calls)
        return call

    rates = benchmod.interleaved({"a": run("a", 10.0), "b": run("b", 20.0)}, rounds=3)
    assert calls == ["a", "b", "a", "b", "a", "b"]
    assert rates["a"].tolist() == [11.0, 13.0, 15.0]
    assert rates["b"].tolist() == [22.0, 24.0, 26.0]
    with pytest.raises(ValueError, match="rounds must be >= 1"):
        benchmod.interleaved({"a": run("a", 1.0)}, rounds=0)


def test_a_ratio_is_the_median_of_its_rounds_with_min_and_max():
    assert benchmod.spread("g_over_r", np.array([0.91, 0.87, 0.95, 0.9])) == {
        "g_over_r": 0.905, "g_over_r_min": 0.87, "g_over_r_max": 0.95}


def _files(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*"))
            if p.is_file()}


def test_recorded_stages_cover_generation_and_change_no_byte(tmp_path):
    generate(TINY, tmp_path / "plain.zarr", RunOptions(workers=2), show_progress=False)
    with stages.recording() as seconds:
        generate(TINY, tmp_path / "timed.zarr", RunOptions(workers=2), show_progress=False)
    assert _files(tmp_path / "plain.zarr") == _files(tmp_path / "timed.zarr")
    assert tuple(seconds) == stages.STAGES
    assert all(seconds[s] > 0 for s in ("simulate", "render", "encode_write", "bookkeeping"))
    with stages.stage("simulate"):  # off again: nothing is added anywhere
        pass
    assert stages._seconds is None


def test_bench_reports_each_ratio_with_its_spread_and_the_stages():
    result = benchmod.bench("procedural:2", episodes=2, steps=len(routine.ROUTINE),
                            env_steps=0, rounds=2, options=RunOptions(workers=2))
    assert result["rounds"] == 2
    for ratio in ("generate_over_rollout", "python_loop_over_rollout", "generate_cpu_over_rollout"):
        assert result[f"{ratio}_min"] <= result[ratio] <= result[f"{ratio}_max"]
    assert [k for k in result if k.startswith("generate_stage_")] == \
        [f"generate_stage_{s}_s" for s in (*stages.STAGES, "wall")]


def test_an_imager_moved_between_models_renders_what_a_fresh_one_does():
    from darkdrawer.objects import load_object_set
    from darkdrawer.sim import render, scene

    # mesh counts up (a new context) and down (the meshes uploaded into the one there)
    objects = load_object_set("default")
    models = [scene.build_model(objects[n]) for n in ("egg", "teapot", "mug")]
    assert [m.nmesh for m in models] == sorted({m.nmesh for m in models})
    poses = scene.random_poses(np.random.default_rng(2), 3, "full")
    fresh = []
    for model in models:
        with render.ObjectImager(model) as imager:
            fresh.append(imager.images(poses))
    with render.ObjectImager(models[0]) as imager:
        for model, expected in zip([*models, models[0]], [*fresh, fresh[0]], strict=True):
            imager.use(model)
            np.testing.assert_array_equal(imager.images(poses), expected)


def test_an_envs_physics_alone_is_what_its_step_simulates():
    """bench_envs times Explore-v0's step against mj_step of the same actions from the env's
    state: like for like only if the step's physics is exactly that (it is: qpos bit for bit)."""
    import mujoco

    from darkdrawer.envs import ExploreEnv

    env = ExploreEnv()
    env.reset(seed=3)
    model, data = env.unwrapped.model, mujoco.MjData(env.unwrapped.model)
    mujoco.mj_copyData(data, model, env.unwrapped.data)
    space = env.action_space
    for action in np.random.default_rng(3).uniform(space.low, space.high, (200, *space.shape)
                                                   ).astype(np.float32):
        env.step(action)
        data.ctrl[:] = action
        mujoco.mj_step(model, data)
    np.testing.assert_array_equal(data.qpos, env.unwrapped.data.qpos)
    env.close()



def test_bench_compares_vector_envs_with_as_many_single_envs():
    """bench_vector_envs: both envs, sync and async, each against the singles in the same
    rounds, every ratio with its spread."""
    with pytest.raises(ValueError, match="vector_envs must be >= 0"):
        benchmod.bench("procedural:2", vector_envs=-1)
    result = benchmod.bench_vector_envs(num_envs=2, steps=20, rounds=2)
    assert result["vector_num_envs"] == 2
    for name in benchmod.VECTOR_ENVS:
        for mode in ("sync", "async"):
            ratio = f"vec_{name}_{mode}_over_singles"
            assert result[f"{ratio}_min"] <= result[ratio] <= result[f"{ratio}_max"]
            assert result[f"vec_{name}_{mode}_steps_per_s"] > 0
