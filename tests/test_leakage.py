"""No training episode or object reaches a test: checkpoints keep their splits, stores that share
episodes are caught, a novel or validation pool holding a training object (by content hash,
whatever its name or pose) is refused by every entry point, selection never reads the test
pool, a mistyped store path is not a request to generate one."""

import dataclasses
import re

import numpy as np
import pytest

from darkdrawer.cli import main
from darkdrawer.dataset.store import EpisodeData, load_episodes
from darkdrawer.evaluation import run, select
from darkdrawer.methods.protocol import (
    LeakageError,
    ProtocolConfig,
    RunSettings,
    check_new_objects,
    check_pool,
    episode_ids,
    store_fingerprint,
)
from darkdrawer.methods.registry import METHODS
from darkdrawer.objects import load_object_set
from darkdrawer.options import RunOptions
from darkdrawer.pipeline import evaluate, reproduce

QUICK = RunSettings(threads=1, quick=True)
ONE_THREAD = RunOptions(threads=1)
TRAINED = "object(s) the checkpoint was trained on"
TRAINED_RE = re.escape(TRAINED)


@pytest.fixture(scope="module")
def default_novel():
    """The default set's novel objects: 14, more than a synthetic store's 12."""
    return load_object_set("default").split("novel")


@pytest.fixture(scope="module")
def same_objects(make_data, default_novel):
    """Synthetic data whose 12 objects stand for default's first 12 novel objects (their content
    hashes), named obj00..obj11: a checkpoint trained on it trained on bowl, can, cube, ..."""
    hashes = tuple(o.content_hash() for o in default_novel.objects[:12])
    return lambda **fields: make_data(object_hashes=hashes, **fields)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, same_objects, write_store):
    """A joint run on a 16-episode store; the store and the run folder."""
    root = tmp_path_factory.mktemp("leak")
    store = write_store(root / "full.zarr", same_objects(episodes=16))
    results = reproduce(root / "run", quick=True, options=ONE_THREAD, method="joint",
                        data_path=store, progress=False, figures=False)
    return store, root / "run", results


def renamed_in_new_poses(data: EpisodeData) -> EpisodeData:
    """Every object of ``data`` renamed and novel, its episodes in poses it was never seen in."""
    return dataclasses.replace(
        data, object_names=tuple(f"new{i}" for i in range(len(data.object_names))),
        object_splits=("novel",) * len(data.object_names), object_set_hash="set-b",
        seed=data.seed + np.uint64(1 << 40))


def test_episode_identity_is_shared_by_a_prefix_store_only(make_data):
    full, quick, other = make_data(episodes=16), make_data(episodes=6), make_data(seed=1)
    first = np.concatenate([np.arange(o * 16, o * 16 + 6) for o in range(12)])
    np.testing.assert_array_equal(episode_ids(quick), episode_ids(full, first))
    assert not np.isin(episode_ids(other), episode_ids(full)).any()
    assert store_fingerprint(full) == store_fingerprint(make_data(episodes=16))
    assert len({store_fingerprint(d) for d in (full, quick, other)}) == 3


def test_an_object_hash_is_its_geometry_not_its_name(default_novel):
    bowl = default_novel["bowl"]
    renamed = dataclasses.replace(bowl, name="dish", split="train", family="other")
    assert renamed.content_hash() == bowl.content_hash()
    assert bowl.scaled(1.01).content_hash() != bowl.content_hash()
    assert len({o.content_hash() for o in default_novel}) == len(default_novel)


def test_objects_are_compared_by_content_hash_else_by_name():
    record = {"train_objects": ["mug", "cup"], "train_object_hashes": ["h-mug", "h-cup"]}
    check_new_objects(record, ["mug"], ["h-other"], "a pool")  # a namesake, other geometry
    with pytest.raises(LeakageError, match=r"a pool holds 1 object\(s\) .* \(beaker;"):
        check_new_objects(record, ["beaker", "bowl"], ["h-cup", "h-bowl"], "a pool")
    # a store or a checkpoint older than per-object hashes: compared by name
    with pytest.raises(LeakageError, match=r"\(mug;"):
        check_new_objects(record, ["mug"], None, "a pool")
    with pytest.raises(LeakageError, match=r"\(mug;"):
        check_new_objects({"f2_classes": ["mug"]}, ["mug"], ["h-other"], "a pool")
    check_new_objects({"f2_classes": ["mug"]}, ["dish"], ["h-mug"], "a pool")


def test_evaluate_on_the_training_store_repeats_the_run(trained):
    store, run_dir, results = trained
    again = evaluate(store, run_dir, quick=True, progress=False)
    assert again["table1"] == results["table1"]
    assert again["table3"]["3"]["embedded"] == results["table3"]["3"]["embedded"]


def test_a_store_that_shares_episodes_with_the_training_store_is_refused(
        trained, tmp_path, same_objects, make_data, write_store):
    _, run_dir, _ = trained
    quick = write_store(tmp_path / "quick.zarr", same_objects(episodes=6))  # the full's prefix
    with pytest.raises(LeakageError, match="episodes the checkpoint was trained on"):
        evaluate(quick, run_dir, quick=True, progress=False)
    other = write_store(tmp_path / "other.zarr", make_data(episodes=6, seed=1))
    assert evaluate(other, run_dir, quick=True, progress=False)["novel_pool"]["objects"] == [
        f"obj{i:02d}" for i in range(6, 12)]  # other objects of the same names: evaluated


