"""Dataset generation: deterministic, worker-invariant, resumable after kill -9, never NaN."""

import shutil
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
import zarr
from zarr.codecs import GzipCodec

from darkdrawer.dataset import integrity, location, writer
from darkdrawer.dataset import store as dataset
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import episode_problems, generate
from darkdrawer.dataset.lifecycle import open_for_writing
from darkdrawer.dataset.store import StoreError, load_episodes
from darkdrawer.dataset.validate import inspect_store
from darkdrawer.objects import load_object_set
from darkdrawer.options import RunOptions
from darkdrawer.sim import hand

SMALL = GenerateConfig(episodes_per_object=2, steps=40, seed=3, unit_size=2)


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
    assert root["touch"].shape == (50, 40, 19) and root["touch"].dtype == np.float32
    assert root["image"].shape == (50, 64, 64) and root["image"].dtype == np.uint8
    assert root["pose"].shape == (50, 4)
    attrs = root.attrs
    assert attrs["complete"] and attrs["schema_version"] == dataset.SCHEMA_VERSION
    assert attrs["sensor_names"] == list(hand.TOUCH_SENSORS)
    assert attrs["object_set"]["names"] == load_object_set("default").names
    # the paper's routine and the centre's aim are left out of the recorded config: the same
    # bytes as before either had a name; the routine's own entry names it
    assert attrs["config"] == {k: v for k, v in asdict(SMALL).items()
                               if k not in ("routine", "aim")}
    assert attrs["routine"]["name"] == "palpate-grasp" == load_episodes(reference).routine
    data = load_episodes(reference)
    raw = _arrays(reference)
    for name in ("touch", "image", "pose", "seed"):
        np.testing.assert_array_equal(getattr(data, name), raw[name], err_msg=name)
    assert np.bincount(data.object).tolist() == [2] * 25
    assert np.isfinite(data.touch).all()
    mean = data.touch.mean(axis=1, dtype=np.float64)  # the statistics are of these, exactly
    assert attrs["stats"] == {"mean_touch_mean": mean.mean(0).tolist(),
                              "mean_touch_std": mean.std(0).tolist(),
                              "mean_touch_max": mean.max(0).tolist(),
                              "touched_fraction": (mean > 1e-6).mean(0).tolist()}


def test_generation_writes_each_chunk_as_zarr_would(tmp_path):
    """Generation encodes its chunks itself: each is byte for byte what zarr stores for the
    same values, in a full chunk and in an edge chunk, so that a store reads with zarr alone
    and its checksums digest what zarr would have written."""
    cfg = replace(SMALL, episodes_per_object=1, unit_size=3)  # 25 episodes: the last chunk 1
    root = open_for_writing(tmp_path / "s.zarr", cfg, load_object_set("default"), False)
    opened, rng = writer.Opened(root), np.random.default_rng(0)
    for name in writer.WRITTEN:
        arr = root[name]
        for unit in (0, arr.cdata_shape[0] - 1):
            rows = slice(unit * arr.chunks[0], min((unit + 1) * arr.chunks[0], arr.shape[0]))
            shape = (rows.stop - rows.start, *arr.shape[1:])
            values = (np.ones(shape, bool) if arr.dtype == bool else  # never the fill value:
                      (1 + rng.random(shape) * 200).astype(arr.dtype))  # zarr writes them
            arr[rows] = values
            assert integrity.read_chunk(arr, unit) == opened.codecs[name].encode(values), name
    other = zarr.open_group(str(tmp_path / "gzip.zarr"), mode="w", zarr_format=3)
    other.create_array("touch", shape=(4,), dtype="float32", compressors=GzipCodec())
    with pytest.raises(StoreError, match="touch: chunks encoded as .*Gzip"):
        writer.ChunkCodec(other["touch"])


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
    generate(GenerateConfig(episodes_per_object=1, steps=40, unit_size=2), other,
             show_progress=False)
    generate(SMALL, other, overwrite=True, show_progress=False)
    np.testing.assert_array_equal(_arrays(other)["touch"], _arrays(reference)["touch"])


