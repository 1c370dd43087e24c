"""Embedding methods beyond the paper: training, label-free contrastive, checkpoints, results."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from darkdrawer.evaluation.compare import write_summary
from darkdrawer.evaluation.report import format_tables
from darkdrawer.evaluation.run import run_method
from darkdrawer.methods import encoders
from darkdrawer.methods.checkpoint import CheckpointError, save_checkpoint
from darkdrawer.methods.embedding import EmbeddingMethod
from darkdrawer.methods.embedding_config import MethodConfig
from darkdrawer.methods.embedding_training import lr_schedule
from darkdrawer.methods.paper import METHOD as PAPER
from darkdrawer.methods.protocol import (
    ProtocolConfig,
    RunSettings,
    check_pool,
    paper_splits,
    protocol_splits,
)
from darkdrawer.methods.registry import METHODS, load_model, parse_methods
from darkdrawer.methods.training import checkpoint_meta

EMBEDDING_METHODS = ("joint", "contrastive", "joint-sequence", "contrastive-sequence")
EMBEDDING_FIGURES = {"training_curves.png", "embedded_pca.png", "query_examples.png"}
ONE = RunSettings(threads=1)


@pytest.fixture(scope="module")
def data(make_data):
    return make_data()


@pytest.fixture(scope="module")
def splits(data):
    return paper_splits(data, seed=0)


def fast(name, **overrides) -> EmbeddingMethod:
    """The registered method ``name`` with a few small epochs."""
    method = METHODS[name]
    cfg = dataclasses.replace(method.method_config, **{"epochs": 4, "batch_size": 16,
                                                       **overrides})
    return EmbeddingMethod(name, cfg, method.description)


def train(name, data, splits, seed=0, **overrides):
    """Encoders and history of ``fast(name)`` trained on ``splits``."""
    model, hists = fast(name, **overrides).train(data, splits, RunSettings(seed=seed, threads=1),
                                                 progress=False)
    return model.f1, model.f2, hists["embedding"]


def _weights(*modules):
    return [v.clone() for m in modules for v in m.state_dict().values()]


def test_every_method_is_registered_for_train_and_reproduce():
    assert [m.name for m in parse_methods("all")] == ["paper", *EMBEDDING_METHODS]
    assert [m.name for m in parse_methods("paper, contrastive,paper")] == ["paper", "contrastive"]
    with pytest.raises(KeyError, match="contrastive"):
        parse_methods("paper,nope")
    with pytest.raises(ValueError, match="objective"):
        EmbeddingMethod("x", MethodConfig(objective="supervised"), PAPER.description)


def nearest_touch_is_own_object(image_enc, touch_enc, data, episodes: np.ndarray) -> float:
    """Share of ``episodes`` whose image embedding's nearest touch embedding (among the same
    episodes') is of the same object: whether training put the two modalities in one space."""
    q, t = image_enc.embed(data.image[episodes]), touch_enc.embed(data.touch[episodes])
    nearest = ((q[:, None] - t[None]) ** 2).sum(-1).argmin(axis=1)
    return float((data.object[episodes][nearest] == data.object[episodes]).mean())


