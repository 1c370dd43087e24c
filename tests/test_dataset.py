"""Dataset generation: deterministic, worker-invariant, resumable after kill -9, never NaN."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr

from darkdrawer.dataset import location
from darkdrawer.dataset import store as dataset
from darkdrawer.dataset.generation import GenerateConfig, episode_problems, generate
from darkdrawer.dataset.store import StoreError, load_episodes
from darkdrawer.dataset.validate import inspect_store
from darkdrawer.options import RunOptions

SMALL = GenerateConfig(episodes_per_object=4, steps=40, seed=3, unit_size=2)


def _arrays(path):
    root = zarr.open_group(str(path), mode="r")
    return {name: root[name][:] for name in dataset.ARRAYS}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted small run with 2 workers."""
    path = tmp_path_factory.mktemp("ref") / "ref.zarr"
    generate(SMALL, path, RunOptions(workers=2), show_progress=False)
    return path


def test_store_is_plain_zarr_with_schema(reference):
    root = zarr.open_group(str(reference), mode="r")
    assert root["touch"].shape == (100, 40, 19) and root["touch"].dtype == np.float32
    assert root["image"].shape == (100, 64, 64) and root["image"].dtype == np.uint8
    assert root["pose"].shape == (100, 4)
    attrs = root.attrs
    assert attrs["complete"] and attrs["schema_version"] == dataset.SCHEMA_VERSION
    assert len(attrs["sensor_names"]) == 19 and len(attrs["object_set"]["names"]) == 25
    assert attrs["config"]["seed"] == 3 and "stats" in attrs
    data = load_episodes(reference)
    assert np.bincount(data.object).tolist() == [4] * 25
    assert np.isfinite(data.touch).all() and data.touch.any()


def test_worker_count_invariance(reference, tmp_path):
    other = tmp_path / "one.zarr"
    generate(SMALL, other, RunOptions(workers=1), show_progress=False)
    a, b = _arrays(reference), _arrays(other)
    for name in dataset.ARRAYS:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_complete_store_is_not_overwritten_silently(reference, tmp_path):
    with pytest.raises(StoreError, match="--overwrite"):
        generate(SMALL, reference, RunOptions(workers=2), show_progress=False)
    other = tmp_path / "o.zarr"
    generate(GenerateConfig(episodes_per_object=2, steps=40, unit_size=2), other,
             show_progress=False)
    generate(SMALL, other, overwrite=True, show_progress=False)
    np.testing.assert_array_equal(_arrays(other)["touch"], _arrays(reference)["touch"])


def test_killed_run_resumes_to_the_same_store(reference, tmp_path, kill_generate):
    path = tmp_path / "killed.zarr"
    cmd = [sys.executable, "-m", "darkdrawer.cli", "generate", "--episodes-per-object", "4",
           "--steps", "40", "--seed", "3", "--out", str(path), "--workers", "2",
           "--unit-size", "2"]
    kill_generate(cmd, path, 10)
    report = inspect_store(path)
    assert not report["ok"] and any("incomplete" in p for p in report["problems"])
    with pytest.raises(StoreError, match="not finished"):
        load_episodes(path)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    a, b = _arrays(reference), _arrays(path)
    for name in dataset.ARRAYS:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert inspect_store(path)["ok"]


@pytest.mark.parametrize("where", ["folder", "memory://leased/a.zarr"])
def test_second_writer_is_refused(tmp_path, where):
    """A local store's lock file and a remote store's lease both refuse a second driver."""
    path = tmp_path / "locked.zarr" if where == "folder" else where
    holder = location.lock(path)
    try:
        with pytest.raises(StoreError, match="another darkdrawer process"):
            generate(SMALL, path, show_progress=False)
    finally:
        holder.close()
    location.lock(path).close()  # released: the next driver takes it


