"""One retrieval problem (Trial): which objects lie in which compartments, their poses, the
target and its query image; drawn from a seed, built into a settled drawer.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from darkdrawer.drawer.layout import FREE_OFFSET, MAX_OBJECTS, check_p, path_order
from darkdrawer.drawer.scene import Drawer, DrawerConfig
from darkdrawer.objects import ObjectModel
from darkdrawer.sim import scene, simulate


@dataclass(frozen=True)
class Trial:
    """One retrieval problem: which object lies in which compartment, and which one is wanted."""

    objects: tuple[str, ...]  # names in path order; object i lies in compartments[i]
    compartments: tuple[int, ...]
    poses: np.ndarray  # (p, 4) quaternions (w, x, y, z) the objects are dropped in
    target: int | None  # index of the wanted object; None: unknown (a user's query image)
    query_pose: np.ndarray | None  # (4,) pose of the rendered query image; None: given image
    offsets: np.ndarray | None = None  # (p, 2) m, free mode: from the compartments' centres


def sample_trial(names: list[str], p: int, rng: np.random.Generator,
                 target: str | None = None) -> Trial:
    """Draw p distinct objects (``target`` among them if given) into random compartments."""
    check_p(p, len(names))
    others = [n for n in names if n != target]
    chosen = list(rng.choice(others, p - (target is not None), replace=False))
    if target is not None:
        chosen.insert(int(rng.integers(p)), target)
    compartments = path_order(rng.choice(MAX_OBJECTS, p, replace=False).tolist())
    poses = scene.random_poses(rng, p)
    index = chosen.index(target) if target is not None else int(rng.integers(p))
    query_pose = scene.random_poses(rng, 1)[0]
    offsets = rng.uniform(-FREE_OFFSET, FREE_OFFSET, (p, 2))  # drawn last: earlier draws keep
    return Trial(tuple(str(n) for n in chosen), tuple(int(c) for c in compartments), poses,
                 index, query_pose, offsets)


def trial_drawer(objects, trial: Trial,
                 cfg: DrawerConfig | None = None) -> tuple[Drawer, mujoco.MjData]:
    """The drawer of ``trial`` (objects from ObjectSet ``objects``) and its data, reset: the
    objects settled, the hand at rest at home."""
    drawer = Drawer([objects[n] for n in trial.objects], list(trial.compartments), trial.poses,
                    cfg or DrawerConfig(), trial.offsets)
    data = mujoco.MjData(drawer.model)
    drawer.reset(data)
    return drawer, data


def query_image(obj: ObjectModel, pose: np.ndarray) -> np.ndarray:
    """The dataset's image of ``obj`` in ``pose`` (4,), from the exploration scene: (64, 64)."""
    return simulate.object_images(scene.build_model(obj), pose[None])[0]


def query_images(objects, trials: list[Trial]) -> list[np.ndarray]:
    """Each trial's query image of its target, one renderer per object: (64, 64) uint8 each."""
    out: list = [None] * len(trials)
    by_target: dict[str, list[int]] = {}
    for k, t in enumerate(trials):
        by_target.setdefault(t.objects[t.target], []).append(k)
    for name, ks in by_target.items():
        poses = np.stack([trials[k].query_pose for k in ks])
        for k, image in zip(ks, simulate.object_images(scene.build_model(objects[name]), poses),
                            strict=True):
            out[k] = image
    return out


def split_objects(objects, split: str, target: str | None = None):
    """The ``split`` of ObjectSet ``objects``; a clear ValueError for a ``target`` not in it."""
    pool = objects.split(split)
    if target is not None and target not in pool.names:
        where = (f" (it is in the {objects[target].split!r} split)"
                 if target in objects.names else "")
        raise ValueError(f"unknown object {target!r} for split {split!r} of {objects.name!r}"
                         f"{where}; available: {', '.join(pool.names)}")
    return pool