@pytest.mark.rounding
@pytest.mark.parametrize("name", EMBEDDING_METHODS)
def test_each_method_trains_its_two_sides_into_one_space(data, splits, name):
    image_enc, touch_enc, hist = train(name, data, splits)
    assert hist["epochs_run"] == 4 and len(hist["val_loss"]) == 4
    # measured on the 84 training episodes of 6 objects (chance 1/6): 0.07-0.11 untrained,
    # 0.40 (contrastive-sequence) to 0.74 (joint-sequence) after these 4 epochs; a random
    # aligner reaches 0.3 (26 of 84) with p < 0.001
    matched = nearest_touch_is_own_object(image_enc, touch_enc, data, splits["train"])
    assert matched >= 0.3, matched
    emb = image_enc.embed(data.image[:5])
    assert emb.shape == (5, encoders.EMBED_DIM)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1, rtol=1e-5)
    assert touch_enc.embed(data.touch[:5]).shape == (5, encoders.EMBED_DIM)
    assert image_enc.predict_touch(data.image[:3]).shape == (3, 19)
    sequence = name.endswith("-sequence")
    assert isinstance(touch_enc, encoders.SequenceTouchEncoder) == sequence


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
    reference = _weights(*train(name, data, splits, epochs=2)[:2])
    garbage = dataclasses.replace(data, object=np.random.default_rng(1).integers(
        0, 3, len(data)))
    for variant in (garbage, dataclasses.replace(data, object=None), _NoLabels(data)):
        got = _weights(*train(name, variant, splits, epochs=2)[:2])
        assert all(torch.equal(a, b) for a, b in zip(reference, got, strict=True))
    with pytest.raises(ValueError, match="novel"):  # the joint method does read them
        train("joint", data, {"train": np.flatnonzero(data.object >= 6), "val": splits["val"]})


def test_label_free_methods_split_episodes_without_labels(data):
    protocol = ProtocolConfig()
    free = protocol_splits(data, protocol, label_free=True)
    train_episodes = np.flatnonzero(data.object < 6)  # the store's train partition
    everything = np.concatenate(list(free.values()))
    assert np.array_equal(np.sort(everything), train_episodes)  # disjoint, and all of it
    assert [len(free[k]) for k in ("train", "val", "test")] == [78, 9, 9]  # 96 x 400:50:50
    # labels permuted within the partition: the same split (no label decides an episode's)
    shuffled = dataclasses.replace(data, object=np.concatenate([
        np.random.default_rng(2).permutation(data.object[train_episodes]),
        data.object[len(train_episodes):]]))
    again = protocol_splits(shuffled, protocol, label_free=True)
    assert all(np.array_equal(free[k], again[k]) for k in free)
    balanced = protocol_splits(shuffled, protocol)  # the paper's split balances per object
    assert not all(np.array_equal(balanced[k], protocol_splits(data, protocol)[k])
                   for k in balanced)
    assert METHODS["contrastive"].description.label_free
    assert not METHODS["joint"].description.label_free


def test_same_seed_same_weights_other_seed_other_weights(data, splits):
    def weights(seed):
        return _weights(*train("joint-sequence", data, splits, seed=seed, epochs=1)[:2])

    a, b, c = weights(0), weights(0), weights(1)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_same_seed_same_weights_on_two_threads(data, splits):
    def weights():
        model, _ = fast("joint-sequence", epochs=1).train(data, splits, RunSettings(threads=2),
                                                          progress=False)
        return _weights(model.f1, model.f2)

    assert all(torch.equal(x, y) for x, y in zip(weights(), weights(), strict=True))


def test_bin_touch_averages_equal_spans():
    touch = np.arange(2 * 10 * 19, dtype=np.float32).reshape(2, 10, 19)
    binned = encoders.bin_touch(touch, 5)
    np.testing.assert_allclose(binned, touch.reshape(2, 5, 2, 19).mean(2))
    with pytest.raises(ValueError, match="bins"):
        encoders.bin_touch(touch, 11)


def test_checkpoint_names_its_method_and_refuses_another(tmp_path, data, splits):
    image_enc, touch_enc, _ = train("contrastive", data, splits, epochs=1)
    save_checkpoint(tmp_path, "contrastive", image_enc, touch_enc, checkpoint_meta(data))
    model = load_model(tmp_path, method="contrastive")
    assert model.method is METHODS["contrastive"]
    np.testing.assert_array_equal(model.embed_query(data.image[:4]),
                                  image_enc.embed(data.image[:4]))
    np.testing.assert_array_equal(model.embed_touch(data.touch[:4]),
                                  touch_enc.embed(data.touch[:4]))
    with pytest.raises(CheckpointError, match="method='contrastive'.*'joint' was expected"):
        load_model(tmp_path, method="joint")
    # the networks must be the ones the named method builds
    save_checkpoint(tmp_path / "wrong", "joint-sequence", image_enc, touch_enc,
                    checkpoint_meta(data))
    with pytest.raises(CheckpointError, match="builds SequenceTouchEncoder"):
        load_model(tmp_path / "wrong")