def test_unstable_episodes_are_detected():
    touch = np.zeros((3, 5, 19), np.float32)
    state = np.zeros((3, 5, 4))
    state[:, :, 0] = np.arange(1, 6) * 0.01
    touch[1, 2, 3] = np.nan
    touch[2, 1, 0] = 5000.0
    problems = episode_problems(touch, state, 0.01, max_force=1000.0)
    assert problems[0] == "" and "non-finite" in problems[1] and "beyond" in problems[2]
    state[0, 3, 0] = 0.0  # MuJoCo reset the data mid-episode
    assert "reset" in episode_problems(touch, state, 0.01)[0]


def test_unstable_episodes_are_resimulated_and_recorded(tmp_path):
    """A force bound that some real episodes break: they are re-simulated with new seeds."""
    import trimesh

    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((0.07, 0.04, 0.05)).export(folder / "block.stl")
    base = GenerateConfig(object_set=f"folder:{folder}", episodes_per_object=8, steps=40,
                          unit_size=4)
    generate(base, tmp_path / "free.zarr", show_progress=False)
    peaks = _arrays(tmp_path / "free.zarr")["touch"].max(axis=(1, 2))
    bound = float(np.quantile(peaks, 0.75))
    cfg = GenerateConfig(**{**base.__dict__, "max_force": bound})
    generate(cfg, tmp_path / "bounded.zarr", show_progress=False)
    data = _arrays(tmp_path / "bounded.zarr")
    redone = data["attempts"] > 1
    assert redone.any() and not redone.all()
    assert data["touch"].max() <= bound and np.isfinite(data["touch"]).all()
    np.testing.assert_array_equal(data["touch"][~redone],
                                  _arrays(tmp_path / "free.zarr")["touch"][~redone])
    attrs = zarr.open_group(str(tmp_path / "bounded.zarr")).attrs
    assert attrs["resimulated_episodes"] == int(redone.sum())


def test_episodes_that_stay_unstable_fail_clearly(tmp_path):
    cfg = GenerateConfig(episodes_per_object=2, steps=40, unit_size=2, max_force=1e-9)
    with pytest.raises(StoreError, match="unstable after"):
        generate(cfg, tmp_path / "never.zarr", show_progress=False)


def test_damaged_store_is_reported(reference, tmp_path):
    import shutil

    damaged = tmp_path / "damaged.zarr"
    shutil.copytree(reference, damaged)
    chunk = next(p for p in sorted((damaged / "touch" / "c").rglob("*")) if p.is_file())
    chunk.write_bytes(chunk.read_bytes()[:20])
    report = inspect_store(damaged)
    assert not report["ok"] and any("unreadable chunk" in p for p in report["problems"])
    truncated = tmp_path / "truncated.zarr"
    shutil.copytree(reference, truncated)
    shutil.rmtree(truncated / "image")
    report = inspect_store(truncated)
    assert not report["ok"] and any("image" in p for p in report["problems"])
    assert not inspect_store(tmp_path / "nothing")["ok"]


def test_free_drawer_scene_store_is_valid_faithful_and_worker_invariant(tmp_path):
    """The drawer-free scene: a store that inspect accepts, its scene recorded, each episode
    exactly the agent's free-mode visit for the stored seed, whatever the number of workers."""
    from darkdrawer.drawer.episodes import draw_placement, free_episode
    from darkdrawer.objects import load_object_set

    cfg = GenerateConfig(episodes_per_object=1, steps=60, seed=2, unit_size=5,
                         scene="drawer-free")
    one, two = (generate(cfg, tmp_path / f"{w}.zarr", RunOptions(workers=w), show_progress=False)
                for w in (1, 2))
    a, b = _arrays(one), _arrays(two)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    report = inspect_store(one)
    assert report["ok"], report["problems"]
    assert zarr.open_group(str(one), mode="r").attrs["scene"] == "drawer-free"
    obj = load_object_set("default").objects[7]
    placement = draw_placement(np.random.default_rng(a["seed"][7]))
    touch, pose, stable = free_episode(obj, *placement, steps=60)
    assert stable and np.array_equal(a["touch"][7], touch) and np.allclose(a["pose"][7], pose)
    assert (a["touch"].sum(axis=(1, 2)) > 0).mean() > 0.5  # most objects are felt