def test_killed_run_resumes_to_the_same_store(reference, tmp_path, kill_generate):
    path = tmp_path / "killed.zarr"
    cmd = [sys.executable, "-m", "darkdrawer.cli", "generate", "--episodes-per-object", "2",
           "--steps", "40", "--seed", "3", "--out", str(path), "--workers", "2",
           "--unit-size", "2"]
    kill_generate(cmd, path, 8)
    todo = np.flatnonzero(~zarr.open_group(str(path), mode="r")["done"][:])
    assert inspect_store(path)["problems"][0] == (
        f"incomplete: {integrity.units_text(todo)} not done ({len(todo)} of 25) (rerun the "
        "same `darkdrawer generate` command to resume)")
    with pytest.raises(StoreError, match="not finished"):
        load_episodes(path)
    from darkdrawer.cli import main

    assert main(cmd[3:]) == 0  # the same command again (in this process: no interpreter start)
    a, b = _arrays(reference), _arrays(path)
    for name in dataset.ARRAYS:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert inspect_store(path)["problems"] == []


def test_units_are_named_in_runs():
    assert integrity.units_text([3]) == "unit 3"
    assert integrity.units_text([8, 0, 1, 2, 5, 7]) == "units 0-2, 5, 7-8"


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
    assert problems == ["", "non-finite values", "touch force 5000 N beyond 1000 N"]
    state[0, 3, 0] = 0.0  # MuJoCo reset the data mid-episode
    assert episode_problems(touch, state, 0.01)[0] == \
        "MuJoCo reset the simulation (instability warning)"


def test_unstable_episodes_are_resimulated_and_recorded(tmp_path):
    """A force bound that some real episodes break: they are re-simulated with new seeds."""
    import trimesh

    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((0.07, 0.04, 0.05)).export(folder / "block.stl")
    base = GenerateConfig(object_set=f"folder:{folder}", episodes_per_object=8, steps=40,
                          unit_size=4)
    generate(base, tmp_path / "free.zarr", show_progress=False)
    free = _arrays(tmp_path / "free.zarr")
    assert (free["attempts"] == 1).all()  # unbounded, every episode is its first simulation
    peaks = free["touch"].max(axis=(1, 2))
    bound = float(np.quantile(peaks, 0.75))
    cfg = GenerateConfig(**{**base.__dict__, "max_force": bound})
    generate(cfg, tmp_path / "bounded.zarr", show_progress=False)
    data = _arrays(tmp_path / "bounded.zarr")
    redone = data["attempts"] > 1
    np.testing.assert_array_equal(redone, peaks > bound)  # exactly those over the bound
    assert redone.sum() == 2  # of 8: the quantile leaves a quarter over it
    assert data["touch"].max() <= bound and np.isfinite(data["touch"]).all()
    np.testing.assert_array_equal(data["touch"][~redone], free["touch"][~redone])
    attrs = zarr.open_group(str(tmp_path / "bounded.zarr")).attrs
    assert attrs["resimulated_episodes"] == int(redone.sum())


def test_episodes_that_stay_unstable_fail_clearly(tmp_path):
    cfg = GenerateConfig(episodes_per_object=2, steps=40, unit_size=2, max_force=1e-9)
    with pytest.raises(StoreError, match="unstable after"):
        generate(cfg, tmp_path / "never.zarr", show_progress=False)