def test_the_learning_rate_rises_to_its_peak_then_falls_or_holds():
    def rates(shape, total=420, betas=False):
        opt = torch.optim.AdamW([torch.nn.Parameter(torch.zeros(1))], lr=2e-3, betas=(0.8, 0.9))
        schedule = lr_schedule(opt, 2e-3, 0.05, total, shape, beta1=0.8)
        out = []
        for _ in range(total):
            out.append(opt.param_groups[0]["betas"][0] if betas else opt.param_groups[0]["lr"])
            opt.step()
            schedule.step()
        return np.array(out)

    peak, quarter = 21, (420 - 21) // 4
    for shape in ("cosine", "linear", "constant"):
        lr = rates(shape)
        assert lr[0] == pytest.approx(2e-3 / 25) and lr.max() == pytest.approx(2e-3)
        assert np.all(np.diff(lr[:peak - 1]) > 0), shape
        if shape == "constant":
            assert np.allclose(lr[peak:], 2e-3)
        else:
            assert np.all(np.diff(lr[peak:]) < 0) and lr[-1] < 1e-6, shape
        # one warm-up step of 20 (torch's OneCycleLR alone divides by zero there)
        assert rates(shape, 20)[-1] <= 2e-3
    cosine, linear = rates("cosine"), rates("linear")
    beta1 = rates("cosine", betas=True)  # one-cycle moves beta1 against the rate
    assert beta1[0] == pytest.approx(0.95) and beta1.min() == pytest.approx(0.8)
    assert beta1.argmin() == cosine.argmax() and np.all(rates("constant", betas=True) == 0.8)
    # a cosine fall lags a line, then leads it
    assert cosine[peak + quarter] > linear[peak + quarter]
    assert cosine[peak + 3 * quarter] < linear[peak + 3 * quarter]


def test_architecture_and_touch_transform_are_settings_a_checkpoint_keeps(tmp_path, data,
                                                                        splits):
    image, touch = METHODS["joint"].encoders(500)  # the registered architecture
    assert image.config == encoders.ImageEncoderConfig()
    assert touch.config == encoders.TouchEncoderConfig()
    for name in ("joint-sequence", "contrastive-sequence"):  # 100 bins, chosen on validation
        image, touch = METHODS[name].encoders(500)
        assert touch.config == dataclasses.replace(encoders.SequenceTouchEncoderConfig(), bins=100)
        assert image.config == encoders.ImageEncoderConfig()
    assert METHODS["joint-sequence"].encoders(40)[1].config.bins == 40  # no more bins than steps
    f1, f2, _ = train("joint-sequence", data, splits, epochs=1, width=0.5, bins=10,
                      touch_transform="linear", embed_dim=16, image_layers=5, kernel_size=3,
                      image_kernel=5, schedule="constant", beta1=0.8, beta2=0.99,
                      sequence_stride=3)
    assert f1.config.conv_channels == (16, 32, 64, 64, 64) and f1.config.hidden == 128
    assert f1.config.kernel_size == 5 and f1.features[0].kernel_size == (5, 5)
    assert (f2.config.conv_channels, f2.config.bins, f2.config.kernel_size,
            f2.config.strides) == ((32, 32, 64), 10, 3, (1, 3, 3))
    assert f1.config.touch_transform == f2.config.touch_transform == "linear"
    assert f1.config.embed_dim == f2.config.embed_dim == f2.embed(data.touch[:1]).shape[1] == 16
    save_checkpoint(tmp_path, "joint-sequence", f1, f2, checkpoint_meta(data))
    model = load_model(tmp_path)
    np.testing.assert_array_equal(model.embed_touch(data.touch[:4]), f2.embed(data.touch[:4]))
    np.testing.assert_array_equal(model.predict_touch(data.image[:4]),
                                  f1.predict_touch(data.image[:4]))
    forces = np.array([0.0, 0.5, 3.0, 40.0])
    for transform in encoders.TOUCH_TRANSFORMS:  # predicted touch comes back in newtons
        back = encoders.touch_from_features(
            torch.from_numpy(encoders.touch_features(forces, transform)), transform)
        np.testing.assert_allclose(back.numpy(), forces, rtol=1e-12)
    for bad, message in (({"touch_transform": "sqrt"}, "touch_transform"),
                         ({"width": 0}, "width"), ({"bins": 0}, "bins"),
                         ({"embed_dim": 1}, "embed_dim"), ({"image_layers": 7}, "image_layers"),
                         ({"kernel_size": 4}, "kernel_size"), ({"warmup": 1.0}, "warmup"),
                         ({"image_kernel": 2}, "image_kernel"), ({"schedule": "step"}, "schedule"),
                         ({"beta2": 1.0}, "beta2"), ({"sequence_stride": 0}, "sequence_stride")):
        with pytest.raises(ValueError, match=message):
            MethodConfig(**bad).validate()


