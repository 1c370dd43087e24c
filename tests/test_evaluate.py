"""The paper's protocol: splits, k-NN, Table 3 draws, the paper's whole run, its report."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from darkdrawer.evaluation import tables
from darkdrawer.evaluation.figures import FIGURES
from darkdrawer.evaluation.report import format_tables
from darkdrawer.evaluation.run import run_method
from darkdrawer.evaluation.tables import knn_predict
from darkdrawer.methods.protocol import ProtocolConfig, RunSettings, novel_episodes, paper_splits
from darkdrawer.methods.registry import load_model


@pytest.fixture(scope="module")
def data(make_data):
    return make_data(n_objects=25, n_train=11, episodes=12, steps=20)


@pytest.mark.parametrize(("episodes", "sizes"), [(12, (10, 1, 1)), (40, (32, 4, 4)),
                                                 (3, (1, 1, 1)), (600, (400, 50, 50))])
def test_splits_are_disjoint_with_per_object_counts(make_data, episodes, sizes):
    data = make_data(n_objects=5, n_train=3, episodes=episodes, steps=2)
    splits = paper_splits(data, seed=3)
    assert sorted(splits) == ["test", "train", "val"]
    for name, size in zip(("train", "val", "test"), sizes, strict=True):
        counts = np.bincount(data.object[splits[name]], minlength=5)
        assert counts.tolist() == [size] * 3 + [0, 0], name  # train objects only
    everything = np.concatenate(list(splits.values()))
    assert len(np.unique(everything)) == len(everything)


def test_splits_follow_the_seed(make_data):
    data = make_data(n_objects=3, n_train=3, episodes=20, steps=2)
    a, b, c = (paper_splits(data, seed=s) for s in (0, 0, 1))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["test"], c["test"])


def test_splits_refuse_objects_with_too_few_episodes(make_data):
    with pytest.raises(ValueError, match="at least 3"):
        paper_splits(make_data(n_objects=2, n_train=2, episodes=2, steps=2), seed=0)


def test_knn_on_hand_made_embeddings():
    templates = np.array([[0, 0], [0, 1], [1, 0], [10, 10], [10, 11], [11, 10]], float)
    labels = np.array([0, 0, 0, 1, 1, 1])
    queries = np.array([[0.2, 0.2], [9, 9], [6, 6], [4, 4]])
    assert knn_predict(templates, labels, queries, k=3).tolist() == [0, 1, 1, 0]
    # majority beats nearest: the nearest template is class 2, the next two are class 0
    templates = np.array([[0.0], [1.0], [1.1], [5.0]])
    assert knn_predict(templates, np.array([2, 0, 0, 1]), np.array([[0.1]]), k=3).tolist() == [0]
    # a three-way tie goes to the nearest neighbour's class
    templates = np.array([[0.0], [1.0], [2.0]])
    assert knn_predict(templates, np.array([7, 8, 9]), np.array([[1.9], [0.6]])).tolist() == [9, 8]


def test_table3_draws_distinct_objects_templates_and_unseen_queries():
    rng = np.random.default_rng(0)
    counts = np.array([4, 5, 6, 50, 7])
    objects, templates, target, query = tables._draw(rng, counts, 3, 3, 2000)
    assert objects.shape == (2000, 3) and templates.shape == (2000, 3, 3)
    assert all(len(set(row)) == 3 for row in objects)
    assert all(len(set(t)) == 3 for t in templates.reshape(-1, 3))
    assert (templates < counts[objects][..., None]).all() and (templates >= 0).all()
    r = np.arange(2000)
    assert (query < counts[objects[r, target]]).all()
    assert not (templates[r, target] == query[:, None]).any()
    assert set(np.unique(target)) == {0, 1, 2}
    # for an object of 4 episodes the query is the one left over: every rank can be it
    smallest = (objects[r, target] == 0)
    assert set(query[smallest]) == {0, 1, 2, 3}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, data, short_paper):
    out = tmp_path_factory.mktemp("paper")
    protocol = ProtocolConfig(n_trials=3, n_queries=200)
    return out, run_method(short_paper, data, out, RunSettings(threads=1, quick=True),
                           protocol=protocol, progress=False, figures=False)


@pytest.mark.rounding
def test_run_paper_results_schema(run_dir):
    out, results = run_dir
    assert set(results["table1"]) == {"ground_truth_haptics", "predicted_haptics"}
    assert set(results["table2"]) == {"1", "10", "100", "500"}
    assert results["table2_steps"] == {"1": 1, "10": 10, "100": 20, "500": 20}
    assert set(results["table3"]) == {"2", "3", "5"}
    for p, row in results["table3"].items():
        assert row["chance"] == pytest.approx(1 / int(p))
        for space in ("raw", "embedded", "touch_to_touch"):  # the mean and spread of 3 trials
            trials = row["trials"][space]
            assert len(trials) == 3 and row[space] == pytest.approx([np.mean(trials),
                                                                     np.std(trials)])
        # true touch told apart by touch: every query right on these well-separated objects
        assert row["touch_to_touch"] == [1.0, 0.0]
    # touch identifies every test pose of the train objects from 10 steps on; the first step
    # (no contact yet) is chance: measured 1/11 (one of 11 test poses), at most 2/11 allowed
    assert results["table1"]["ground_truth_haptics"] == 1.0
    assert [results["table2"][n] for n in ("10", "100", "500")] == [1.0, 1.0, 1.0]
    assert results["table2"]["1"] <= 2 / 11
    assert {"config", "dataset"} <= set(results)
    assert results["dataset"]["split_sizes"] == {"train": 110, "val": 11, "test": 11}
    assert results["config"]["train_config"]["lr"] == 1e-4
    assert results["description"]["kind"] == "baseline"
    # the breakdowns: an image-only baseline (these synthetic objects differ in size and
    # brightness: the nearest training image by pixels, no training, gets 9 of the 11 test
    # poses against chance 1/11), per-object accuracies, both draws
    assert results["table1_baselines"]["image_nearest_neighbour"] == 9 / 11
    per_object = results["table1_per_object"]
    assert set(per_object) == {"ground_truth_haptics", "predicted_haptics",
                               "image_nearest_neighbour"}
    assert list(per_object["ground_truth_haptics"]) == [f"obj{i:02d}" for i in range(11)]
    novel = results["novel_pool"]["objects"]
    for p, row in results["table3"].items():
        assert list(row["per_object"]["embedded"]) == novel
        # the draws spread queries evenly: the per-object mean is the row's, within 0.05
        # (measured: at most 0.02 apart, embedded at p=3, 600 queries over 14 objects)
        assert np.mean(list(row["per_object"]["embedded"].values())) == pytest.approx(
            row["embedded"][0], abs=0.05)
        assert set(results["table3_draws"]) == {"query", "trial"}
        assert results["table3_draws"]["query"][p]["embedded"] == row["embedded"]
    # retrieval over the whole novel gallery, both ways: 14 objects x 12 episodes; chance is
    # exact for R = 12 relevant among N = 168 (expected AP, and 1 - C(N-R, K) / C(N, K))
    retrieval = results["retrieval"]
    assert retrieval["gallery"] == {"items": 168, "objects": 14}
    assert retrieval["space"] == "embedded" and retrieval["metric"] == "euclidean"
    n, r = 168, 12
    harmonic = sum(1 / i for i in range(1, n + 1))
    for d in ("image_to_touch", "touch_to_image"):
        row = retrieval[d]
        assert row["chance"]["map"] == pytest.approx(
            (r - 1) / (n - 1) + harmonic * (n - r) / (n * (n - 1)), abs=1e-12)
        for k in (1, 5):
            assert row["chance"][f"recall@{k}"] == pytest.approx(
                1 - math.comb(n - r, k) / math.comb(n, k), abs=1e-12)
        assert row["interval"]["draws"] == 1000
        for metric in ("map", "recall@1", "recall@5"):
            low, high = row["interval"][metric]
            assert low <= row[metric] <= high
    assert results["methods"]["paper"]["retrieval"] == retrieval
    assert json.loads((out / "results.json").read_text()) == results


def test_run_paper_writes_checkpoint_and_report(run_dir, data):
    """Its figures not asked for (test_reproduce.py draws them): none drawn, none linked."""
    out, results = run_dir
    model = load_model(out, method="paper", object_set_hash="set-a")  # the run folder will do
    assert model.checkpoint["f2_classes"] == [f"obj{i:02d}" for i in range(11)]
    report = (out / "report.md").read_text()
    assert not list(out.glob("*.png")) and not any(f"({name})" in report for name in FIGURES)
    assert "58.5 ± 0.7%" in report and "1/11 = 9.1%" in report
    assert "Image only: nearest training image" in report and "## Per object" in report
    assert "## Retrieval over the whole novel gallery" in report
    text = format_tables(results)
    assert "Table 1" in text and "Table 3" in text and "0.54" in text
    assert "touch -> image" in text


def test_a_novel_pool_too_small_for_table3_is_refused_before_any_work(run_dir, data, make_data):
    """Novel objects of 3 episodes each (Table 3 keeps 3 as templates, none is left to ask
    with): refused, naming what it needs, before a network embeds anything."""
    from darkdrawer.evaluation import run

    small = make_data(n_objects=25, n_train=11, episodes=3, steps=20)
    with pytest.raises(ValueError, match="Table 3 needs at least 2 novel objects with more "
                                         "than 3 episodes; the pool has 0"):
        run.tables(load_model(run_dir[0] / "checkpoint"), data, paper_splits(data, seed=0),
                   small, ProtocolConfig())


def test_table3_per_trial_draws(run_dir, data):
    out, _ = run_dir
    model = load_model(out / "checkpoint")
    flat, counts = novel_episodes(data)
    spaces = model.table3_spaces(data, flat)
    rows = tables.table3(spaces, counts, ps=(2, 14), n_trials=2, n_queries=100, draw="trial",
                         progress=False)
    assert set(rows) == {"2", "14"} and rows["14"]["chance"] == pytest.approx(1 / 14)
    for row in rows.values():  # one drawer per trial: the mean and spread of the 2 trials
        for space in ("raw", "embedded"):
            assert row[space] == pytest.approx([np.mean(row["trials"][space]),
                                                np.std(row["trials"][space])])
        assert row["touch_to_touch"] == [1.0, 0.0]  # 14 objects, chance 0.07: all right
    with pytest.raises(ValueError, match="novel objects"):
        tables.table3(spaces, counts, ps=(15,), progress=False)


def test_table2s_f2s_trained_in_worker_processes_are_those_trained_here(data):
    """Table 2 trains its f2s in parallel processes: each has the weights an f2 trained in
    this process for the same length has (one thread each, the same seed)."""
    from darkdrawer.methods import paper

    splits = paper_splits(data, seed=0)
    cfg = replace(paper.TrainConfig(), f2_epochs=3)
    result, histories = paper.table2(data, splits, cfg, (1, 10, 100), progress=False)
    assert result["steps"] == {"1": 1, "10": 10, "100": 20}
    for steps in (1, 10, 20):
        here, hist = paper.train_f2(data, splits["train"], splits["val"], cfg, steps=steps,
                                    progress=False)
        timing = {"seconds", "epoch_seconds"}  # all else: the losses of every epoch, bit for bit
        assert ({k: v for k, v in histories[f"f2_L{steps}"].items() if k not in timing}
                == {k: v for k, v in hist.items() if k not in timing})
        guess = paper.predict_classes(here, data.mean_touch(steps)[splits["test"]])
        labels = paper.class_labels(data, splits["test"])
        length = {1: "1", 10: "10", 20: "100"}[steps]
        assert result["accuracy"][length] == float((guess == labels).mean())
