"""The Ray executor on a local Ray of 2 CPUs: the same bytes as the local executor, through a
killed worker and a killed driver; drawer trials with the same decisions."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from darkdrawer.dataset import store as dataset
from darkdrawer.dataset.generation import GenerateConfig, generate
from darkdrawer.dataset.store import StoreError
from darkdrawer.dataset.validate import inspect_store
from darkdrawer.options import RunOptions

ray = pytest.importorskip("ray", reason='the Ray tests need the extra: pip install '
                                        '"darkdrawer[ray]"')

CFG = GenerateConfig(episodes_per_object=4, steps=240, seed=5, unit_size=4)  # 25 units
RAY = RunOptions(executor="ray")  # on the module's local Ray


@pytest.fixture(scope="module")
def cluster():
    """A local Ray of 2 CPUs for this module; its address for drivers in other processes."""
    ray.init(num_cpus=2, logging_level="warning")
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture(scope="module")
def local_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("local") / "local.zarr"
    generate(CFG, path, RunOptions(workers=2), show_progress=False)
    return path


def _assert_same(a, b):
    ra, rb = (zarr.open_group(str(p), mode="r") for p in (a, b))
    for name in (*dataset.ARRAYS, "checksum"):
        np.testing.assert_array_equal(ra[name][:], rb[name][:], err_msg=name)
    assert inspect_store(b)["ok"]


def _unit_workers() -> list[int]:
    """Pids of Ray workers running a generation unit now (Ray names them by their task)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and b"ray::_ray_unit" in (entry / "cmdline").read_bytes():
                pids.append(int(entry.name))
        except OSError:
            pass
    return pids


def test_ray_store_equals_the_local_one_byte_for_byte(cluster, local_store, tmp_path):
    out = tmp_path / "ray.zarr"
    generate(CFG, out, RAY, show_progress=False)
    _assert_same(local_store, out)


def test_a_worker_killed_mid_unit_is_retried(cluster, local_store, tmp_path):
    out = tmp_path / "killed-worker.zarr"
    errors = []
    run = threading.Thread(target=lambda: _catch(errors, generate, CFG, out, RAY,
                                                  show_progress=False))
    run.start()
    killed = None
    while run.is_alive() and killed is None:
        pids = _unit_workers()
        if pids and (out / "done" / "c").exists():
            os.kill(pids[0], signal.SIGKILL)
            killed = pids[0]
        time.sleep(0.01)
    run.join()
    assert killed is not None, "generation finished before a worker could be killed"
    assert not errors, errors
    _assert_same(local_store, out)


def _catch(errors, fn, *args, **kwargs):
    try:
        fn(*args, **kwargs)
    except BaseException as err:  # noqa: BLE001 - reported by the test
        errors.append(err)


def test_a_killed_driver_resumes(cluster, local_store, tmp_path, kill_generate):
    out = tmp_path / "killed-driver.zarr"
    cmd = [sys.executable, "-m", "darkdrawer.cli", "generate", "--episodes-per-object", "4",
           "--steps", "240", "--seed", "5", "--unit-size", "4", "--out", str(out),
           "--executor", "ray", "--address", cluster]
    kill_generate(cmd, out, 3)
    assert not inspect_store(out)["ok"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _assert_same(local_store, out)


def test_a_memory_store_is_refused_for_ray_workers(cluster):
    with pytest.raises(StoreError, match="memory://"):
        generate(CFG, "memory://ray/x.zarr", RAY, show_progress=False)


def test_drawer_trials_on_ray_decide_as_local_ones(cluster):
    from darkdrawer.drawer import retrieve
    from darkdrawer.objects import load_object_set

    objects = load_object_set("default")
    runs = [retrieve(objects, p=2, trials=2, seed=4, progress=False,
                     options=RunOptions(workers=2, executor=executor))
            for executor in ("local", "ray")]
    keys = ("objects", "target", "chosen", "identified", "grasped", "empty_correct")
    assert [[d[k] for k in keys] for d in runs[0]["decisions"]] == \
        [[d[k] for k in keys] for d in runs[1]["decisions"]]


def test_bench_compares_the_executors_in_one_run(cluster):
    from darkdrawer.bench import bench_executor

    result = bench_executor(GenerateConfig(episodes_per_object=2, steps=40, unit_size=2), 2)
    assert result["ray_store_equals_local"] and result["executor_units"] == 25
    assert result["ray_over_local"] > 0 and "estimate" in result["scale_estimate"]