@pytest.fixture(scope="module")
def method_runs(tmp_path_factory, data, make_data, short_paper):
    out = tmp_path_factory.mktemp("methods")
    protocol = ProtocolConfig(n_trials=2, n_queries=200)
    pool = make_data(n_objects=9, n_train=6, episodes=8, seed=3)  # 3 other novel objects
    quick = RunSettings(threads=1, quick=True)
    options = {"protocol": protocol, "train_set": "tiny", "progress": False}
    runs = {  # an embedding method's figures drawn once (test_reproduce.py draws the paper's)
        "paper": run_method(short_paper, data, out / "paper", quick, figures=False, **options),
        "contrastive": run_method(METHODS["contrastive"], data, out / "contrastive", quick,
                                  **options),
        "pool": run_method(METHODS["joint"], data, out / "pool", quick, novel=pool,
                           novel_set="other", figures=False, **options),
    }
    return out, runs


def test_results_gain_the_methods_schema(method_runs):
    out, runs = method_runs
    for label, results in runs.items():
        assert json.loads((out / label / "results.json").read_text()) == results
        assert (out / label / "report.md").exists()
        drawn = {p.name for p in (out / label).glob("*.png")}
        assert drawn == (EMBEDDING_FIGURES if label == "contrastive" else set())
        (name, row), = results["methods"].items()
        assert name == results["method"]
        assert set(row["table1"]) == {"ground_truth_haptics", "predicted_haptics"}
        assert row["train_set"] == "tiny" and row["n_train_objects"] == 6
        ps = ["2", "3"] if label == "pool" else ["2", "3", "5"]
        assert list(row["table3"]) == ps
        for p in ps:  # the method's row carries the run's Table 3
            assert row["table3"][p]["chance"] == 1 / int(p)
            for space in ("raw", "embedded", "touch_to_touch"):
                assert row["table3"][p][space] == results["table3"][p][space]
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
    assert summary["methods"]["contrastive"] == {
        "method": "contrastive", **runs["contrastive"]["methods"]["contrastive"]}
    report = (tmp_path / "report.md").read_text()
    for text in ("| paper |", "| contrastive |", "paper (published)", "65.9 ± 0.8%", "chance"):
        assert text in report
    assert "paper (published)" in format_tables(summary)
    assert "| image -> touch mAP |" in report  # and the retrieval of each method


def test_pool_with_other_sensors_is_refused(data):
    with pytest.raises(ValueError, match="hand"):
        check_pool(data, dataclasses.replace(data, hand_hash="hand-b"))