def test_a_novel_pool_of_training_objects_in_new_poses_is_refused_everywhere(
        trained, tmp_path, same_objects, write_store):
    """Renamed, in poses never trained on: the same objects all the same (old code ran them)."""
    store, run_dir, _ = trained
    pool = write_store(tmp_path / "pool.zarr", renamed_in_new_poses(same_objects(episodes=8)))
    match = rf"Table 3's novel pool holds 6 {TRAINED_RE} \(new0, new1,"
    with pytest.raises(LeakageError, match=match):
        evaluate(store, run_dir, novel_data=pool, quick=True, progress=False)
    with pytest.raises(LeakageError, match=match):  # before any training
        reproduce(tmp_path / "again", quick=True, options=ONE_THREAD, method="joint",
                  data_path=store, novel_data=pool, progress=False)
    assert not (tmp_path / "again" / "checkpoint").exists()


def test_an_older_store_without_object_hashes_loads_and_is_compared_by_name(
        trained, tmp_path, same_objects, write_store):
    store, run_dir, _ = trained
    older = dataclasses.replace(renamed_in_new_poses(same_objects(episodes=8)),
                                object_names=same_objects().object_names, object_hashes=None)
    pool = write_store(tmp_path / "older.zarr", older)
    assert load_episodes(pool).object_hashes is None
    with pytest.raises(LeakageError, match=rf"holds 6 {TRAINED_RE} \(obj00, obj01,"):
        evaluate(store, run_dir, novel_data=pool, quick=True, progress=False)


def test_a_validation_pool_of_training_objects_or_episodes_is_refused(
        trained, tmp_path, same_objects, write_store):
    store, _, _ = trained
    data = same_objects(episodes=8)
    for val, match in ((renamed_in_new_poses(data),
                        rf"the validation pool holds 6 {TRAINED_RE} \(new0,"),
                       (dataclasses.replace(data, object_splits=("novel",) * 12),  # untouched
                        "episodes of the validation pool are episodes the checkpoint was")):
        path = write_store(tmp_path / "val.zarr", val)
        with pytest.raises(LeakageError, match=match):  # before any training
            reproduce(tmp_path / "again", quick=True, options=ONE_THREAD, method="joint",
                      data_path=store, select_on=path, progress=False)
        assert not (tmp_path / "again" / "checkpoint").exists()


def test_retrieve_refuses_a_novel_split_holding_a_training_object(trained, capsys):
    _, run_dir, _ = trained
    assert main(["retrieve", "--checkpoint", str(run_dir), "--set", "default", "--split",
                 "novel", "--p", "2", "--trials", "1"]) == 2
    err = capsys.readouterr().err
    assert f"the novel split of 'default' holds 6 {TRAINED} (bowl, can, cube," in err


def test_selection_never_reads_the_test_pool(tmp_path, make_data, monkeypatch):
    """The scorer sees the validation pool only; the test pool's touch and images are first
    read by the one Table 3 run after the choice."""
    events: list[tuple[str, ...]] = []

    class Watched(EpisodeData):
        def __getattribute__(self, name):
            if name in ("touch", "image"):
                events.append(("read test pool", name))
            return super().__getattribute__(name)

    def spy(module, name):
        function = getattr(module, name)

        def wrapped(*args, **kwargs):
            pools = [a for a in args if isinstance(a, EpisodeData)]
            events.append((name, *("test" if isinstance(p, Watched) else p.object_names[0]
                                   for p in pools)))
            return function(*args, **kwargs)
        monkeypatch.setattr(module, name, wrapped)

    spy(select, "validation_score")  # the scorer of a candidate
    spy(run, "tables")  # Tables 1 and 3 of the chosen model
    data = make_data(episodes=8)
    test = make_data(n_objects=9, n_train=6, episodes=8, seed=3)  # 3 other novel objects
    test = Watched(**{f.name: getattr(test, f.name) for f in dataclasses.fields(test)})
    val = make_data(n_objects=6, n_train=0, episodes=8, seed=11,
                    object_names=tuple(f"val{i}" for i in range(6)), object_set_hash="val")
    method = select.with_grid(METHODS["joint"], ["temperature=0.1", "lr=1e-3,2e-3"])
    results = run.run_method(method, data, tmp_path / "run", QUICK, progress=False,
                             protocol=ProtocolConfig(n_trials=2, n_queries=200), novel=test,
                             select_on=val, figures=False)
    calls = [e for e in events if e[0] != "read test pool"]
    assert calls == [("validation_score", "val0")] * 2 + [("tables", "obj00", "test")]
    first_read = next(i for i, e in enumerate(events) if e[0] == "read test pool")
    assert first_read > events.index(("tables", "obj00", "test"))
    assert results["novel_pool"]["objects"] == ["obj06", "obj07", "obj08"]


def test_a_mistyped_store_path_is_refused_not_generated(tmp_path, capsys):
    missing = tmp_path / "typo.zarr"
    assert main(["reproduce", "--quick", "--data", str(missing), "--out",
                 str(tmp_path / "run")]) == 2
    assert "no dataset store at" in capsys.readouterr().err and not missing.exists()


def test_a_novel_pool_from_another_scene_is_refused(make_data):
    """Touch from the free drawer's scene is not the paper scene's: never mixed in one table."""
    data = make_data(episodes=6)
    free = dataclasses.replace(make_data(episodes=6, seed=1), scene="drawer-free")
    fixed = dataclasses.replace(free, scene="fixed")
    assert check_pool(data, fixed) is fixed
    with pytest.raises(ValueError, match="'drawer-free' scene"):
        check_pool(data, free)
