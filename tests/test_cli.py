"""The command line, as a user runs it: JSON schemas, files written, clear errors."""

import json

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

    result = _json(capsys, ["probe", "--episodes", "3", "--steps", "80", "--json"])
    assert result == probe(load_object_set("default"), episodes=3, steps=80, progress=False)
    assert len(result["per_object"]) == 25 and result["chance"] == 1 / 25
    assert result["accuracy"] == pytest.approx(np.mean(list(result["per_object"].values())))


def test_unknown_object_is_a_clear_error(tmp_path, capsys):
    assert main(["show", "--object", "spaceship", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "spaceship" in err and "mug" in err


@pytest.mark.parametrize(("argv", "message"), [
    (["probe", "--episodes", "1"], "darkdrawer probe: error: the probe needs at least 2 episodes"),
    (["objects", "--set", "nosuchset"],
     "darkdrawer objects: error: unknown object set 'nosuchset'; valid: 'default'"),
    (["generate", "--episodes-per-object", "0", "--out", "x.zarr"],
     "darkdrawer generate: error: episodes_per_object must be >= 1, got 0"),
])
def test_bad_values_are_clear_errors(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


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
