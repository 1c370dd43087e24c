from __future__ import annotations

import os
import signal
import subprocess
import time
from typing import TYPE_CHECKING

# Both cores run a test worker each, so a torch thread waiting for work sleeps rather than spins
# (OpenMP's default spins; measured here: the suite's CPU time 5 min 19 s -> 4 min 27-38 s). Set
# before torch loads; it changes when threads wait, never what they compute.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np
import pytest

import darkdrawer  # noqa: F401  (must precede any mujoco import)

if TYPE_CHECKING:
    from darkdrawer.dataset.store import EpisodeData

# the pipeline's modules are imported inside the helpers: xdist's controller, which only hands
# out the tests, then starts its workers a second sooner


def synthetic_episodes(n_objects: int = 12, n_train: int = 6, episodes: int = 16,
                       steps: int = 30, seed: int = 0, **fields) -> EpisodeData:
    """A dataset small enough to train on in seconds, and learnable.

    Each object is an ellipse of its own axes and brightness, in random rotations and small
    shifts; its touch is a per-object profile that rises from zero (no contact in the first
    steps, as the routine's descent) plus noise. Sensor names and hand hash are the package's,
    so that checkpoints trained on it serve the drawer. Episode seeds follow generate's rule,
    so that a dataset with fewer episodes shares its episodes' identities with a larger one of
    the same seed, as the quick store does with the full one. An object's content hash names
    what draws it (seed, object count, index), not its name. ``fields`` override any
    EpisodeData field (hashes, names).
    """
    from darkdrawer.dataset.generation import episode_seed
    from darkdrawer.dataset.store import EpisodeData
    from darkdrawer.sim import hand

    rng = np.random.default_rng(seed)
    protos = rng.gamma(2.0, 1.0, (n_objects, 19))
    axes = rng.uniform(8, 28, (n_objects, 2))
    obj = np.repeat(np.arange(n_objects), episodes)
    angle = rng.uniform(0, np.pi, len(obj))
    shift = rng.normal(0, 2, (len(obj), 2))
    yy, xx = np.mgrid[:64, :64] - 31.5
    image = np.zeros((len(obj), 64, 64), np.uint8)
    for i, (o, a) in enumerate(zip(obj, angle, strict=True)):
        x, y = xx - shift[i, 0], yy - shift[i, 1]
        u, v = x * np.cos(a) + y * np.sin(a), y * np.cos(a) - x * np.sin(a)
        image[i][(u / axes[o, 0]) ** 2 + (v / axes[o, 1]) ** 2 <= 1] = 80 + 150 * o // n_objects
    ramp = np.clip(np.arange(steps) / (0.3 * steps) - 0.2, 0, 1)
    touch = protos[obj][:, None, :] * ramp[None, :, None]
    touch = touch + rng.normal(0, 0.2, touch.shape)
    values = dict(
        touch=np.maximum(touch, 0).astype(np.float32), image=image, object=obj,
        object_names=tuple(f"obj{i:02d}" for i in range(n_objects)),
        object_splits=tuple("train" if i < n_train else "novel" for i in range(n_objects)),
        sensor_names=tuple(hand.TOUCH_SENSORS), object_set_hash="set-a",
        object_hashes=tuple(f"synthetic-{seed}-{n_objects}-{i}" for i in range(n_objects)),
        hand_hash=hand.hand_hash(), pose=np.tile([1.0, 0, 0, 0], (len(obj), 1)),
        seed=np.array([episode_seed(seed, o, e) for o in range(n_objects)
                       for e in range(episodes)], np.uint64))
    return EpisodeData(**{**values, **fields})


UNIT = 16  # episodes per chunk of a written synthetic store


def write_episodes(path, data: EpisodeData):
    """A complete dataset store at ``path`` holding ``data`` (the schema load_episodes reads)."""
    import zarr

    from darkdrawer.dataset import integrity, store

    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    arrays = {"touch": data.touch, "image": data.image, "object": data.object.astype(np.int32),
              "pose": data.pose, "seed": data.seed}
    units = -(-len(data) // UNIT)
    with zarr.config.set({"array.write_empty_chunks": True}):
        for name, array in arrays.items():
            root.create_array(name, shape=array.shape, dtype=array.dtype,
                              chunks=(UNIT, *array.shape[1:]))[...] = array
    root.create_array("done", shape=(units,), dtype="bool", fill_value=True)
    integrity.create(root, units, tuple(arrays))
    for unit in range(units):
        root[integrity.CHECKSUM][unit] = [integrity.digest(integrity.read_chunk(root[name], unit))
                                          for name in arrays]
    root.attrs.update({"schema": store.SCHEMA, "complete": True, "sensor_names":
                       list(data.sensor_names), "hand_hash": data.hand_hash,
                       "object_set": {"name": path.stem, "names": list(data.object_names),
                                      "splits": list(data.object_splits),
                                      "content_hash": data.object_set_hash}})
    if data.object_hashes is not None:
        root.attrs["object_set"] = {**root.attrs["object_set"],
                                    "object_hashes": list(data.object_hashes)}
    integrity.seal(root)
    return path


@pytest.fixture(scope="session")
def short_paper():
    """The paper's method, its f1 trained for 2 epochs (the quick profile's 8 take seconds on
    synthetic stores): for runs whose tests read their files and schema, not f1's skill."""
    import dataclasses

    from darkdrawer.methods.paper import PaperMethod

    class ShortPaper(PaperMethod):
        def config(self, settings):
            return dataclasses.replace(super().config(settings), f1_epochs=2)

    return ShortPaper()


@pytest.fixture(scope="session")
def make_data():
    """The synthetic dataset maker (``synthetic_episodes``)."""
    return synthetic_episodes


@pytest.fixture(scope="session")
def write_store():
    """Writes an EpisodeData into a complete store (``write_episodes``)."""
    return write_episodes


def kill_generation(cmd: list[str], store, units: int) -> None:
    """Run the generate command ``cmd`` and kill -9 it once ``units`` of ``store`` are done."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    done = store / "done" / "c"
    while time.time() < deadline and proc.poll() is None:
        if done.exists() and len(list(done.iterdir())) >= units:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "generation finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()


@pytest.fixture(scope="session")
def kill_generate():
    """Runs a generate command and kills it mid-run (``kill_generation``)."""
    return kill_generation


# The files that take longest (measured: more than half of the suite's time), first. Each
# worker takes whole files in collection order, so the long ones first leave the short ones to
# even out when the two workers finish.
FIRST = ("test_drawer.py", "test_dataset.py", "test_methods.py", "test_reproduce.py",
         "test_artefacts.py", "test_evaluate.py")


def pytest_collection_modifyitems(items):
    """Run the FIRST files first, each file's tests in their own order."""
    first = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda item: first.get(item.path.name, len(FIRST)))
