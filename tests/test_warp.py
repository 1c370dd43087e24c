"""The warp backend on Warp's CPU device: the C engine's touch within the measured tolerance,
a store that inspect accepts, and clear errors where it cannot run."""

import importlib.util
import sys

import numpy as np
import pytest

from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.dataset.store import load_episodes
from darkdrawer.dataset.validate import inspect_store
from darkdrawer.objects import load_object_set
from darkdrawer.options import RunOptions
from darkdrawer.sim import routine, scene, simulate, warp_backend

SHORT = 120  # steps: the whole routine, compressed
# Measured on these episodes (3 objects x 6 episodes x 120 steps, Warp's CPU device against the
# C engine, this test's own computation) on two processors: total touch 3.7e-5 / 1.5e-4 apart
# (relative), per-sensor correlation over episodes median 1 - 1.6e-8 / 1 - 5.3e-5, lowest
# 0.999994 / 0.99842 (17 touched sensors; an AVX-512 Xeon / an AVX2 EPYC). On the EPYC the
# figures stay the same to every digit with Warp compiling for a generic x86-64
# (DARKDRAWER_WARP_CPU_FLAGS=""), numpy without its AVX2 kernels (NPY_DISABLE_CPU_FEATURES=X86_V3)
# or OpenBLAS on its Sandybridge ones. The bounds leave a margin over the farther processor:
# 6.6x on the total, 6x on the lowest correlation's distance from 1, 19x on the median's.
TOTAL_RELATIVE_ERROR = 1e-3
MEDIAN_CORRELATION = 0.999
LOWEST_CORRELATION = 0.99


needs_warp = pytest.mark.skipif(importlib.util.find_spec("mujoco_warp") is None,
                                reason='needs the extra: pip install "darkdrawer[gpu]"')


@pytest.mark.rounding
@pytest.mark.heavy
@needs_warp
def test_warp_touch_agrees_with_the_c_engine():
    objects = load_object_set("default")
    controls = routine.controls(SHORT)
    c_mean, w_mean = [], []
    for name in ("mug", "egg", "hammer"):
        model = scene.build_model(objects[name])
        poses = scene.random_poses(np.random.default_rng(7), 6)
        c_mean.append(simulate.touch_rollout(model, poses, controls, 1).mean(1))
        touch, ok = warp_backend.rollout_touch(model, poses, controls, "cpu")
        assert ok.all() and touch.shape == (6, SHORT, 19) and touch.dtype == np.float32
        w_mean.append(touch.mean(1))
    c, w = np.concatenate(c_mean), np.concatenate(w_mean)
    assert abs(w.sum(1).mean() / c.sum(1).mean() - 1) < TOTAL_RELATIVE_ERROR
    touched = c.mean(0) > 1e-3
    corr = [np.corrcoef(c[:, i], w[:, i])[0, 1] for i in np.flatnonzero(touched)]
    assert np.median(corr) > MEDIAN_CORRELATION and min(corr) > LOWEST_CORRELATION, corr


@pytest.mark.heavy
@needs_warp
def test_a_warp_store_is_valid_and_says_how_it_was_made(tmp_path):
    """Several objects' episodes (two units each) share a launch: each episode is what it is
    simulated alone, bit for bit."""
    cfg = GenerateConfig(episodes_per_object=4, steps=30, seed=1, unit_size=2, backend="warp")
    path = generate(cfg, tmp_path / "warp.zarr", RunOptions(device="cpu"), show_progress=False)
    assert inspect_store(path)["ok"]
    data = load_episodes(path)
    assert data.touch.shape == (100, 30, 19) and data.touch.any()
    objects = load_object_set("default").objects
    assert warp_backend.fits(objects[:3], 12) and not warp_backend.groupable(objects[3])
    for k in (0, 3):  # the mug shares a launch with the bottle and the bowl; the can does not
        rows = slice(4 * k + 1, 4 * k + 3)  # across the object's two units
        alone, _ = warp_backend.rollout_touch(scene.build_model(objects[k]), data.pose[rows],
                                              routine.controls(30), "cpu")
        assert alone.any()
        np.testing.assert_array_equal(alone, data.touch[rows])
    import zarr

    attrs = zarr.open_group(str(path), mode="r").attrs
    assert attrs["backend"] == "warp" and attrs["backend_device"] == "cpu"
    assert attrs["config"]["backend"] == "warp"


@needs_warp
def test_cuda_without_cuda_is_a_clear_error():
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(warp_backend.BackendError, match="no CUDA device"):
        warp_backend.warp_device("cuda")


def test_the_warp_backend_without_its_extra_is_one_clear_line(monkeypatch, capsys):
    from darkdrawer.cli import main

    warp_backend._modules.cache_clear()
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # as if not installed
    try:
        assert main(["generate", "--episodes-per-object", "1", "--out", "memory://w.zarr",
                     "--backend", "warp"]) == 2
    finally:
        warp_backend._modules.cache_clear()
    assert 'pip install "darkdrawer[gpu]"' in capsys.readouterr().err


@pytest.mark.rounding
@pytest.mark.heavy
@needs_warp
def test_bench_compares_warp_with_the_c_rollout_on_the_same_episodes():
    from darkdrawer import bench

    out = bench.bench("procedural:2", episodes=3, steps=SHORT, backend="warp",
                      options=RunOptions(device="cpu", workers=1))
    assert (out["warp_device"], out["warp_worlds"], out["objects"]) == ("cpu", 3, 16)
    # measured on these 16 objects x 3 episodes: total touch 0.001 apart (bench rounds to 3
    # places), median sensor correlation 1.0, lowest 0.986; bounds with a 5x margin
    agreement = out["agreement"]
    assert agreement["total_relative_error"] <= 0.005
    assert agreement["correlation_median"] >= 0.999
    # the probe trained on either backend names the objects of the other's episodes equally
    assert agreement["identification"]["c_to_warp"] == agreement["identification"]["c_to_c"]
