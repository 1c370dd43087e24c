"""Embedding methods beyond the paper: training, label-free contrastive, checkpoints, results."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from darkdrawer import evaluate, methods, models
from darkdrawer.dataset import EpisodeData
from darkdrawer.evaluate import ProtocolConfig, run
from darkdrawer.models import CheckpointError, load_checkpoint, save_checkpoint
from darkdrawer.report import format_tables, write_summary
from darkdrawer.reproduce import parse_methods
from darkdrawer.train import TrainConfig, checkpoint_meta

SENSORS = tuple(f"touch_{i}" for i in range(19))
EMBEDDING_METHODS = ("joint", "contrastive", "joint-sequence", "contrastive-sequence")


def make_data(n_objects=12, n_train=6, episodes=16, steps=30, seed=0) -> EpisodeData:
    """Discs of per-object size and brightness; touch a per-object profile rising over time."""
    rng = np.random.default_rng(seed)
    protos = rng.gamma(2.0, 1.0, (n_objects, 19))
    obj = np.repeat(np.arange(n_objects), episodes)
    yy, xx = np.mgrid[:64, :64] - 31.5
    radius = np.linspace(6, 28, n_objects)
    image = np.zeros((len(obj), 64, 64), np.uint8)
    for i, o in enumerate(obj):
        c = rng.normal(0, 2, 2)
        image[i][np.hypot(xx - c[0], yy - c[1]) <= radius[o]] = 80 + 12 * o
    ramp = np.linspace(0, 1, steps)
    touch = protos[obj][:, None, :] * ramp[None, :, None] + rng.normal(0, 0.2, (len(obj), steps,
                                                                               19))
    return EpisodeData(
        touch=np.maximum(touch, 0).astype(np.float32), image=image, object=obj,
        object_names=tuple(f"obj{i:02d}" for i in range(n_objects)),
        object_splits=tuple("train" if i < n_train else "novel" for i in range(n_objects)),
        sensor_names=SENSORS, object_set_hash="set-a", hand_hash="hand-a")


@pytest.fixture(scope="module")
def data():
    return make_data()


@pytest.fixture(scope="module")
def splits(data):
    return evaluate.paper_splits(data, seed=0)


def fast(name, **overrides):
    return methods.method_config(name, **{"epochs": 4, "batch_size": 16, "threads": 1,
                                          **overrides})


def _weights(*modules):
    return [v.clone() for m in modules for v in m.state_dict().values()]


def test_every_method_is_registered_for_train_and_reproduce():
    assert parse_methods("all") == ["paper", *EMBEDDING_METHODS]
    assert parse_methods("paper,contrastive") == ["paper", "contrastive"]
    assert set(EMBEDDING_METHODS) <= set(evaluate.METHODS) & set(models.MODELS)
    with pytest.raises(KeyError, match="contrastive"):
        parse_methods("paper,nope")
    with pytest.raises(ValueError, match="objective"):
        methods.method_config("joint", objective="supervised")


@pytest.mark.parametrize("name", EMBEDDING_METHODS)
def test_each_method_trains_and_its_loss_falls(data, splits, name):
    image_enc, touch_enc, hist = methods.train_method(name, data, splits["train"],
                                                      splits["val"], fast(name), progress=False)
    assert hist["epochs_run"] == 4 and len(hist["val_loss"]) == 4
    assert hist["train_loss"][-1] < 0.8 * hist["train_loss"][0], hist["train_loss"]
    emb = image_enc.embed(data.image[:5])
    assert emb.shape == (5, models.EMBED_DIM)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1, rtol=1e-5)
    assert touch_enc.embed(data.touch[:5]).shape == (5, models.EMBED_DIM)
    assert image_enc.predict_touch(data.image[:3]).shape == (3, 19)
    sequence = name.endswith("-sequence")
    assert isinstance(touch_enc, models.SequenceTouchEncoder) == sequence


class _NoLabels:
    """EpisodeData without labels: reading ``object`` fails the test."""

    def __init__(self, data):
        self._data = data

    def __getattr__(self, name):
        if name == "object":
            raise AssertionError("the contrastive method read the object labels")
        return getattr(self._data, name)


@pytest.mark.parametrize("name", ["contrastive", "contrastive-sequence"])
def test_contrastive_never_reads_labels(data, splits, name):
    cfg = fast(name, epochs=2)
    reference = _weights(*methods.train_method(name, data, splits["train"], splits["val"], cfg,
                                               progress=False)[:2])
    garbage = dataclasses.replace(data, object=np.random.default_rng(1).integers(
        0, 3, len(data)))
    for variant in (garbage, dataclasses.replace(data, object=None), _NoLabels(data)):
        got = _weights(*methods.train_method(name, variant, splits["train"], splits["val"], cfg,
                                             progress=False)[:2])
        assert all(torch.equal(a, b) for a, b in zip(reference, got, strict=True))
    with pytest.raises(ValueError, match="novel"):  # the joint method does read them
        methods.train_method("joint", data, np.flatnonzero(data.object >= 6), splits["val"],
                             fast("joint"), progress=False)


def test_same_seed_same_weights_other_seed_other_weights(data, splits):
    def weights(seed):
        return _weights(*methods.train_method("joint-sequence", data, splits["train"],
                                              splits["val"], fast("joint-sequence", epochs=1,
                                                                  seed=seed),
                                              progress=False)[:2])

    a, b, c = weights(0), weights(0), weights(1)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_bin_touch_averages_equal_spans():
    touch = np.arange(2 * 10 * 19, dtype=np.float32).reshape(2, 10, 19)
    binned = models.bin_touch(touch, 5)
    np.testing.assert_allclose(binned, touch.reshape(2, 5, 2, 19).mean(2))
    with pytest.raises(ValueError, match="bins"):
        models.bin_touch(touch, 11)


def test_checkpoint_names_its_method_and_refuses_another(tmp_path, data, splits):
    image_enc, touch_enc, _ = methods.train_method("contrastive", data, splits["train"],
                                                   splits["val"], fast("contrastive", epochs=1),
                                                   progress=False)
    meta = checkpoint_meta(data, TrainConfig())
    with pytest.raises(ValueError, match="name the method"):  # joint and contrastive share classes
        save_checkpoint(tmp_path, image_enc, touch_enc, meta)
    with pytest.raises(ValueError, match="SequenceTouchEncoder"):
        save_checkpoint(tmp_path, image_enc, touch_enc, meta, method="joint-sequence")
    save_checkpoint(tmp_path, image_enc, touch_enc, meta, method="contrastive")
    ckpt = load_checkpoint(tmp_path, expect_method="contrastive")
    assert ckpt.config["method"] == "contrastive"
    np.testing.assert_array_equal(ckpt.f1.embed(data.image[:4]), image_enc.embed(data.image[:4]))
    np.testing.assert_array_equal(ckpt.f2.embed(data.touch[:4]), touch_enc.embed(data.touch[:4]))
    with pytest.raises(CheckpointError, match="method='contrastive'.*'joint' was expected"):
        load_checkpoint(tmp_path, expect_method="joint")


@pytest.fixture(scope="module")
def method_runs(tmp_path_factory, data):
    out = tmp_path_factory.mktemp("methods")
    protocol = ProtocolConfig(n_trials=2, n_queries=200)
    pool = make_data(n_objects=9, n_train=6, episodes=8, seed=3)  # 3 other novel objects
    runs = {
        "paper": run(data, TrainConfig(f1_epochs=1, f2_epochs=2, threads=1), out / "paper",
                     method="paper", progress=False, protocol=protocol, train_set="tiny"),
        "contrastive": run(data, TrainConfig(threads=1), out / "contrastive",
                           method="contrastive", quick=True, progress=False, protocol=protocol,
                           train_set="tiny"),
        "pool": run(data, TrainConfig(threads=1), out / "pool", method="joint", quick=True,
                    progress=False, protocol=protocol, novel=pool, train_set="tiny",
                    novel_set="other"),
    }
    return out, runs


def test_results_gain_the_methods_schema(method_runs):
    out, runs = method_runs
    for label, results in runs.items():
        assert json.loads((out / label / "results.json").read_text()) == results
        assert (out / label / "report.md").exists()
        (name, row), = results["methods"].items()
        assert name == results["method"]
        assert set(row["table1"]) == {"ground_truth_haptics", "predicted_haptics"}
        assert row["train_set"] == "tiny" and row["n_train_objects"] == 6
        ps = ["2", "3"] if label == "pool" else ["2", "3", "5"]
        assert list(row["table3"]) == ps
        for p in ps:
            assert set(row["table3"][p]) >= {"raw", "embedded", "chance"}
            assert all(0 <= row["table3"][p][s][0] <= 1 for s in ("raw", "embedded"))
    pool = runs["pool"]["novel_pool"]
    assert pool["name"] == "other" and pool["separate_store"]
    assert pool["objects"] == ["obj06", "obj07", "obj08"] and pool["episodes_per_object"] == [8] * 3
    assert runs["contrastive"]["novel_pool"]["objects"] == [f"obj{i:02d}" for i in range(6, 12)]
    assert "## Methods" in (out / "contrastive" / "report.md").read_text()


def test_summary_compares_methods_beside_the_paper(method_runs, tmp_path):
    _, runs = method_runs
    summary = write_summary({k: runs[k] for k in ("paper", "contrastive")}, tmp_path)
    assert list(summary["methods"]) == ["paper", "contrastive"]
    assert json.loads((tmp_path / "results.json").read_text()) == summary
    assert set(summary["methods"]["contrastive"]) >= {"table1", "table3", "train_set"}
    report = (tmp_path / "report.md").read_text()
    for text in ("| paper |", "| contrastive |", "paper (published)", "65.9 ± 0.8%", "chance"):
        assert text in report
    assert "paper (published)" in format_tables(summary)


def test_pool_with_other_sensors_is_refused(data):
    other = dataclasses.replace(make_data(), hand_hash="hand-b")
    with pytest.raises(ValueError, match="hand"):
        evaluate.check_pool(data, other)


def _write_store(path, data):
    """A complete dataset store holding ``data`` (the schema load_episodes reads)."""
    import zarr

    from darkdrawer import dataset

    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    for name, array in (("touch", data.touch), ("image", data.image),
                        ("object", data.object.astype(np.int32)),
                        ("pose", np.tile([1.0, 0, 0, 0], (len(data), 1)))):
        root.create_array(name, shape=array.shape, dtype=array.dtype)[...] = array
    root.attrs.update({"schema": dataset.SCHEMA, "complete": True, "sensor_names":
                       list(data.sensor_names), "hand_hash": data.hand_hash,
                       "object_set": {"name": path.stem, "names": list(data.object_names),
                                      "splits": list(data.object_splits),
                                      "content_hash": data.object_set_hash}})
    return path


def test_cli_train_evaluate_and_reproduce_by_method(tmp_path, capsys):
    from darkdrawer import hand
    from darkdrawer.cli import main

    sensors = tuple(hand.TOUCH_SENSORS)
    store = _write_store(tmp_path / "tiny.zarr", dataclasses.replace(
        make_data(episodes=10), sensor_names=sensors))
    pool = _write_store(tmp_path / "pool.zarr", dataclasses.replace(
        make_data(n_objects=12, n_train=6, episodes=6, seed=5), sensor_names=sensors,
        object_set_hash="set-b"))
    ckpt = tmp_path / "ckpt"
    assert main(["train", "--method", "contrastive-sequence", "--quick", "--data", str(store),
                 "--out", str(ckpt)]) == 0
    assert json.loads((ckpt / "config.json").read_text())["method"] == "contrastive-sequence"
    assert main(["evaluate", "--quick", "--data", str(store), "--checkpoint", str(ckpt),
                 "--method", "joint"]) == 2
    assert "'joint' was expected" in capsys.readouterr().err
    assert main(["evaluate", "--quick", "--data", str(store), "--checkpoint", str(ckpt),
                 "--novel-data", str(pool), "--out", str(tmp_path / "eval.json")]) == 0
    result = json.loads((tmp_path / "eval.json").read_text())
    assert result["method"] == "contrastive-sequence" and result["novel_pool"]["name"] == "pool"
    assert set(result["table3"]) == {"2", "3", "5"}
    capsys.readouterr()
    out = tmp_path / "runs"
    assert main(["reproduce", "--quick", "--data", str(store), "--method", "contrastive,joint",
                 "--out", str(out)]) == 0
    assert "paper (published)" in capsys.readouterr().out
    summary = json.loads((out / "results.json").read_text())
    assert list(summary["methods"]) == ["contrastive", "joint"]
    assert summary["methods"]["joint"]["train_set"] == "tiny"
    assert (out / "joint" / "checkpoint" / "config.json").exists()
    assert (out / "contrastive" / "report.md").exists() and (out / "report.md").exists()


def test_reproduce_with_a_folder_as_the_novel_pool(tmp_path, monkeypatch):
    import trimesh

    from darkdrawer import hand
    from darkdrawer.reproduce import reproduce

    monkeypatch.chdir(tmp_path)  # the pool's store goes to data/ here
    monkeypatch.setenv("DARKDRAWER_CACHE", str(tmp_path / "cache"))
    store = _write_store(tmp_path / "tiny.zarr", dataclasses.replace(
        make_data(episodes=10), sensor_names=tuple(hand.TOUCH_SENSORS),
        hand_hash=hand.hand_hash()))
    folder = tmp_path / "meshes"
    folder.mkdir()
    for i, size in enumerate((0.05, 0.07, 0.09)):
        trimesh.creation.box((size, 0.04, 0.05)).export(folder / f"block{i}.stl")
    results = reproduce(tmp_path / "run", quick=True, method="contrastive", data_path=store,
                        novel_set=f"folder:{folder}", progress=False)
    assert results["novel_pool"]["objects"] == ["block0", "block1", "block2"]
    assert results["novel_pool"]["name"] == f"folder:{folder}"
    assert list(results["table3"]) == ["2", "3"]  # p=5 needs five novel objects
    assert next(iter((tmp_path / "data").glob("folder_*quick.zarr"))).is_dir()


def test_no_pickle_in_the_methods_code():
    from pathlib import Path

    text = Path(methods.__file__).read_text()
    assert "torch.load" not in text and "import pickle" not in text