def test_cli_train_evaluate_and_reproduce_by_method(tmp_path, capsys, make_data, write_store):
    from darkdrawer.cli import main

    store = write_store(tmp_path / "tiny.zarr", make_data(episodes=10))
    pool = write_store(tmp_path / "pool.zarr", make_data(episodes=6, seed=5,
                                                         object_set_hash="set-b"))
    ckpt = tmp_path / "ckpt"
    assert main(["train", "--method", "contrastive-sequence", "--quick", "--seed", "3",
                 "--data", str(store), "--out", str(ckpt)]) == 0
    assert json.loads((ckpt / "config.json").read_text())["method"] == "contrastive-sequence"
    assert main(["evaluate", "--quick", "--data", str(store), "--checkpoint", str(ckpt),
                 "--method", "joint"]) == 2
    assert "'joint' was expected" in capsys.readouterr().err
    assert main(["evaluate", "--quick", "--data", str(store), "--checkpoint", str(ckpt),
                 "--novel-data", str(pool), "--out", str(tmp_path / "eval.json")]) == 0
    result = json.loads((tmp_path / "eval.json").read_text())
    assert result["method"] == "contrastive-sequence" and result["novel_pool"]["name"] == "pool"
    assert result["config"]["protocol"]["seed"] == 3  # the checkpoint's splits, not a new draw
    assert set(result["table3"]) == {"2", "3", "5"}
    capsys.readouterr()
    out = tmp_path / "runs"
    assert main(["reproduce", "--quick", "--data", str(store), "--method", "contrastive,joint",
                 "--out", str(out), "--no-figures"]) == 0
    assert "paper (published)" in capsys.readouterr().out
    summary = json.loads((out / "results.json").read_text())
    assert list(summary["methods"]) == ["contrastive", "joint"]
    assert summary["methods"]["joint"]["train_set"] == "tiny"
    assert (out / "joint" / "checkpoint" / "config.json").exists()
    assert (out / "contrastive" / "report.md").exists() and (out / "report.md").exists()
    assert not list(out.glob("*/*.png"))  # --no-figures


def test_reproduce_with_a_folder_as_the_novel_pool(tmp_path, monkeypatch, make_data,
                                                   write_store):
    import trimesh

    from darkdrawer.pipeline import reproduce

    monkeypatch.chdir(tmp_path)  # the pool's store goes to data/ here
    monkeypatch.setenv("DARKDRAWER_CACHE", str(tmp_path / "cache"))
    store = write_store(tmp_path / "tiny.zarr", make_data(episodes=10))
    folder = tmp_path / "meshes"
    folder.mkdir()
    for i, size in enumerate((0.05, 0.07, 0.09)):
        trimesh.creation.box((size, 0.04, 0.05)).export(folder / f"block{i}.stl")
    results = reproduce(tmp_path / "run", quick=True, method="contrastive",
                        data_path=store, novel_set=f"folder:{folder}", progress=False,
                        figures=False)
    assert results["novel_pool"]["objects"] == ["block0", "block1", "block2"]
    assert results["novel_pool"]["name"] == f"folder:{folder}"
    assert list(results["table3"]) == ["2", "3"]  # p=5 needs five novel objects
    assert next(iter((tmp_path / "data").glob("folder_*quick.zarr"))).is_dir()


def test_a_grid_from_the_command_line_is_what_the_selection_searches(tmp_path, data, make_data):
    from darkdrawer.evaluation.select import with_grid
    from darkdrawer.pipeline import reproduce

    val = make_data(n_objects=6, n_train=0, episodes=8, seed=11,
                    object_names=tuple(f"val{i}" for i in range(6)), object_set_hash="val")
    method = with_grid(fast("joint", epochs=1), ["temperature=0.2", "shift_px=0,4"])
    results = run_method(method, data, tmp_path / "run", ONE, progress=False, figures=False,
                         protocol=ProtocolConfig(n_trials=2, n_queries=200), select_on=val)
    tried = [c["settings"] for c in results["selection"]["candidates"]]
    assert tried == [{"temperature": 0.2, "lr": lr, "shift_px": px}
                     for lr in (1e-3, 2e-3) for px in (0, 4)]
    saved = load_model(tmp_path / "run").checkpoint["method_config"]
    assert {k: saved[k] for k in tried[0]} == results["selection"]["chosen"]
    for bad, message in ((["nosuch=1"], "has no setting"), (["steps"], "NAME=V1"),
                         (["steps=0"], "must be >= 1")):
        with pytest.raises(ValueError, match=message):
            with_grid(fast("joint"), bad)
    with pytest.raises(ValueError, match="--select-on"):
        reproduce(tmp_path / "x", method="joint", grid=["steps=420,840"], progress=False)


