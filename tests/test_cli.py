"""The command line, as a user runs it: JSON schemas, files written, clear errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from darkdrawer.cli import main
from darkdrawer.sim import hand


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_hand_json(capsys):
    facts = _json(capsys, ["hand", "--json"])
    assert set(facts) >= {"joints", "actuators", "couplings", "touch_sensors"}
    assert len(facts["joints"]) == 22 and len(facts["actuators"]) == 16
    assert facts["touch_sensors"] == list(hand.TOUCH_SENSORS)
    assert all(set(j) >= {"name", "range"} for j in facts["joints"])
    assert all(set(a) >= {"name", "ctrlrange"} for a in facts["actuators"])


def test_objects_json(capsys):
    listing = _json(capsys, ["objects", "--json"])
    rows = listing["objects"]
    assert len(rows) == 25
    assert sum(r["split"] == "train" for r in rows) == 11
    assert all(set(r) >= {"name", "split", "size_m", "parts"} for r in rows)


def test_show_writes_pictures_and_video(tmp_path, capsys):
    assert main(["show", "--object", "cone", "--steps", "60", "--out", str(tmp_path)]) == 0
    for name in ("scene.png", "image.png", "touch.png"):
        assert (tmp_path / name).stat().st_size > 500
    assert any((tmp_path / f"routine.{ext}").exists() for ext in ("mp4", "gif"))
    touch = np.load(tmp_path / "touch.npy")
    assert touch.shape == (60, 19)


def test_probe_json(capsys):
    result = _json(capsys, ["probe", "--episodes", "3", "--steps", "80", "--json"])
    assert 0.0 <= result["accuracy"] <= 1.0
    assert len(result["per_object"]) == 25


def test_unknown_object_is_a_clear_error(tmp_path, capsys):
    assert main(["show", "--object", "spaceship", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "spaceship" in err and "mug" in err


@pytest.mark.parametrize("argv", [
    ["probe", "--episodes", "1"],
    ["objects", "--set", "nosuchset"],
    ["generate", "--episodes-per-object", "0", "--out", "x.zarr"],
])
def test_bad_values_are_clear_errors(argv, capsys):
    assert main(argv) == 2
    assert "error:" in capsys.readouterr().err


def test_objects_out_draws_each_objects_collision_parts(tmp_path, capsys, monkeypatch):
    import trimesh

    monkeypatch.setenv("DARKDRAWER_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(folder / "block.stl")
    trimesh.creation.icosphere(2).export(folder / "ball.stl")
    out = tmp_path / "parts"
    assert main(["objects", "--set", f"folder:{folder}", "--json", "--out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)["objects"]
    assert [r["name"] for r in rows] == ["ball", "block"]
    for row in rows:
        assert row["parts_png"] == str(out / f"{row['name']}_parts.png")
        assert (out / f"{row['name']}_parts.png").stat().st_size > 5000


COMMANDS = ["hand", "objects", "show", "probe", "generate", "inspect", "bench", "methods",
            "reproduce", "train", "evaluate", "retrieve", "tune-grasp", "grasp-score"]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_commands_help_parses(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: darkdrawer {command} ")


def test_the_full_parser_knows_every_command():
    from darkdrawer.cli import build_parser

    actions = [a for a in build_parser()._actions if a.dest == "command"]
    assert list(actions[0].choices) == COMMANDS


HEAVY = ("mujoco", "torch", "zarr", "trimesh", "scipy")


def _loaded_after(argv: list[str]) -> list[str]:
    """The heavy modules loaded by a fresh interpreter that ran ``darkdrawer ARGV``."""
    code = ("import sys\nfrom darkdrawer.cli import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit:\n    pass\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    run = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         check=True)
    return run.stdout.splitlines()[-1].split()


def test_help_and_hand_import_only_what_they_need():
    assert _loaded_after(["--help"]) == []
    assert _loaded_after(["hand", "--json"]) == ["mujoco"]


def test_methods_fits_100_columns_with_every_summary_whole(capsys):
    from darkdrawer.methods.registry import METHODS

    assert main(["methods"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(len(line) for line in lines) <= 100
    start = lines[0].index("summary")
    text = " ".join(line[start:].strip() for line in lines[2:])
    assert text == " ".join(m.description.summary for m in METHODS.values())


def _options(argv: list[str]):
    from darkdrawer.cli import build_parser
    from darkdrawer.cli.common import _run_options

    return _run_options(build_parser(only=argv[:1]).parse_args(argv))


def test_the_run_options_are_one_value_built_from_the_arguments():
    from darkdrawer.options import RunOptions

    given = ["--workers", "3", "--executor", "ray", "--address", "auto", "--device", "cpu",
             "--threads", "4", "--skip-verify"]
    assert _options(["reproduce", "--out", "x", *given]) == RunOptions(
        workers=3, executor="ray", address="auto", device="cpu", threads=4, verify=False)
    assert _options(["train", "--data", "d", "--out", "x"]) == RunOptions()
    assert _options(["generate", "--out", "x", "--workers", "2", "--device", "cuda"]) == \
        RunOptions(workers=2, device="cuda")


def test_the_drawer_commands_default_to_every_core_here_and_every_cpu_on_ray():
    from darkdrawer.cli import build_parser
    from darkdrawer.cli.drawer import _pool_options
    from darkdrawer.sim.simulate import default_threads

    def workers(argv):
        return _pool_options(build_parser(only=argv[:1]).parse_args(argv)).workers

    assert workers(["retrieve"]) == default_threads()
    assert workers(["tune-grasp", "--workers", "2"]) == 2
    assert workers(["grasp-score", "--executor", "ray"]) is None


@pytest.mark.parametrize(("field", "value", "message"), [
    ("workers", 0, "workers must be >= 1, got 0"),
    ("executor", "slurm", "executor must be one of local, ray, got 'slurm'"),
    ("device", "tpu", "device must be one of auto, cpu, cuda, got 'tpu'"),
    ("threads", 0, "threads must be >= 1, got 0"),
])
def test_a_bad_run_option_is_refused_by_name(field, value, message):
    from darkdrawer.options import RunOptions

    with pytest.raises(ValueError, match=message):
        RunOptions(**{field: value}).validate()


def test_a_bad_workers_count_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "x.zarr"
    argv = ["generate", "--episodes-per-object", "1", "--steps", "60", "--out", str(out)]
    assert main([*argv, "--workers", "0"]) == 2
    assert capsys.readouterr().err.strip() == \
        "darkdrawer generate: error: workers must be >= 1, got 0"
    assert not out.exists()