def test_damaged_store_is_reported(reference, tmp_path):
    damaged = tmp_path / "damaged.zarr"
    shutil.copytree(reference, damaged)
    chunk = next(p for p in sorted((damaged / "touch" / "c").rglob("*")) if p.is_file())
    chunk.write_bytes(chunk.read_bytes()[:20])
    problems = inspect_store(damaged)["problems"]
    assert problems[0] == "touch/c/0/0/0: chunk altered (its checksum differs)"
    assert problems[1].startswith("touch[0:2]: unreadable chunk (") and len(problems) == 2
    truncated = tmp_path / "truncated.zarr"
    shutil.copytree(reference, truncated)
    shutil.rmtree(truncated / "image")
    assert inspect_store(truncated)["problems"] == ["array 'image' is missing"]
    (problem,) = inspect_store(tmp_path / "nothing")["problems"]
    assert problem.startswith("not a readable Zarr store (") and str(tmp_path) in problem


def test_free_drawer_scene_store_is_valid_faithful_and_worker_invariant(tmp_path):
    """The drawer-free scene: a store that inspect accepts, its scene recorded, each episode
    exactly the agent's free-mode visit for the stored seed, whatever the number of workers."""
    from darkdrawer.drawer.episodes import draw_placement, free_episode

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
    assert stable and np.array_equal(a["touch"][7], touch) and np.array_equal(a["pose"][7], pose)
    # measured: 17 of the 25 objects felt (seed 2, 60 steps); the floor: most are
    assert (a["touch"].sum(axis=(1, 2)) > 0).sum() > 12


@pytest.mark.parametrize("aim", ["felt", pytest.param("hand", marks=pytest.mark.heavy)])
def test_an_aim_is_recorded_and_explored_with(tmp_path, aim):
    """A drawer-free store explored about where the claw felt each object (or in hand) records
    its aim, and so does a model trained on it, so that the drawer's agent aims as it did; its
    episodes are the agent's visit for the stored seed: the same seeds as the centre's store,
    touched otherwise. A store of the centre's aim records none (as before aims)."""
    from types import SimpleNamespace

    from darkdrawer.drawer import policy_for
    from darkdrawer.drawer.episodes import draw_placement, free_episode
    from darkdrawer.methods.training import checkpoint_meta

    cfg = GenerateConfig(object_set="shapes:3", episodes_per_object=1, steps=60, seed=2,
                         unit_size=2, scene="drawer-free")
    centre, aimed = (generate(c, tmp_path / f"{c.aim}.zarr", RunOptions(workers=1),
                              show_progress=False) for c in (cfg, replace(cfg, aim=aim)))
    assert "aim" not in zarr.open_group(str(centre), mode="r").attrs["config"]
    assert zarr.open_group(str(aimed), mode="r").attrs["config"]["aim"] == aim
    a, b = load_episodes(centre), load_episodes(aimed)
    assert (a.aim, b.aim) == ("centre", aim)
    assert np.array_equal(a.seed, b.seed) and not np.array_equal(a.touch, b.touch)
    obj = load_object_set("shapes:3").objects[1]
    touch = free_episode(obj, *draw_placement(np.random.default_rng(b.seed[1])), steps=60,
                         aim=aim)[0]
    np.testing.assert_array_equal(b.touch[1], touch)  # object 1's episode, touched
    assert touch.sum() > 0
    model = SimpleNamespace(checkpoint=checkpoint_meta(b))
    assert (model.checkpoint["aim"], policy_for("free", model).aim) == (aim, aim)


def test_bad_config_is_refused(tmp_path):
    for bad, field in ((GenerateConfig(episodes_per_object=0), "episodes_per_object"),
                       (GenerateConfig(rotation="y"), "rotation"),
                       (GenerateConfig(steps=3), "steps"),
                       (GenerateConfig(scene="floating"), "scene"),
                       (GenerateConfig(unit_size=0), "unit_size"),
                       (GenerateConfig(max_force=0.0), "max_force"),
                       (GenerateConfig(routine="spiral"), "routine"),
                       (GenerateConfig(routine="palpate-grasp-turns", scene="drawer-free"),
                        "routine"),
                       (GenerateConfig(aim="felt"), "aim"),
                       (GenerateConfig(aim="upside", scene="drawer-free"), "aim")):
        with pytest.raises(ValueError, match=f"^{field} must be"):
            generate(bad, tmp_path / "bad.zarr", show_progress=False)
    assert not Path(tmp_path / "bad.zarr").exists()