def test_settings_are_chosen_on_validation_objects_then_tested_once(tmp_path, data, make_data):
    val = make_data(n_objects=6, n_train=0, episodes=8, seed=11,
                    object_names=tuple(f"val{i}" for i in range(6)), object_set_hash="val")
    results = run_method(fast("joint", epochs=1), data, tmp_path / "run", ONE, progress=False,
                         protocol=ProtocolConfig(n_trials=2, n_queries=200), select_on=val,
                         select_set="val-set", figures=False)
    selection = results["selection"]
    tried = [c["settings"] for c in selection["candidates"]]
    assert tried == [{"temperature": t, "lr": lr} for t in (0.1, 0.2) for lr in (1e-3, 2e-3)]
    best = max(selection["candidates"], key=lambda c: c["score"])
    assert selection["chosen"] == best["settings"] and selection["score"] == best["score"]
    assert selection["validation_pool"]["objects"] == [f"val{i}" for i in range(6)]
    assert selection["validation_pool"]["name"] == "val-set"
    saved = load_model(tmp_path / "run").checkpoint["method_config"]
    assert {k: saved[k] for k in best["settings"]} == best["settings"]  # the chosen one
    assert "Settings chosen on validation objects" in (tmp_path / "run" / "report.md").read_text()
    with pytest.raises(ValueError, match="holds test objects"):  # the test is never the judge
        run_method(fast("joint", epochs=1), data, tmp_path / "again", ONE, progress=False,
                   select_on=make_data(episodes=8))  # the test's novel objects, by hash


def test_the_drawer_agent_explores_with_the_routine_its_checkpoint_records(tmp_path, data,
                                                                          splits):
    """A model trained on touch of another routine records it; the drawer's agent (and the
    touch-query ceiling's other exploration) explores with it: the targets it plays at a dock
    are that routine's, moved to the dock."""
    import mujoco

    from darkdrawer import drawer
    from darkdrawer.drawer.recording import Recorded
    from darkdrawer.drawer.retrieval import TouchQuery
    from darkdrawer.objects import load_object_set
    from darkdrawer.sim import routine, scene

    turns = dataclasses.replace(data, routine="palpate-grasp-turns")
    image_enc, touch_enc, _ = train("contrastive", turns, splits, epochs=1)
    save_checkpoint(tmp_path, "contrastive", image_enc, touch_enc, checkpoint_meta(turns))
    model = load_model(tmp_path)
    assert model.checkpoint["routine"] == "palpate-grasp-turns"
    policy = drawer.policy_for("clamped", model)
    assert policy == drawer.policy_for("clamped", TouchQuery(model, turns.touch[0]))
    assert (policy.routine, policy.aim, model.checkpoint["aim"]) == (
        "palpate-grasp-turns", "centre", "centre")
    assert drawer.get_mode("clamped").mismatch(model.checkpoint) is None
    d = drawer.Drawer([load_object_set("default")["mug"]], [0],
                      scene.random_poses(np.random.default_rng(0), 1))
    state = mujoco.MjData(d.model)
    d.reset(state)
    env, obs = drawer.DrawerRetrievalEnv.around(d, state)
    played = []
    agent = drawer.Agent(drawer.Hand(Recorded(env, obs, played), obs),
                         policy=dataclasses.replace(policy, steps=40))
    dock = agent.dock(0)
    start = len(played)
    agent.routine_at(dock)
    want = routine.controls(40, routine.named("palpate-grasp-turns"))
    want[:, drawer.SLIDES] += dock
    np.testing.assert_array_equal(np.array([t[2] for t in played[start:]]),
                                  np.clip(want, *d.model.actuator_ctrlrange.T))
    assert not np.array_equal(want[:, :-3], routine.controls(40)[:, :-3])
