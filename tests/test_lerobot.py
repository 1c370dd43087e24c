"""Datasets in LeRobot's format: drawer demonstrations and exploration stores.

The recorded episode is checked against the env itself (the recorded actions replayed from
the same reset give the recorded observations, the features are the env's spaces, the fps its
control rate), the export against its store. Where LeRobot's own LeRobotDataset can be
imported (``scripts/lerobot-check.sh`` builds such a venv), the last test loads both with it.
"""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from darkdrawer import drawer, lerobot
from darkdrawer.artefacts import OutputError
from darkdrawer.dataset import export
from darkdrawer.dataset.export import export_store
from darkdrawer.dataset.store import load_episodes
from darkdrawer.drawer import recording
from darkdrawer.drawer.trial import query_images, sample_trial, split_objects
from darkdrawer.objects import load_object_set
from darkdrawer.sim import routine


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One clamped drawer of p = 2 recorded by `record`'s code (one grasp), the run's result
    and the recording's frames (read once)."""
    root = tmp_path_factory.mktemp("lerobot") / "drawer"
    objects = load_object_set("default")
    result = drawer.retrieve(objects, p=2, trials=1, seed=4, progress=False, record=str(root),
                             policy=drawer.policy_for("clamped", attempts=1))
    return root, result, lerobot.read_frames(root)


def test_a_recorded_episode_is_the_env_replayed(recorded):
    """The recorded actions, replayed in DrawerRetrieval-v0 from the same drawer, give every
    recorded observation (touch, joints) and reward; the last frame ends the episode (the env's
    end or the agent's stop) with the trial's success."""
    _, result, frames = recorded
    pool = split_objects(load_object_set("default"), "novel", None)
    trial = sample_trial(pool.names, 2, np.random.default_rng([4, 0]), None)
    query = query_images(pool, [trial])[0]
    env = drawer.DrawerRetrievalEnv(pool, split="all", p=None)
    obs, _ = env.reset(options={"trial": trial, "query": query})
    n = len(frames["action"])
    assert n == result["decisions"][0]["sim_steps"] > 1000
    seen = {"touch": [], "qpos": [], "reward": [], "done": []}
    for t in range(n):
        seen["touch"].append(obs["touch"])
        seen["qpos"].append(obs["qpos"])
        obs, reward, terminated, truncated, _ = env.step(frames["action"][t])
        seen["reward"].append(reward)
        seen["done"].append(terminated or truncated or t == n - 1)
    np.testing.assert_array_equal(frames["observation.touch"], np.stack(seen["touch"]))
    np.testing.assert_array_equal(frames["observation.state"], np.stack(seen["qpos"]))
    np.testing.assert_array_equal(frames["next.reward"][:, 0], seen["reward"])
    np.testing.assert_array_equal(frames["next.done"][:, 0], seen["done"])
    assert frames["next.success"][-1, 0] == env.outcome()["success"] \
        == result["decisions"][0]["success"]
    assert not frames["next.success"][:-1].any()
    np.testing.assert_array_equal(frames["observation.images.query"],
                                  np.broadcast_to(query, (n, *query.shape)))
    np.testing.assert_array_equal(frames["frame_index"][:, 0], np.arange(n))


