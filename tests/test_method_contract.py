"""The contract every registered method keeps, from training to the drawer.

A method registered in darkdrawer.methods.registry, built in or an installed plug-in (run with
``-k NAME`` for one), gets this test by registering: train a few steps on a tiny store -> save
-> load -> Tables 1 and 3 -> one drawer trial with the loaded checkpoint -> a mismatched
checkpoint refused.
"""

import json

import numpy as np
import pytest

from darkdrawer import drawer
from darkdrawer.evaluation.run import tables
from darkdrawer.methods.checkpoint import (
    DIGEST_FILE,
    CheckpointError,
    file_digests,
    save_checkpoint,
)
from darkdrawer.methods.protocol import ProtocolConfig, RunSettings, protocol_splits
from darkdrawer.methods.registry import METHODS, load_model
from darkdrawer.methods.training import checkpoint_meta
from darkdrawer.objects import default_object_set

PROTOCOL = ProtocolConfig(n_trials=2, n_queries=100)


@pytest.fixture(scope="module")
def data(make_data):
    return make_data(n_objects=10, n_train=5, episodes=12, steps=60)


@pytest.fixture(scope="module", params=list(METHODS))
def trained(request, data, tmp_path_factory):
    """Each registered method trained on the tiny store (quick profile), saved and reloaded."""
    method = METHODS[request.param]
    splits = protocol_splits(data, PROTOCOL, method.description.label_free)
    model, _ = method.train(data, splits, RunSettings(threads=1, quick=True), progress=False)
    out = tmp_path_factory.mktemp(method.name) / "checkpoint"
    save_checkpoint(out, method.name, model.f1, model.f2,
                    checkpoint_meta(data, **model.config))
    return method, model, out


def test_a_checkpoint_reloads_to_the_same_embeddings(trained, data):
    method, model, out = trained
    loaded = load_model(out.parent, method=method.name, object_set_hash=data.object_set_hash)
    assert loaded.method is method and loaded.checkpoint["directory"] == str(out)
    images, touch = data.image[:5], data.touch[:5]
    query, explored = loaded.embed_query(images), loaded.embed_touch(touch)
    assert query.ndim == 2 and query.shape[0] == 5 and explored.shape == query.shape
    np.testing.assert_array_equal(query, model.embed_query(images))
    np.testing.assert_array_equal(explored, model.embed_touch(touch))
    assert loaded.predict_touch(images).shape == (5, 19)
    assert loaded.raw_query(images).shape == loaded.raw_touch(touch).shape == (5, 19)
    for side, x in (("predict_touch", images), ("raw_query", images), ("raw_touch", touch)):
        np.testing.assert_array_equal(getattr(loaded, side)(x), getattr(model, side)(x))


def test_tables_1_and_3_of_the_loaded_model_are_the_trained_ones(trained, data):
    method, trained_model, out = trained
    splits = protocol_splits(data, PROTOCOL, method.description.label_free)
    results = tables(load_model(out), data, splits, data, PROTOCOL, progress=False)
    assert results == tables(trained_model, data, splits, data, PROTOCOL, progress=False)
    assert set(results["table1"]) == {"ground_truth_haptics", "predicted_haptics"}
    assert list(results["table3"]) == ["2", "3", "5"]
    for row in results["table3"].values():
        assert {"raw", "embedded", "touch_to_touch"} <= set(row)
    # true touch against true touch (no image involved): measured 1.0 for each of the five
    # methods (Table 1: its 5 or 6 test episodes; Table 3: 200 queries per p); the floors
    # allow one miss in Table 1 and 10 % in Table 3 (chance: 0.2, and 1/p)
    assert results["table1"]["ground_truth_haptics"] >= 0.8
    assert all(row["touch_to_touch"][0] >= 0.9 for row in results["table3"].values())
    description = method.description
    assert description.kind in ("baseline", "method") and description.summary


def test_one_drawer_trial_runs_with_the_checkpoint(trained):
    _, _, out = trained
    model = load_model(out)  # trained on another object set: the drawer checks hand and sensors
    result = drawer.retrieve(default_object_set(), model, p=2, trials=1, progress=False)
    (decision,) = result["decisions"]
    distances = {int(c): x for c, x in decision["distances"].items()}
    assert sorted(distances) == sorted(decision["compartments"])  # both explored
    nearest = min(distances, key=distances.get)  # the choice is the nearest embedded touch
    assert decision["chosen_compartment"] == nearest
    assert decision["chosen"] == decision["objects"][decision["compartments"].index(nearest)]
    identified = decision["chosen"] == decision["target"]
    assert decision["identified"] == identified
    assert result["identification_accuracy"] == float(identified)


def test_a_mismatched_checkpoint_is_refused(trained, data, tmp_path):
    method, model, out = trained
    other = next(name for name in METHODS if name != method.name)
    with pytest.raises(CheckpointError, match=f"method='{method.name}'"):
        load_model(out, method=other)
    with pytest.raises(CheckpointError, match="object_set_hash"):
        load_model(out, object_set_hash="another-set")
    config = json.loads((out / "config.json").read_text())
    config["hand_hash"] = "another-hand"
    (tmp_path / "config.json").write_text(json.dumps(config))
    for name in ("f1.safetensors", "f2.safetensors"):
        (tmp_path / name).write_bytes((out / name).read_bytes())
    (tmp_path / DIGEST_FILE).write_text(json.dumps(file_digests(tmp_path)))  # made so, whole
    with pytest.raises(CheckpointError, match="hand_hash"):
        load_model(tmp_path)
