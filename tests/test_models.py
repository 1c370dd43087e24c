"""f1/f2 networks, their training (determinism, early stopping) and checkpoints."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from darkdrawer import evaluate, models, train
from darkdrawer.dataset import EpisodeData
from darkdrawer.models import F1, F2, CheckpointError, F2Config, load_checkpoint, save_checkpoint
from darkdrawer.train import TrainConfig, checkpoint_meta, train_f1, train_f2

SENSORS = tuple(f"touch_{i}" for i in range(19))


def make_data(n_objects=6, n_train=4, episodes=10, steps=12, seed=0) -> EpisodeData:
    """Objects as discs of their own size and brightness; touch = per-object prototype + noise."""
    rng = np.random.default_rng(seed)
    protos = rng.gamma(2.0, 1.0, (n_objects, 19))
    obj = np.repeat(np.arange(n_objects), episodes)
    yy, xx = np.mgrid[:64, :64] - 31.5
    radius = np.linspace(8, 28, n_objects)
    image = np.zeros((len(obj), 64, 64), np.uint8)
    for i, o in enumerate(obj):
        centre = rng.normal(0, 2, 2)
        image[i][np.hypot(xx - centre[0], yy - centre[1]) <= radius[o]] = 100 + 20 * o
    touch = protos[obj][:, None, :] + rng.normal(0, 0.3, (len(obj), steps, 19))
    return EpisodeData(
        touch=np.maximum(touch, 0).astype(np.float32), image=image, object=obj,
        object_names=tuple(f"obj{i}" for i in range(n_objects)),
        object_splits=tuple("train" if i < n_train else "novel" for i in range(n_objects)),
        sensor_names=SENSORS, object_set_hash="set-a", hand_hash="hand-a")


@pytest.fixture(scope="module")
def data():
    return make_data()


@pytest.fixture(scope="module")
def split(data):
    return evaluate.paper_splits(data, seed=0)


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
    assert np.abs(target).max() <= models.TARGET_CLIP
    assert np.quantile(np.abs(target), models.TARGET_QUANTILE) == pytest.approx(
        models.TARGET_RANGE, rel=1e-3)
    inside = np.abs(target).max(axis=1) < models.TARGET_CLIP  # not clipped: exact inverse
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


def test_f2_training_loss_falls_and_best_weights_are_kept(data, split):
    f2, hist = train_f2(data, split["train"], split["val"], FAST, progress=False)
    assert hist["train_loss"][-1] < 0.5 * hist["train_loss"][0]
    assert hist["epochs_run"] == 30 and 1 <= hist["best_epoch"] <= 30
    x = torch.from_numpy(data.mean_touch()[split["val"]])
    y = torch.from_numpy(train.class_labels(data, split["val"]))
    with torch.no_grad():
        val = float(torch.nn.functional.cross_entropy(f2(x), y))
    assert val == pytest.approx(hist["best_val_loss"], rel=1e-5)


def test_early_stopping_stops(data, split):
    cfg = TrainConfig(f2_epochs=500, f2_patience=2, f2_batch_size=8, threads=1, lr=0.5)
    _, hist = train_f2(data, split["train"], split["val"], cfg, progress=False)
    assert hist["stopped_early"] and hist["epochs_run"] < 500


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
    save_checkpoint(tmp_path, f1, f2, checkpoint_meta(data, FAST))
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "config.json", "f1.safetensors", "f2.safetensors"]
    ckpt = load_checkpoint(tmp_path, expect_sensor_names=SENSORS, expect_hand_hash="hand-a",
                           expect_object_set_hash="set-a")
    for old, new in ((f1, ckpt.f1), (f2, ckpt.f2)):
        for key, value in old.state_dict().items():
            assert torch.equal(value, new.state_dict()[key]), key
    np.testing.assert_array_equal(ckpt.f1.predict_touch(data.image[:5]),
                                  f1.predict_touch(data.image[:5]))
    config = ckpt.config
    assert config["method"] == "paper" and config["sensor_names"] == list(SENSORS)
    assert config["f2_classes"] == ["obj0", "obj1", "obj2", "obj3"]
    assert config["train_config"]["lr"] == 1e-4 and "package_version" in config
    assert len(config["normalisation"]["f1"]["touch_std"]) == 19


@pytest.mark.parametrize(("field", "kwargs"), [
    ("sensor_names", {"expect_sensor_names": SENSORS[::-1]}),
    ("hand_hash", {"expect_hand_hash": "hand-b"}),
    ("object_set_hash", {"expect_object_set_hash": "set-b"}),
])
def test_checkpoint_for_other_hand_or_objects_is_refused(tmp_path, data, trained, field, kwargs):
    save_checkpoint(tmp_path, *trained, checkpoint_meta(data, FAST))
    with pytest.raises(CheckpointError, match=field) as err:
        load_checkpoint(tmp_path, **kwargs)
    expected = next(iter(kwargs.values()))
    shown = list(expected) if isinstance(expected, tuple) else expected
    assert repr(shown) in str(err.value)  # both values are shown


def test_damaged_checkpoints_are_refused(tmp_path, data, trained):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nowhere")
    save_checkpoint(tmp_path, *trained, checkpoint_meta(data, FAST))
    (tmp_path / "f2.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="f2.safetensors"):
        load_checkpoint(tmp_path)
    (tmp_path / "config.json").write_text("{ broken")
    with pytest.raises(CheckpointError, match="config.json"):
        load_checkpoint(tmp_path)
    (tmp_path / "f1.safetensors").unlink()
    with pytest.raises(CheckpointError, match="lacks f1.safetensors"):
        load_checkpoint(tmp_path)


def test_checkpoint_with_edited_statistics_is_refused(tmp_path, data, trained):
    save_checkpoint(tmp_path, *trained, checkpoint_meta(data, FAST))
    config = json.loads((tmp_path / "config.json").read_text())
    config["normalisation"]["f2"]["input_mean"][0] += 1.0
    (tmp_path / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="input_mean"):
        load_checkpoint(tmp_path)


def test_no_pickle_in_the_model_code():
    src = Path(models.__file__).parent
    for name in ("models.py", "train.py", "evaluate.py", "report.py"):
        text = (src / name).read_text()
        assert "torch.load" not in text and "import pickle" not in text, name


def test_progress_is_plain_lines_off_a_terminal_and_silent_when_off(data, split, capsys):
    train_f2(data, split["train"], split["val"], FAST, progress=True)
    err = capsys.readouterr().err
    assert "\r" not in err and err.splitlines() and all(
        line.startswith("f2") for line in err.splitlines())
    train_f2(data, split["train"], split["val"], FAST, progress=False)
    assert capsys.readouterr().err == ""
