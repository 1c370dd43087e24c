"""No training episode reaches a test: checkpoints keep their splits, stores that share
episodes are caught, a mistyped store path is not a request to generate one."""

import numpy as np
import pytest

from darkdrawer.cli import main
from darkdrawer.methods.protocol import LeakageError, episode_ids, store_fingerprint
from darkdrawer.options import RunOptions
from darkdrawer.pipeline import evaluate, reproduce

ONE_THREAD = RunOptions(threads=1)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, make_data, write_store):
    """A joint run on a 16-episode store; the store and the run folder."""
    root = tmp_path_factory.mktemp("leak")
    store = write_store(root / "full.zarr", make_data(episodes=16))
    results = reproduce(root / "run", quick=True, method="joint", data_path=store,
                        progress=False, options=ONE_THREAD)
    return store, root / "run", results


def test_episode_identity_is_shared_by_a_prefix_store_only(make_data):
    full, quick, other = make_data(episodes=16), make_data(episodes=6), make_data(seed=1)
    first = np.concatenate([np.arange(o * 16, o * 16 + 6) for o in range(12)])
    np.testing.assert_array_equal(episode_ids(quick), episode_ids(full, first))
    assert not np.isin(episode_ids(other), episode_ids(full)).any()
    assert store_fingerprint(full) == store_fingerprint(make_data(episodes=16))
    assert len({store_fingerprint(d) for d in (full, quick, other)}) == 3


def test_evaluate_on_the_training_store_repeats_the_run(trained):
    store, run, results = trained
    again = evaluate(store, run, quick=True, progress=False)
    assert again["table1"] == results["table1"]
    assert again["table3"]["3"]["embedded"] == results["table3"]["3"]["embedded"]


def test_a_store_that_shares_episodes_with_the_training_store_is_refused(
        trained, tmp_path, make_data, write_store):
    _, run, _ = trained
    quick = write_store(tmp_path / "quick.zarr", make_data(episodes=6))  # the full one's prefix
    with pytest.raises(LeakageError, match="episodes the checkpoint was trained on"):
        evaluate(quick, run, quick=True, progress=False)
    other = write_store(tmp_path / "other.zarr", make_data(episodes=6, seed=1))
    assert set(evaluate(other, run, quick=True, progress=False)["table3"]) == {"2", "3", "5"}


def test_a_novel_pool_of_training_episodes_is_refused(trained, tmp_path, make_data,
                                                      write_store):
    store, run, _ = trained
    pool = write_store(tmp_path / "pool.zarr", make_data(
        episodes=16, object_splits=("novel",) * 12, object_set_hash="set-b"))
    with pytest.raises(LeakageError, match="Table 3's novel pool"):
        evaluate(store, run, novel_data=pool, quick=True, progress=False)
    with pytest.raises(LeakageError, match="Table 3's novel pool"):  # before any training
        reproduce(tmp_path / "again", quick=True, method="joint", data_path=store,
                  novel_data=pool, progress=False, options=ONE_THREAD)


def test_a_mistyped_store_path_is_refused_not_generated(tmp_path, capsys):
    missing = tmp_path / "typo.zarr"
    assert main(["reproduce", "--quick", "--data", str(missing), "--out",
                 str(tmp_path / "run")]) == 2
    assert "no dataset store at" in capsys.readouterr().err and not missing.exists()


def test_a_novel_pool_from_another_scene_is_refused(make_data):
    """Touch from the free drawer's scene is not the paper scene's: never mixed in one table."""
    import dataclasses

    from darkdrawer.methods.protocol import check_pool

    data = make_data(episodes=6)
    free = dataclasses.replace(make_data(episodes=6, seed=1), scene="drawer-free")
    assert check_pool(data, dataclasses.replace(free, scene="fixed")) is not None
    with pytest.raises(ValueError, match="'drawer-free' scene"):
        check_pool(data, free)
