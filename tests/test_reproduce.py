"""reproduce / train / evaluate end to end on a tiny real dataset."""

import json

import numpy as np
import pytest
import trimesh

from darkdrawer.cli import main
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.generation import generate
from darkdrawer.dataset.store import load_episodes
from darkdrawer.evaluation.figures import FIGURES
from darkdrawer.evaluation.report import format_tables
from darkdrawer.methods.checkpoint import CheckpointError
from darkdrawer.methods.protocol import store_fingerprint
from darkdrawer.objects import load_object_set
from darkdrawer.pipeline import evaluate

TINY = GenerateConfig(episodes_per_object=4, steps=100, seed=1, unit_size=4)


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "tiny.zarr"
    generate(TINY, path, show_progress=False)
    return path


def test_reproduce_quick_writes_results_report_and_plots(tiny_store, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["reproduce", "--quick", "--data", str(tiny_store), "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert format_tables(results) in capsys.readouterr().out  # printed: the file's tables
    assert set(results["table1"]) == {"ground_truth_haptics", "predicted_haptics"}
    assert set(results["table2"]) == {"1", "10", "100", "500"}
    assert results["table2_steps"] == {"1": 1, "10": 10, "100": 100, "500": 100}
    for p in ("2", "3", "5"):
        row = results["table3"][p]
        for space in ("raw", "embedded"):  # each row: the mean and spread of its trials
            assert row[space] == pytest.approx([np.mean(row["trials"][space]),
                                                np.std(row["trials"][space])])
        assert row["chance"] == pytest.approx(1 / int(p))
    # retrieval over the 14 novel objects x 4 episodes, both ways, beside Table 3
    assert results["retrieval"]["gallery"] == {"items": 56, "objects": 14}
    assert set(results["retrieval"]) >= {"image_to_touch", "touch_to_image"}
    assert results["retrieval"]["touch_to_image"]["chance"]["recall@1"] == pytest.approx(4 / 56)
    default = load_object_set("default")
    assert results["dataset"]["novel_objects"] == default.split("novel").names
    assert results["novel_pool"]["objects"] == default.split("novel").names
    assert sorted(p.name for p in out.glob("*.png")) == sorted(FIGURES)
    assert all((out / name).stat().st_size > 1000 for name in FIGURES)
    report = (out / "report.md").read_text()
    assert all(f"({name})" in report for name in FIGURES)


def test_train_then_evaluate_and_a_mismatched_checkpoint_is_refused(tiny_store, tmp_path,
                                                                      capsys):
    ckpt = tmp_path / "ckpt"
    assert main(["train", "--quick", "--data", str(tiny_store), "--out", str(ckpt)]) == 0
    default, data = load_object_set("default"), load_episodes(tiny_store)
    assert data.object_hashes == tuple(o.content_hash() for o in default)  # stored per object
    config = json.loads((ckpt / "config.json").read_text())
    assert config["train_objects"] == default.split("train").names
    assert config["train_object_hashes"] == [o.content_hash() for o in default.split("train")]
    capsys.readouterr()
    assert main(["evaluate", "--quick", "--data", str(tiny_store), "--checkpoint", str(ckpt),
                 "--out", str(tmp_path / "eval.json")]) == 0
    written = json.loads((tmp_path / "eval.json").read_text())
    again = evaluate(tiny_store, ckpt, quick=True, progress=False)  # the same, deterministic
    assert written["table1"] == again["table1"] and written["table3"] == again["table3"]
    assert written["retrieval"] == again["retrieval"]  # evaluate prints retrieval too
    # a store of another object set: the checkpoint is refused with a clear error
    folder = tmp_path / "meshes"
    folder.mkdir()
    for i, size in enumerate((0.05, 0.07, 0.09)):
        trimesh.creation.box((size, 0.04, 0.05)).export(folder / f"block{i}.stl")
    other = tmp_path / "other.zarr"
    generate(GenerateConfig(object_set=f"folder:{folder}", episodes_per_object=3, steps=30),
             other, show_progress=False)
    with pytest.raises(CheckpointError, match="object_set_hash="):
        evaluate(other, ckpt, quick=True, progress=False)


def test_a_url_store_round_trips_through_generate_inspect_and_train(tiny_store, tmp_path,
                                                                     capsys):
    url = "memory://reproduce/tiny.zarr"
    assert main(["generate", "--episodes-per-object", "4", "--steps", "100", "--seed", "1",
                 "--unit-size", "4", "--out", url]) == 0
    remote, local = load_episodes(url), load_episodes(tiny_store)  # TINY's config, by URL
    np.testing.assert_array_equal(remote.touch, local.touch)
    np.testing.assert_array_equal(remote.seed, local.seed)
    assert main(["inspect", url]) == 0
    assert main(["train", "--quick", "--data", url, "--out", str(tmp_path / "ckpt")]) == 0
    config = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert config["store"]["fingerprint"] == store_fingerprint(local)


def test_train_refuses_a_damaged_store_unless_told_to_skip(tiny_store, tmp_path, capsys):
    import shutil

    damaged = tmp_path / "damaged.zarr"
    shutil.copytree(tiny_store, damaged)
    (damaged / "image" / "c" / "2" / "0" / "0").unlink()
    assert main(["train", "--quick", "--data", str(damaged), "--out", str(tmp_path / "c")]) == 2
    assert "image/c/2/0/0: chunk missing" in capsys.readouterr().err
    from darkdrawer.dataset.store import StoreWarning

    with pytest.warns(StoreWarning, match="not verified"):
        assert main(["train", "--quick", "--skip-verify", "--data", str(damaged),
                     "--out", str(tmp_path / "c")]) == 0


@pytest.mark.heavy
def test_device_cpu_trains_todays_weights_and_cuda_without_cuda_is_clear(tiny_store, tmp_path,
                                                                           capsys):
    import torch
    from safetensors.torch import load_file

    for device in ("cpu", "auto"):
        assert main(["train", "--quick", "--data", str(tiny_store), "--device", device,
                     "--out", str(tmp_path / device)]) == 0
    if torch.cuda.is_available():
        return  # "auto" trained on the GPU: not the CPU's weights
    for name in ("f1.safetensors", "f2.safetensors"):
        a, b = (load_file(str(tmp_path / d / name)) for d in ("cpu", "auto"))
        assert all(torch.equal(a[k], b[k]) for k in a)
    capsys.readouterr()
    assert main(["train", "--quick", "--data", str(tiny_store), "--device", "cuda",
                 "--out", str(tmp_path / "cuda")]) == 2
    assert "no CUDA device" in capsys.readouterr().err