def _copy(reference, tmp_path):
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


def _lose_unit(path, unit: int) -> None:
    """Delete ``unit``'s done flag together with every chunk of its data, as a lost upload."""
    root = zarr.open_group(str(path), mode="r")
    for name in (*dataset.ARRAYS, "done"):
        (path / name / integrity.chunk_key(root[name], unit)).unlink()


def _unmark_unit(path, unit: int) -> None:
    """Write ``unit``'s done flag false, its chunk kept on disk, its data intact."""
    with zarr.config.set({"array.write_empty_chunks": True}):
        zarr.open_group(str(path), mode="r+")["done"][unit] = False
    assert (path / "done" / "c" / str(unit)).is_file()


def _drop_checksums(path) -> None:
    """Delete the store's ``checksum`` array, as a store of an older darkdrawer."""
    shutil.rmtree(path / integrity.CHECKSUM)


# damage, unit it hits (None: none), what the refusal and inspect say
DAMAGES = {
    "done flag lost with its unit's data": (lambda p: _lose_unit(p, 3), 3, "unit 3 not done"),
    "done flag false": (lambda p: _unmark_unit(p, 5), None, "unit 5 not done"),
    "checksum array deleted": (_drop_checksums, None, "no chunk checksums"),
}


def _loaders():
    """Every reader of a store's arrays, as (path, verify) -> EpisodeData."""
    from darkdrawer import pipeline

    return {
        "load_episodes": lambda p, v: load_episodes(p, verify=v),
        "reproduce's ensure_dataset": lambda p, v: pipeline.ensure_dataset(
            SMALL, p, RunOptions(verify=v), progress=False),
        "--novel-data's novel_pool": lambda p, v: pipeline.novel_pool(
            novel_data=p, options=RunOptions(verify=v))[0],
    }


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_an_unverifiable_store_is_refused_by_every_loader_unless_told_to_skip(
        reference, tmp_path, damage):
    """A unit not done (its flag false, or lost with its data) or no checksums: refused,
    named, with the way out; verify=False reads it with a warning saying what is unchecked."""
    hurt, lost, finding = DAMAGES[damage]
    path = _copy(reference, tmp_path)
    hurt(path)
    expected = _arrays(reference)
    if lost is not None:  # a lost chunk reads as its fill value: zeros, object 0
        for name in dataset.ARRAYS:
            expected[name][2 * lost:2 * lost + 2] = 0
    for name, loader in _loaders().items():
        with pytest.raises(StoreError, match=f"{path}: .*{finding}.*--skip-verify"):
            loader(path, True)
        with pytest.warns(dataset.StoreWarning, match=f"not verified.*{finding}"):
            data = loader(path, False)
        for array in ("touch", "image", "pose", "seed"):
            np.testing.assert_array_equal(getattr(data, array), expected[array],
                                          err_msg=f"{name}: {array}")
        np.testing.assert_array_equal(data.object, expected["object"], err_msg=name)
    report = inspect_store(path)
    assert not report["ok"] and [p for p in report["problems"] if finding in p], report
    if damage == "checksum array deleted":  # the way out the refusal names is --overwrite
        with pytest.raises(StoreError, match="nothing to repair against"):
            generate(SMALL, path, repair=True, show_progress=False)
        return
    generate(SMALL, path, repair=True, show_progress=False)  # the way out the refusal names
    assert inspect_store(path)["problems"] == []
    repaired = _arrays(path)
    for name, values in _arrays(reference).items():
        np.testing.assert_array_equal(repaired[name], values, err_msg=name)


def test_a_done_unit_without_its_checksums_is_named(reference, tmp_path):
    path = _copy(reference, tmp_path)
    (path / integrity.CHECKSUM / "c" / "4" / "0").unlink()
    problem = "checksum/c/4/0: the checksums of unit 4 are missing"
    assert inspect_store(path)["problems"] == [problem]
    with pytest.raises(StoreError, match=problem):
        load_episodes(path)