def test_bad_config_is_refused(tmp_path):
    for bad in (GenerateConfig(episodes_per_object=0), GenerateConfig(rotation="y"),
                GenerateConfig(steps=3), GenerateConfig(scene="floating")):
        with pytest.raises(ValueError):
            generate(bad, tmp_path / "bad.zarr", show_progress=False)
    assert not Path(tmp_path / "bad.zarr").exists()


def _copy(reference, tmp_path):
    import shutil

    path = tmp_path / "copy.zarr"
    shutil.copytree(reference, path)
    return path


def test_a_lost_chunk_is_named_refused_and_repaired(reference, tmp_path):
    path = _copy(reference, tmp_path)
    (path / "touch" / "c" / "3" / "0" / "0").unlink()  # read back, it would be zeros
    report = inspect_store(path)
    assert not report["ok"] and report["problems"] == ["touch/c/3/0/0: chunk missing"]
    with pytest.raises(StoreError, match="touch/c/3/0/0: chunk missing"):
        load_episodes(path)
    with pytest.warns(dataset.StoreWarning, match="not verified"):
        assert not load_episodes(path, verify=False).touch[6:8].any()
    generate(SMALL, path, repair=True, show_progress=False)
    assert inspect_store(path)["ok"]
    a, b = _arrays(reference), _arrays(path)
    for name in dataset.ARRAYS:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_an_altered_chunk_is_named(reference, tmp_path):
    path = _copy(reference, tmp_path)
    chunk = path / "pose" / "c" / "7" / "0"
    raw = bytearray(chunk.read_bytes())
    raw[-1] ^= 0xFF
    chunk.write_bytes(bytes(raw))
    assert inspect_store(path)["problems"] == [
        "pose/c/7/0: chunk altered (its checksum differs)"]
    with pytest.raises(StoreError, match="pose/c/7/0"):
        load_episodes(path)


def test_a_store_on_a_url_round_trips(reference):
    url = "memory://round-trip/small.zarr"
    generate(SMALL, url, RunOptions(workers=2), show_progress=False)
    assert inspect_store(url)["ok"]
    a, b = load_episodes(reference), load_episodes(url)
    np.testing.assert_array_equal(a.touch, b.touch)
    np.testing.assert_array_equal(a.image, b.image)
    assert zarr.open_group(url, mode="r")["checksum"][:].tolist() == \
        zarr.open_group(str(reference), mode="r")["checksum"][:].tolist()


def test_the_ray_executor_without_ray_is_one_clear_line(monkeypatch, capsys):
    from darkdrawer.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    assert main(["generate", "--episodes-per-object", "1", "--out", "memory://x.zarr",
                 "--executor", "ray"]) == 2
    assert 'pip install "darkdrawer[ray]"' in capsys.readouterr().err


def test_a_url_whose_filesystem_is_not_installed_is_one_clear_line(monkeypatch, capsys):
    import fsspec

    from darkdrawer.cli import main

    def missing(url, **kwargs):
        raise ImportError("Install s3fs to access S3")

    monkeypatch.setattr(fsspec.core, "url_to_fs", missing)
    assert main(["inspect", "s3://bucket/x.zarr"]) == 1
    assert main(["train", "--data", "s3://bucket/x.zarr", "--out", "unused"]) == 2
    assert 'pip install "darkdrawer[cloud]"' in capsys.readouterr().err


def test_a_stale_remote_lease_is_taken_over(monkeypatch):
    """A driver killed without releasing its lease: once the lease is older than its time to
    live, the next driver takes it."""
    url = "memory://stale/a.zarr"
    dead = location.lock(url)
    dead.stop.set()  # the driver is gone: no more renewals
    with pytest.raises(StoreError, match="another darkdrawer process"):
        location.lock(url)
    monkeypatch.setattr(location, "LEASE_TTL_S", 0.0)
    location.lock(url).close()
