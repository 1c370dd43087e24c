"""Nothing is lost: every ``--out`` is checked before the work (darkdrawer.artefacts), artefacts
are verified when read (checkpoint digests, a store's attribute digest), and a bad value names
its option and leaves nothing behind."""

import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys

import pytest
import zarr

from darkdrawer.cli import main
from darkdrawer.dataset.store import StoreError, load_episodes
from darkdrawer.dataset.validate import inspect_store
from darkdrawer.methods.checkpoint import CheckpointError
from darkdrawer.methods.registry import load_model


def status(argv: list[str]) -> int:
    """A command's exit status, argparse's refusals included."""
    try:
        return main(argv)
    except SystemExit as err:
        return err.code


@pytest.fixture(scope="module")
def store(tmp_path_factory, write_store, make_data):
    """A small complete store (synthetic episodes)."""
    return write_store(tmp_path_factory.mktemp("s") / "s.zarr", make_data(episodes=8, steps=20))


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, store):
    """A checkpoint of ``store``'s objects (the contrastive method's quick profile)."""
    from darkdrawer.options import RunOptions
    from darkdrawer.pipeline import train

    return train(store, tmp_path_factory.mktemp("c") / "ckpt", method="contrastive", quick=True,
                 progress=False, options=RunOptions(threads=1))


def user_folder(path):
    """A folder of a user's own files (not an artefact of any kind)."""
    (path / "sub").mkdir(parents=True)
    (path / "keep.txt").write_text("mine")
    (path / "sub" / "a.txt").write_text("mine too")
    return path


def files(path) -> dict:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*"))
            if p.is_file()}


# every command that takes --out (or writes a named output), its argv with {out} for the output
# and whether it is a file; the store and checkpoint are filled in by the test
COMMANDS = {
    "generate": (["generate", "--episodes-per-object", "1", "--steps", "40", "--out", "{out}"],
                 "folder"),
    "train": (["train", "--data", "{store}", "--out", "{out}", "--quick"], "folder"),
    "reproduce": (["reproduce", "--quick", "--data", "{store}", "--out", "{out}"], "folder"),
    "evaluate": (["evaluate", "--data", "{store}", "--checkpoint", "{checkpoint}", "--out",
                  "{out}"], "file"),
    "export": (["export", "{store}", "--out", "{out}"], "folder"),
    "record": (["record", "--p", "2", "--episodes", "1", "--out", "{out}"], "folder"),
    "tune-grasp": (["tune-grasp", "--candidates", "1", "--trials", "1", "--confirm", "1",
                    "--out", "{out}"], "file"),
    "show": (["show", "--object", "mug", "--steps", "40", "--out", "{out}"], "folder"),
    "objects": (["objects", "--out", "{out}"], "folder"),
    "retrieve --video": (["retrieve", "--p", "2", "--trials", "1", "--video", "{out}"], "file"),
    "retrieve --video-failures": (["retrieve", "--p", "2", "--trials", "1",
                                   "--video-failures", "{out}"], "folder"),
}
OVERWRITES = {"generate", "train", "reproduce", "export", "record"}


def argv_of(name, out, store, checkpoint, overwrite=False):
    argv, _ = COMMANDS[name]
    filled = [a.format(out=out, store=store, checkpoint=checkpoint) for a in argv]
    return filled + (["--overwrite"] if overwrite else [])


@pytest.mark.parametrize("name", COMMANDS)
def test_no_out_writes_over_what_is_not_its_own(name, tmp_path, store, checkpoint, capsys,
                                                monkeypatch):
    """Onto a user's folder (or file), with and without --overwrite; onto the working folder;
    onto an artefact of another kind: refused by name, exit 2, every file as it was."""
    monkeypatch.chdir(tmp_path)
    kind = COMMANDS[name][1]
    if kind == "folder":
        foreign = user_folder(tmp_path / "mine")
    else:  # a user's file where the result would go, under the result's own suffix
        foreign = tmp_path / ("notes.mp4" if "video" in name else "notes.json")
        foreign.write_text("not a result")
    other = checkpoint if name != "train" else store  # an artefact, but not this one's kind
    before = {p: files(p.parent) for p in (foreign, other)}
    for out, overwrite in [(foreign, False), (foreign, True), (tmp_path, False),
                           (other, False), (other, True)]:
        if overwrite and name not in OVERWRITES:
            continue
        assert status(argv_of(name, out, store, checkpoint, overwrite)) == 2, (out, overwrite)
        err = capsys.readouterr().err
        assert str(out) in err or "working folder" in err, err
        for p, kept in before.items():
            assert files(p.parent) == kept, (name, out)