@pytest.mark.parametrize("command", ["train", "evaluate", "reproduce"])
def test_the_commands_refuse_a_store_with_a_unit_not_done(reference, tmp_path, capsys,
                                                          command):
    from darkdrawer.cli import main

    path = _copy(reference, tmp_path)
    _lose_unit(path, 3)
    extra = {"train": ["--out", str(tmp_path / "c")],
             "evaluate": ["--checkpoint", str(tmp_path / "none")],
             "reproduce": ["--out", str(tmp_path / "r"), "--quick"]}[command]
    assert main([command, "--data", str(path), *extra]) == 2
    err = capsys.readouterr().err
    assert "unit 3 not done" in err and "--skip-verify" in err, err


def test_an_unfinished_store_is_still_resumed_by_reproduce(reference, tmp_path):
    """The loaders' refusal of units not done leaves generation's resume path as it was."""
    from darkdrawer import pipeline

    path = _copy(reference, tmp_path)
    _lose_unit(path, 3)
    zarr.open_group(str(path), mode="r+").attrs["complete"] = False
    data = pipeline.ensure_dataset(SMALL, path, progress=False)
    np.testing.assert_array_equal(data.touch, load_episodes(reference).touch)
    assert inspect_store(path)["problems"] == []


def test_inspect_grid_shows_each_objects_first_images_in_its_row(reference, tmp_path, capsys):
    from PIL import Image

    from darkdrawer.cli import main

    out = tmp_path / "grid.png"
    assert main(["inspect", str(reference), "--grid", str(out), "--json"]) == 0
    assert capsys.readouterr().out.count(str(out)) == 1
    grid = np.asarray(Image.open(out))
    images = zarr.open_group(str(reference), mode="r")["image"][:]
    e = SMALL.episodes_per_object  # 2 columns: fewer episodes than the grid's 6 examples
    assert grid.shape == (64 * 25, 64 * e)
    for i in (0, 12, 24):
        np.testing.assert_array_equal(grid[64 * i:64 * (i + 1)],
                                      np.concatenate(list(images[i * e:(i + 1) * e]), axis=1))


def test_a_named_routine_is_recorded_and_explored_with(reference, tmp_path):
    """A store of another routine names it, and its episodes are the same episodes (the same
    seeds, so the same poses) touched the same way until the routines part, then otherwise;
    its export carries that routine's actions (the drawer's agent explores with it:
    tests/test_methods.py)."""
    from darkdrawer.dataset.export import export_store
    from darkdrawer.lerobot import read_frames
    from darkdrawer.sim import routine

    turns = replace(SMALL, routine="palpate-grasp-turns")
    path = generate(turns, tmp_path / "turns.zarr", RunOptions(workers=2), show_progress=False)
    attrs = zarr.open_group(str(path), mode="r").attrs
    assert attrs["config"]["routine"] == attrs["routine"]["name"] == "palpate-grasp-turns"
    assert attrs["routine"]["phases"] == [list(b) for b in routine.phase_bounds(
        40, routine.named(turns.routine))]
    paper, other = load_episodes(reference), load_episodes(path)
    assert other.routine == "palpate-grasp-turns"
    np.testing.assert_array_equal(paper.pose, other.pose)
    start = dict((n, a) for n, a, _ in attrs["routine"]["phases"])["grasp_pronate"]
    np.testing.assert_array_equal(routine.controls(40)[:start],
                                  routine.controls(40, routine.named(turns.routine))[:start])
    np.testing.assert_array_equal(paper.touch[:, :start], other.touch[:, :start])
    assert not np.array_equal(paper.touch[:, start:], other.touch[:, start:])
    frames = read_frames(export_store(path, tmp_path / "lr", progress=False))
    np.testing.assert_array_equal(frames["action"][:40],
                                  routine.controls(40, routine.named(turns.routine)))