def test_a_recordings_features_are_the_envs_spaces(recorded):
    """info.json: v3.0, the env's control rate, and each feature's shape that of the env's space
    (the image as LeRobot's three channels), names in the env's order; one task; stats whole."""
    root, _, frames = recorded
    info = json.loads((root / "meta" / "info.json").read_text())
    env = drawer.DrawerRetrievalEnv(p=2)
    env.reset(seed=0)
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 1
    assert info["fps"] == round(1 / env.drawer.model.opt.timestep) == 100  # a frame a step
    features = info["features"]
    assert features["observation.touch"]["shape"] == list(env.observation_space["touch"].shape)
    assert features["observation.state"]["shape"] == list(env.observation_space["qpos"].shape)
    assert features["action"]["shape"] == list(env.action_space.shape)
    assert features["observation.images.query"]["shape"] == [64, 64, 3]
    assert features["observation.state"]["names"][-3:] == ["slide_x", "slide_y", "slide_z"]
    stats = json.loads((root / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["observation.touch"]["mean"],
                               frames["observation.touch"].mean(axis=0), rtol=1e-5, atol=1e-7)
    assert stats["observation.touch"]["count"] == [len(frames["action"])]
    about = json.loads((root / "meta" / "darkdrawer.json").read_text())
    assert about["kind"] == "drawer" and len(about["episodes"][0]["objects"]) == 2


@pytest.mark.heavy
def test_a_recording_is_the_same_for_any_number_of_workers(tmp_path):
    """Two drawers recorded by two worker processes and in this one: the same frames."""
    from darkdrawer.options import RunOptions

    objects = load_object_set("default")
    frames = []
    for workers in (1, 2):
        root = tmp_path / f"w{workers}"
        drawer.retrieve(objects, p=2, trials=2, seed=5, progress=False, record=str(root),
                        options=RunOptions(workers=workers))
        frames.append(lerobot.read_frames(root))
    assert frames[0].keys() == frames[1].keys()
    for key in frames[0]:
        np.testing.assert_array_equal(frames[0][key], frames[1][key])
    assert frames[0]["episode_index"][-1, 0] == 1


def test_export_holds_every_stored_episode(tmp_path, make_data, write_store):
    """An exploration store exported: one episode per stored episode, its touch and image
    exactly, its object's index, and the routine's actions (the fixed scene's)."""
    store = tmp_path / "s.zarr"
    write_store(store, make_data(n_objects=3, n_train=2, episodes=2, steps=20))
    out = export_store(store, tmp_path / "lr", progress=False)
    data = load_episodes(store)
    frames = lerobot.read_frames(out)
    n, steps = data.touch.shape[:2]
    np.testing.assert_array_equal(frames["observation.touch"].reshape(n, steps, 19), data.touch)
    np.testing.assert_array_equal(frames["observation.images.object"][::steps], data.image)
    np.testing.assert_array_equal(frames["object_index"][::steps, 0], data.object)
    np.testing.assert_array_equal(frames["action"][:steps], routine.controls(steps))
    with pytest.raises(OutputError, match="a LeRobot dataset is already there"):
        export_store(store, out, progress=False)


def test_an_overwrite_replaces_a_dataset_only_once_the_new_one_is_whole(tmp_path, make_data,
                                                                       write_store):
    """``--overwrite`` interrupted mid-write leaves the old dataset as it was; finished, the new
    one is in its place and nothing else is left beside it."""
    small, large = tmp_path / "small.zarr", tmp_path / "large.zarr"
    write_store(small, make_data(n_objects=2, n_train=1, episodes=1, steps=20))
    write_store(large, make_data(n_objects=3, n_train=2, episodes=2, steps=20))
    out = export_store(small, tmp_path / "lr", progress=False)
    before = lerobot.read_frames(out)
    interrupted = lerobot.LeRobotWriter(out, lerobot.FPS, export.exploration_features(
        load_episodes(large).sensor_names, None, 64), overwrite=True)
    del interrupted  # never closed: a run stopped before its end
    after = lerobot.read_frames(out)
    assert all(np.array_equal(before[k], after[k]) for k in before)
    export_store(large, out, overwrite=True, progress=False)
    assert len(lerobot.read_frames(out)["episode_index"]) == 6 * 20
    assert sorted(p.name for p in tmp_path.iterdir()) == ["large.zarr", "lr", "small.zarr"]


def test_aggregated_stats_equal_the_stats_of_all_frames():
    """Episode statistics combined (count, min, max, mean, std) equal those of all frames."""
    rng = np.random.default_rng(0)
    parts = [rng.normal(size=(k, 3)) for k in (5, 17, 40)]
    whole = lerobot.feature_stats(np.concatenate(parts))
    agg = lerobot.aggregate_stats([lerobot.feature_stats(p) for p in parts])
    for key in ("min", "max", "mean", "std", "count"):
        np.testing.assert_allclose(agg[key], whole[key], rtol=1e-12)


LOAD = """
import json, sys
from ledataset.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("darkdrawer/check", root=sys.argv[1])
last = ds[len(ds) - 1]
print(json.dumps({"fps": ds.fps, "frames": len(ds), "episodes": ds.num_episodes,
                  "task": last["task"],
                  "last": {k: v.tolist() for k, v in last.items() if hasattr(v, "tolist")}}))
"""


@pytest.mark.skipif(importlib.util.find_spec("ledataset") is None,
                    reason="LeRobot's dataset code is not installed (scripts/lerobot-check.sh)")
def test_lerobots_own_loader_reads_both(recorded, tmp_path, make_data, write_store):
    """LeRobot's LeRobotDataset, in a process of its own, loads the recording and an export:
    frames, episodes, fps, task and the last frame's values as written."""
    root, _ = recorded
    store = tmp_path / "s.zarr"
    write_store(store, make_data(n_objects=3, n_train=2, episodes=2, steps=20))
    for folder, task in ((root, recording.TASK),
                         (export_store(store, tmp_path / "lr", progress=False),
                          export.TASK)):
        ours = lerobot.read_frames(folder)
        info = json.loads((folder / "meta" / "info.json").read_text())
        got = json.loads(subprocess.run([sys.executable, "-c", LOAD, str(folder)], check=True,
                                        capture_output=True, text=True).stdout)
        assert (got["fps"], got["frames"], got["episodes"], got["task"]) == (
            100, len(ours["index"]), info["total_episodes"], task)
        for key, f in info["features"].items():
            value = np.asarray(got["last"][key])
            if f["dtype"] == "image":  # LeRobot gives (3, H, W) in [0, 1]
                np.testing.assert_allclose(value[0] * 255, ours[key][-1], atol=1e-3)
            else:  # float64 (the actions) comes out as torch's float32
                want = ours[key][-1].reshape(-1)
                np.testing.assert_array_equal(
                    value.reshape(-1), want.astype(np.float32) if want.dtype == np.float64
                    else want)


def test_record_refuses_a_folder_that_exists_and_keeps_it(tmp_path, capsys):
    """`darkdrawer record` into an existing folder: a clear error, exit status 2, and what was
    there is left as it was."""
    from darkdrawer.cli import main

    (tmp_path / "mine.txt").write_text("kept")
    assert main(["record", "--p", "2", "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "exists and is not a LeRobot dataset" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["mine.txt"]


def test_without_pyarrow_export_says_which_extra_to_install(tmp_path, make_data, write_store,
                                                           monkeypatch, capsys):
    """The core does not depend on pyarrow: without it, export fails with the install line
    (exit status 2) and writes nothing."""
    from darkdrawer.cli import main

    store = tmp_path / "s.zarr"
    write_store(store, make_data(n_objects=2, n_train=1, episodes=1, steps=20))
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow: ImportError
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    out = tmp_path / "lr"
    assert main(["export", str(store), "--format", "lerobot", "--out", str(out)]) == 2
    assert "pip install darkdrawer[lerobot]" in capsys.readouterr().err
    assert not out.exists()