def test_generate_into_a_users_folder_keeps_it_and_into_a_new_one_writes(tmp_path, capsys):
    """The reported case: `generate --out DIR` onto a folder of the user's files deleted them;
    now refused. A new folder (and an empty one) is written as before."""
    mine = user_folder(tmp_path / "DIR")
    before = files(mine)
    argv = ["generate", "--set", "procedural:1", "--episodes-per-object", "1", "--steps", "40",
            "--unit-size", "8"]
    assert status([*argv, "--out", str(mine)]) == 2
    assert "is not a darkdrawer dataset store" in capsys.readouterr().err
    assert files(mine) == before
    (tmp_path / "empty").mkdir()
    for out in ("new.zarr", "empty"):
        assert status([*argv, "--out", str(tmp_path / out)]) == 0
        assert inspect_store(tmp_path / out)["ok"]
    assert status([*argv, "--out", str(tmp_path / "new.zarr"), "--overwrite"]) == 0


def test_train_replaces_its_own_run_and_refuses_another_methods(tmp_path, store, capsys):
    """The same training again replaces its checkpoint; a checkpoint of another method (or
    seed) there is refused unless --overwrite."""
    out = str(tmp_path / "run")
    argv = ["train", "--data", str(store), "--out", out, "--quick", "--threads", "1"]
    assert status([*argv, "--method", "contrastive"]) == 0
    kept = files(tmp_path / "run")
    assert status(argv) == 2
    assert "of another run is there; pass --overwrite" in capsys.readouterr().err
    assert files(tmp_path / "run") == kept
    assert status([*argv, "--method", "contrastive"]) == 0  # the same run again
    assert status([*argv, "--overwrite"]) == 0
    assert json.loads((tmp_path / "run" / "config.json").read_text())["method"] == "paper"


@pytest.mark.parametrize("name", ["f1.safetensors", "f2.safetensors", "config.json"])
def test_a_checkpoint_altered_after_it_was_written_is_refused(name, tmp_path, checkpoint, store,
                                                              capsys):
    """100 bytes flipped in any of its files: load_model, evaluate and retrieve refuse it,
    naming the file; --skip-verify reads it with a warning."""
    ckpt = tmp_path / "ckpt"
    shutil.copytree(checkpoint, ckpt)
    raw = bytearray((ckpt / name).read_bytes())
    middle = len(raw) // 2
    raw[middle:middle + 100] = bytes(b ^ 0xFF for b in raw[middle:middle + 100])
    if name == "config.json":  # still JSON: an object renamed instead
        config = json.loads((ckpt / name).read_text())
        config["object_names"][0] = "renamed"
        raw = json.dumps(config).encode()
    (ckpt / name).write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match=f"{name} altered since it was written"):
        load_model(ckpt)
    for argv in (["evaluate", "--data", str(store), "--checkpoint", str(ckpt)],
                 ["retrieve", "--checkpoint", str(ckpt), "--trials", "1", "--p", "2"]):
        assert status(argv) == 2
        assert f"{name} altered" in capsys.readouterr().err
    (ckpt / "digests.json").unlink()
    with pytest.raises(CheckpointError, match="no readable digests.json"):
        load_model(ckpt)
    with pytest.warns(UserWarning, match="not checked"), contextlib.suppress(CheckpointError):
        load_model(ckpt, verify=False)  # the damage itself may still break the loading


def test_an_edited_zarr_json_is_named_by_inspect_and_refused_by_loaders(tmp_path, store,
                                                                          capsys):
    """An object renamed in a store's zarr.json: inspect says so (exit 1), every loader refuses
    the store, --skip-verify reads it with a warning."""
    edited = tmp_path / "edited.zarr"
    shutil.copytree(store, edited)
    root = zarr.open_group(str(edited), mode="r+")
    objects = dict(root.attrs["object_set"])
    objects["names"] = ["renamed", *objects["names"][1:]]
    root.attrs["object_set"] = objects
    report = inspect_store(edited)
    assert not report["ok"] and any("attributes" in p and "altered" in p
                                    for p in report["problems"])
    assert status(["inspect", str(edited)]) == 1
    capsys.readouterr()
    with pytest.raises(StoreError, match="altered after it was written"):
        load_episodes(edited)
    assert status(["train", "--data", str(edited), "--out", str(tmp_path / "r")]) == 2
    assert "altered after it was written" in capsys.readouterr().err
    with pytest.warns(UserWarning, match="not verified"):
        assert load_episodes(edited, verify=False).object_names[0] == "renamed"


