"""The paper's f1/f2 networks, their training (determinism, early stopping) and checkpoints."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from darkdrawer.methods import paper_networks
from darkdrawer.methods.checkpoint import CheckpointError, save_checkpoint
from darkdrawer.methods.paper import TrainConfig, train_f1, train_f2
from darkdrawer.methods.paper_networks import F1, F2, F2Config
from darkdrawer.methods.protocol import class_labels, paper_splits
from darkdrawer.methods.registry import load_model
from darkdrawer.methods.training import checkpoint_meta
from darkdrawer.sim import hand

SENSORS = tuple(hand.TOUCH_SENSORS)


@pytest.fixture(scope="module")
def data(make_data):
    return make_data(n_objects=6, n_train=4, episodes=10, steps=12)


@pytest.fixture(scope="module")
def split(data):
    return paper_splits(data, seed=0)


FAST = TrainConfig(f1_epochs=2, f2_epochs=30, f1_patience=0, f2_patience=0, f1_batch_size=16,
                   f2_batch_size=8, threads=1)


def test_f1_shapes_and_paper_architecture():
    f1 = F1()
    convs = [m for m in f1.modules() if isinstance(m, torch.nn.Conv2d)]
    linears = [m for m in f1.modules() if isinstance(m, torch.nn.Linear)]
    assert [(c.out_channels, c.kernel_size) for c in convs] == [(32, (5, 5))] * 3
    assert [(fc.in_features, fc.out_features) for fc in linears] == [
        (2048, 1024), (1024, 512), (512, 19)]
    out = f1(torch.rand(3, 1, 64, 64) * 255)
    assert out.shape == (3, 19) and bool((out.abs() < 1).all())


def test_f2_shapes_and_embedding():
    f2 = F2(F2Config(n_classes=7))
    touch = torch.rand(5, 19)
    assert f2(touch).shape == (5, 7)
    assert f2.embed(touch).shape == (5, 250)
    assert torch.allclose(f2.classifier(f2.embed(touch)), f2(touch))


def test_f1_normalisation_puts_targets_inside_tanh_and_inverts(data, split):
    f1 = F1()
    touch = data.mean_touch()[split["train"]]
    f1.fit_normalisation(data.image[split["train"]], touch)
    target = f1.touch_to_target(torch.from_numpy(touch)).numpy()
    assert np.abs(target).max() <= paper_networks.TARGET_CLIP
    assert np.quantile(np.abs(target), paper_networks.TARGET_QUANTILE) == pytest.approx(
        paper_networks.TARGET_RANGE, rel=1e-3)
    inside = np.abs(target).max(axis=1) < paper_networks.TARGET_CLIP  # not clipped: exact inverse
    back = f1.target_to_touch(torch.from_numpy(target)).numpy()
    np.testing.assert_allclose(back[inside], touch[inside], rtol=1e-5, atol=1e-5)


def test_same_seed_gives_identical_f1_weights(data, split):
    a, _ = train_f1(data, split["train"], split["val"], FAST, progress=False)
    b, _ = train_f1(data, split["train"], split["val"], FAST, progress=False)
    c, _ = train_f1(data, split["train"], split["val"], TrainConfig(**{**FAST.to_dict(),
                                                                      "seed": 1}), progress=False)
    for key, value in a.state_dict().items():
        assert torch.equal(value, b.state_dict()[key]), key
    assert not torch.equal(a.head[-2].weight, c.head[-2].weight)


def test_f1_pools_before_relu_with_the_function_and_gradients_of_relu_first():
    f1 = F1()
    convs = [m for m in f1.features if isinstance(m, torch.nn.Conv2d)]
    relu_first = torch.nn.Sequential(*[layer for conv in convs for layer in (
        conv, torch.nn.ReLU(), torch.nn.MaxPool2d(2))])  # the paper's order, the same weights
    x = torch.rand(4, 1, 64, 64) * 255
    outs = []
    for body in (f1.features, relu_first):
        f1.zero_grad()
        out = body((x - 100.0) / 50.0)
        out.square().sum().backward()
        outs.append((out.detach(), [c.weight.grad.clone() for c in convs]))
    assert torch.equal(outs[0][0], outs[1][0])
    assert all(torch.equal(a, b) for a, b in zip(outs[0][1], outs[1][1], strict=True))


def test_same_seed_gives_identical_f1_weights_on_two_threads(data, split):
    cfg = TrainConfig(**{**FAST.to_dict(), "threads": 2})
    before = torch.utils.deterministic.fill_uninitialized_memory
    a, _ = train_f1(data, split["train"], split["val"], cfg, progress=False)
    b, _ = train_f1(data, split["train"], split["val"], cfg, progress=False)
    for key, value in a.state_dict().items():
        assert torch.equal(value, b.state_dict()[key]), key
    assert torch.utils.deterministic.fill_uninitialized_memory == before  # restored


@pytest.mark.rounding
def test_f2_training_loss_falls_and_best_weights_are_kept(data, split):
    f2, hist = train_f2(data, split["train"], split["val"], FAST, progress=False)
    # measured: the last epoch's training loss is 0.18 of the first's (1.42 -> 0.25)
    # (the floor, 0.5, leaves a factor 2.8)
    assert hist["train_loss"][-1] < 0.5 * hist["train_loss"][0]
    assert hist["epochs_run"] == 30 and hist["best_val_loss"] == min(hist["val_loss"])
    assert hist["best_epoch"] == int(np.argmin(hist["val_loss"])) + 1  # its weights, below
    x = torch.from_numpy(data.mean_touch()[split["val"]])
    y = torch.from_numpy(class_labels(data, split["val"]))
    with torch.no_grad():
        val = float(torch.nn.functional.cross_entropy(f2(x), y))
    assert val == pytest.approx(hist["best_val_loss"], rel=1e-5)


def test_early_stopping_stops(data, split):
    cfg = TrainConfig(f2_epochs=500, f2_patience=2, f2_batch_size=8, threads=1, lr=0.5)
    _, hist = train_f2(data, split["train"], split["val"], cfg, progress=False)
    # it stops after exactly ``patience`` epochs without a better validation loss
    assert hist["stopped_early"] and hist["epochs_run"] == hist["best_epoch"] + 2
    assert min(hist["val_loss"][hist["best_epoch"]:]) >= hist["best_val_loss"]


def test_f2_refuses_novel_episodes(data):
    novel = np.flatnonzero(data.object == 5)
    with pytest.raises(ValueError, match="novel"):
        train_f2(data, novel, novel, FAST, progress=False)


@pytest.fixture(scope="module")
def trained(data, split):
    f1, _ = train_f1(data, split["train"], split["val"], FAST, progress=False)
    f2, _ = train_f2(data, split["train"], split["val"], FAST, progress=False)
    return f1, f2


def test_checkpoint_round_trip(tmp_path, data, trained):
    f1, f2 = trained
    save_checkpoint(tmp_path, "paper", f1, f2, meta(data))
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "config.json", "digests.json", "f1.safetensors", "f2.safetensors"]
    ckpt = load_model(tmp_path, object_set_hash="set-a")
    for old, new in ((f1, ckpt.f1), (f2, ckpt.f2)):
        for key, value in old.state_dict().items():
            assert torch.equal(value, new.state_dict()[key]), key
    np.testing.assert_array_equal(ckpt.f1.predict_touch(data.image[:5]),
                                  f1.predict_touch(data.image[:5]))
    config = ckpt.checkpoint
    assert config["method"] == "paper" and config["sensor_names"] == list(SENSORS)
    assert config["f2_classes"] == ["obj00", "obj01", "obj02", "obj03"]
    assert config["train_config"]["lr"] == 1e-4 and "package_version" in config
    assert len(config["normalisation"]["f1"]["touch_std"]) == 19


def meta(data):
    return checkpoint_meta(data, train_config=FAST.to_dict())


@pytest.mark.parametrize(("field", "kwargs"), [
    ("sensor_names", {"sensor_names": SENSORS[::-1]}),
    ("hand_hash", {"hand_hash": "hand-b"}),
    ("object_set_hash", {"object_set_hash": "set-b"}),
    ("method", {"method": "joint"}),
])
def test_checkpoint_for_other_hand_or_objects_is_refused(tmp_path, data, trained, field, kwargs):
    save_checkpoint(tmp_path, "paper", *trained, meta(data))
    with pytest.raises(CheckpointError, match=field) as err:
        load_model(tmp_path, **kwargs)
    expected = next(iter(kwargs.values()))
    shown = list(expected) if isinstance(expected, tuple) else expected
    assert repr(shown) in str(err.value)  # both values are shown


def test_damaged_checkpoints_are_refused(tmp_path, data, trained):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_model(tmp_path / "nowhere")
    save_checkpoint(tmp_path, "paper", *trained, meta(data))
    (tmp_path / "f2.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="f2.safetensors"):
        load_model(tmp_path)
    (tmp_path / "config.json").write_text("{ broken")
    with pytest.raises(CheckpointError, match="config.json"):
        load_model(tmp_path)
    (tmp_path / "f1.safetensors").unlink()
    with pytest.raises(CheckpointError, match="lacks f1.safetensors"):
        load_model(tmp_path)


def test_checkpoint_with_edited_statistics_is_refused(tmp_path, data, trained):
    save_checkpoint(tmp_path, "paper", *trained, meta(data))
    config = json.loads((tmp_path / "config.json").read_text())
    config["normalisation"]["f2"]["input_mean"][0] += 1.0
    (tmp_path / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="config.json altered since it was written"):
        load_model(tmp_path)
    with pytest.warns(UserWarning, match="not checked"), pytest.raises(CheckpointError,
                                                                         match="input_mean"):
        load_model(tmp_path, verify=False)  # unverified, the statistics still disagree


def test_a_checkpoint_of_an_unregistered_method_is_refused(tmp_path, data, trained):
    save_checkpoint(tmp_path, "nope", *trained, meta(data))
    with pytest.raises(CheckpointError, match="unknown method 'nope'"):
        load_model(tmp_path)


def test_no_pickle_in_the_methods_code():
    for path in Path(paper_networks.__file__).parent.glob("*.py"):
        text = path.read_text()
        assert "torch.load" not in text and "import pickle" not in text, path.name


def test_progress_is_plain_lines_off_a_terminal_and_silent_when_off(data, split, capsys):
    train_f2(data, split["train"], split["val"], FAST, progress=True)
    err = capsys.readouterr().err
    assert "\r" not in err and err.splitlines() and all(
        line.startswith("f2") for line in err.splitlines())
    train_f2(data, split["train"], split["val"], FAST, progress=False)
    assert capsys.readouterr().err == ""
