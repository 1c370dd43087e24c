"""The command line, as a user runs it: JSON schemas, files written, clear errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from darkdrawer.cli import main
from darkdrawer.objects import load_object_set
from darkdrawer.sim import hand


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_hand_json(capsys):
    """`hand --json` prints the library's hand facts: 22 joints, 16 actuators, 9 couplings."""
    facts = _json(capsys, ["hand", "--json"])
    assert facts == json.loads(json.dumps(hand.hand_facts()))
    assert len(facts["joints"]) == 22 and len(facts["actuators"]) == 16
    assert len(facts["couplings"]) == 9 and facts["touch_sensors"] == list(hand.TOUCH_SENSORS)


def test_objects_json(capsys):
    """`objects --json` prints the set's own description and hash: 25 objects, 11 for training."""
    listing = _json(capsys, ["objects", "--json"])
    default = load_object_set("default")
    assert listing == json.loads(json.dumps({"set": "default",
                                             "content_hash": default.content_hash(),
                                             "objects": default.describe()}))
    assert len(listing["objects"]) == 25
    assert sum(r["split"] == "train" for r in listing["objects"]) == 11


def test_show_writes_pictures_and_video(tmp_path, capsys):
    """`show`: the episode's touch and image are the simulator's for that pose (30 degrees by
    default), the figure and video at their sizes, one frame per VIDEO_STRIDE steps."""
    import imageio.v2 as imageio
    from PIL import Image

    from darkdrawer.sim import routine, scene, show, simulate

    assert main(["show", "--object", "cone", "--steps", "60", "--out", str(tmp_path)]) == 0
    model = scene.build_model(load_object_set("default")["cone"])
    pose = scene.z_rotation(np.deg2rad(30.0))
    touch = np.load(tmp_path / "touch.npy")
    assert touch.any()
    np.testing.assert_array_equal(touch, simulate.touch_loop(model, pose[None],
                                                             routine.controls(60))[0])
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "image.png")),
                                  simulate.object_images(model, pose[None])[0])
    assert Image.open(tmp_path / "scene.png").size == show.FIGURE_SIZE
    again = show.plot_touch(touch, tmp_path / "again.png", "cone, z-rotation 30 deg")
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "touch.png")),
                                  np.asarray(Image.open(again)))
    (video,) = [p for p in tmp_path.iterdir() if p.stem == "routine"]
    frames = imageio.mimread(video, memtest=False)
    assert len(frames) == len(range(0, 60, show.VIDEO_STRIDE))


def test_probe_json(capsys):
    """`probe --json` prints what the library's probe gives for the same arguments (computed
    again: deterministic); the accuracy is the mean of the objects' (equal counts of episodes)."""
    from darkdrawer.sim.probe import probe

    result = _json(capsys, ["probe", "--set", "solids:5", "--episodes", "2", "--steps", "40",
                            "--json"])
    assert result == probe(load_object_set("solids:5"), episodes=2, steps=40, progress=False)
    assert list(result["per_object"]) == load_object_set("solids:5").names
    assert result["chance"] == 1 / 5
    assert result["accuracy"] == pytest.approx(np.mean(list(result["per_object"].values())))


def test_unknown_object_is_a_clear_error(tmp_path, capsys):
    assert main(["show", "--object", "spaceship", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "spaceship" in err and "mug" in err


def exit_status(argv: list[str]) -> int:
    """The command's exit status, argparse's refusals (SystemExit) included."""
    try:
        return main(argv)
    except SystemExit as err:
        return err.code


@pytest.mark.parametrize(("argv", "message"), [
    (["probe", "--episodes", "1"], "darkdrawer probe: error: argument --episodes: must be >= 2"),
    (["objects", "--set", "nosuchset"],
     "darkdrawer objects: error: unknown object set 'nosuchset'; valid: 'default'"),
    (["objects", "--set", "folder:"], "darkdrawer objects: error: 'folder:' needs a path"),
    (["generate", "--episodes-per-object", "0", "--out", "x.zarr"],
     "darkdrawer generate: error: argument --episodes-per-object: must be >= 1, got 0"),
    (["generate", "--seed", "-1", "--out", "x.zarr"],
     "darkdrawer generate: error: argument --seed: must be >= 0, got -1"),
    (["generate", "--seed", "two", "--out", "x.zarr"],
     "darkdrawer generate: error: argument --seed: expected an integer, got 'two'"),
    (["record", "--episodes", "0", "--out", "x"],
     "darkdrawer record: error: argument --episodes: must be >= 1, got 0"),
    (["retrieve", "--p", "1"], "darkdrawer retrieve: error: argument --p: must be >= 2, got 1"),
])
def test_bad_values_are_clear_errors_naming_the_option(argv, message, capsys, tmp_path,
                                                        monkeypatch):
    """A bad value is one line naming its option, and nothing is created."""
    monkeypatch.chdir(tmp_path)
    assert exit_status(argv) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_objects_out_draws_each_objects_collision_parts(tmp_path, capsys, monkeypatch):
    """`objects --out`: each object's parts drawn, the library's picture pixel for pixel."""
    import trimesh
    from PIL import Image

    from darkdrawer.sim.show import draw_parts

    monkeypatch.setenv("DARKDRAWER_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((0.05, 0.04, 0.03)).export(folder / "block.stl")
    trimesh.creation.icosphere(2).export(folder / "ball.stl")
    out = tmp_path / "parts"
    assert main(["objects", "--set", f"folder:{folder}", "--json", "--out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)["objects"]
    objects = load_object_set(f"folder:{folder}")
    assert [r["name"] for r in rows] == ["ball", "block"]
    for row in rows:
        assert row["parts_png"] == str(out / f"{row['name']}_parts.png")
        picture = np.asarray(Image.open(out / f"{row['name']}_parts.png"))
        again = draw_parts(objects[row["name"]], tmp_path / "again.png")
        np.testing.assert_array_equal(picture, np.asarray(Image.open(again)))
        assert picture.shape[:2] == (360, 720) and (picture[..., :3] < 250).any()  # drawn


COMMANDS = ["hand", "objects", "show", "probe", "generate", "inspect", "export", "bench",
            "methods", "models", "reproduce", "train", "evaluate", "retrieve", "record",
            "tune-grasp", "grasp-score", "explore-train", "explore-eval"]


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


def test_version_is_the_package_version_written_once(capsys):
    """`--version` prints darkdrawer.__version__, the version pyproject.toml builds with."""
    import tomllib
    from pathlib import Path

    import darkdrawer

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out == f"{darkdrawer.__version__}\n"
    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "darkdrawer.__version__"}
    assert _loaded_after(["--version"]) == []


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
    from darkdrawer.processes import cores

    def workers(argv):
        return _pool_options(build_parser(only=argv[:1]).parse_args(argv)).workers

    assert workers(["retrieve"]) == cores()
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
