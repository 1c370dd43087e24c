"""reproduce / train / evaluate end to end on a tiny real dataset."""

import json

import pytest
import trimesh

from darkdrawer.cli import main
from darkdrawer.dataset.generation import GenerateConfig, generate
from darkdrawer.methods.checkpoint import CheckpointError

TINY = GenerateConfig(episodes_per_object=6, steps=100, seed=1, unit_size=6)


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "tiny.zarr"
    generate(TINY, path, show_progress=False)
    return path


def test_reproduce_quick_writes_results_report_and_plots(tiny_store, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["reproduce", "--quick", "--data", str(tiny_store), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "Table 3" in printed
    results = json.loads((out / "results.json").read_text())
    assert set(results) >= {"table1", "table2", "table3", "config", "dataset"}
    assert set(results["table1"]) == {"ground_truth_haptics", "predicted_haptics"}
    assert set(results["table2"]) == {"1", "10", "100", "500"}
    for p in ("2", "3", "5"):
        row = results["table3"][p]
        assert 0 <= row["raw"][0] <= 1 and 0 <= row["embedded"][0] <= 1
        assert row["chance"] == pytest.approx(1 / int(p))
    assert (out / "report.md").exists()
    assert len(list(out.glob("*.png"))) >= 4


def test_train_then_evaluate_and_a_mismatched_checkpoint_is_refused(tiny_store, tmp_path,
                                                                      capsys):
    ckpt = tmp_path / "ckpt"
    assert main(["train", "--quick", "--data", str(tiny_store), "--out", str(ckpt)]) == 0
    assert (ckpt / "f1.safetensors").exists() and (ckpt / "config.json").exists()
    capsys.readouterr()
    assert main(["evaluate", "--quick", "--data", str(tiny_store), "--checkpoint", str(ckpt),
                 "--out", str(tmp_path / "eval.json")]) == 0
    assert "table3" in json.loads((tmp_path / "eval.json").read_text())
    # a store of another object set: the checkpoint is refused with a clear error
    folder = tmp_path / "meshes"
    folder.mkdir()
    for i, size in enumerate((0.05, 0.07, 0.09)):
        trimesh.creation.box((size, 0.04, 0.05)).export(folder / f"block{i}.stl")
    other = tmp_path / "other.zarr"
    generate(GenerateConfig(object_set=f"folder:{folder}", episodes_per_object=3, steps=30),
             other, show_progress=False)
    from darkdrawer.pipeline import evaluate

    with pytest.raises(CheckpointError, match="object"):
        evaluate(other, ckpt, quick=True, progress=False)


def test_a_url_store_round_trips_through_generate_inspect_and_train(tmp_path, capsys):
    url = "memory://reproduce/tiny.zarr"
    assert main(["generate", "--episodes-per-object", "6", "--steps", "100", "--seed", "1",
                 "--unit-size", "6", "--out", url]) == 0
    assert main(["inspect", url]) == 0
    assert main(["train", "--quick", "--data", url, "--out", str(tmp_path / "ckpt")]) == 0
    assert (tmp_path / "ckpt" / "f1.safetensors").exists()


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