def test_a_query_that_is_not_an_image_is_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not an image")
    assert status(["retrieve", "--query", str(tmp_path / "notes.txt")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("darkdrawer retrieve: error: --query") and "not an image" in err
    assert len(err.splitlines()) == 1


def test_record_overwrites_its_own_dataset_only_when_told(tmp_path, capsys):
    """record --overwrite, as documented: a LeRobot dataset there is replaced when asked."""
    out = str(tmp_path / "rec")
    argv = ["record", "--p", "2", "--episodes", "1", "--attempts", "1", "--out", out, "--json"]
    assert status(argv) == 0
    assert status(argv) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    assert status([*argv, "--overwrite"]) == 0
    assert (tmp_path / "rec" / "meta" / "info.json").is_file()


def unprivileged() -> list[str]:
    """The prefix that runs a command without the capability to write where permissions say
    no (root's CAP_DAC_OVERRIDE), so that a read-only folder is read-only to it."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("needs setpriv to drop root's capabilities")
    return ["setpriv", "--bounding-set=-dac_override,-dac_read_search", "--inh-caps=-all"]


def test_a_read_only_output_is_refused_before_any_work(tmp_path, store, checkpoint):
    """Every --out into a folder that cannot be written: refused at once, naming it, by every
    command (in one process, before any of them has loaded torch for its work)."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    argvs = {name: argv_of(name, locked / "out", store, checkpoint) for name in COMMANDS}
    script = ("import json, sys\nfrom darkdrawer.cli import main\nout = {}\n"
              "for name, argv in json.loads(sys.argv[1]).items():\n"
              "    try:\n        out[name] = main(argv)\n"
              "    except SystemExit as err:\n        out[name] = err.code\n"
              "print(json.dumps([out, 'torch' in sys.modules]))\n")
    try:
        done = subprocess.run([*unprivileged(), sys.executable, "-c", script, json.dumps(argvs)],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
    finally:
        locked.chmod(0o755)
    assert json.loads(done.stdout.splitlines()[-1]) == [dict.fromkeys(COMMANDS, 2), False], \
        done.stderr
    assert done.stderr.count(f"cannot write into {locked}") == len(COMMANDS), done.stderr
    assert list(locked.iterdir()) == []


def test_a_result_that_cannot_be_written_at_the_end_is_still_shown(tmp_path, store, checkpoint,
                                                                     capsys, monkeypatch):
    """evaluate whose --out cannot be written once the work is done (it could when checked):
    the results are printed all the same, one line names the path, exit 2."""
    from pathlib import Path

    out = tmp_path / "results.json"
    write = Path.write_text

    def refuse(self, *args, **kwargs):
        if self == out:
            raise PermissionError(13, "Permission denied")
        return write(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", refuse)
    argv = ["evaluate", "--data", str(store), "--checkpoint", str(checkpoint), "--quick",
            "--out", str(out)]
    assert status(argv) == 2
    shown = capsys.readouterr()
    results = json.loads(shown.out)
    assert "table3" in results and f"could not write {out}" in shown.err
    assert results["identifier"] == identity(checkpoint, "contrastive")


def identity(checkpoint, method) -> dict:
    """How a result names the checkpoint that produced it."""
    digest = hashlib.sha256((checkpoint / "digests.json").read_bytes()).hexdigest()
    return {"kind": "checkpoint", "shipped": None, "checkpoint": str(checkpoint),
            "method": method, "digest": digest}


def test_a_drawer_result_names_the_identifier_that_produced_it(checkpoint, capsys):
    """retrieve --json: the checkpoint (folder, method, digest), or the baseline by name."""
    for argv, expected in ((["--checkpoint", str(checkpoint)], identity(checkpoint, "contrastive")),
                           (["--checkpoint", "pixel-template"],
                            {"kind": "baseline", "name": "pixel-template"})):
        assert status(["retrieve", "--p", "2", "--trials", "1", "--attempts", "1", "--workers",
                       "1", "--json", *argv]) == 0
        assert json.loads(capsys.readouterr().out)["identifier"] == expected
