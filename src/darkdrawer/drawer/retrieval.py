"""Retrieval by touch: sample a problem, explore every compartment, choose, grasp, judge.

The agent (agent.py) explores each compartment and records its per-step touch; the identifier
(identify.py) embeds the query image and each exploration, and the agent picks the compartment
nearest the query. It then grasps that object, lifts it out and holds it. Success: the chosen
object is the target, and at the end it is ``lifted`` by the hand while every other object is
still ``in_drawer`` (scene.py).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from darkdrawer.drawer.agent import exploration, grasp, run
from darkdrawer.drawer.identify import Identifier, OracleIdentifier, check_images, choose
from darkdrawer.drawer.scene import (
    DRAWER_CAMERA,
    MAX_OBJECTS,
    Drawer,
    DrawerConfig,
    check_p,
    path_order,
)
from darkdrawer.objects import ObjectModel
from darkdrawer.progress import progress as progress_bar
from darkdrawer.sim import render, routine, scene, simulate

VIDEO_STRIDE = 8  # control steps per video frame: twice real time at render.VIDEO_FPS
INSET = 128  # px, the query image in the video's top-right corner


@dataclass(frozen=True)
class Trial:
    """One retrieval problem: which object lies in which compartment, and which one is wanted."""

    objects: tuple[str, ...]  # names in path order; object i lies in compartments[i]
    compartments: tuple[int, ...]
    poses: np.ndarray  # (p, 4) quaternions (w, x, y, z) the objects are dropped in
    target: int | None  # index of the wanted object; None: unknown (a user's query image)
    query_pose: np.ndarray | None  # (4,) pose of the rendered query image; None: given image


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
    return Trial(tuple(str(n) for n in chosen), tuple(int(c) for c in compartments), poses,
                 index, scene.random_poses(rng, 1)[0])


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


def inset_query(frame: np.ndarray, image: np.ndarray) -> np.ndarray:
    """The frame (H, W, 3) with the query image (64, 64), enlarged and framed, top right."""
    big = np.kron(image, np.ones((INSET // image.shape[0],) * 2, np.uint8))
    out = frame.copy()
    out[6:INSET + 14, -INSET - 14:-6] = 255
    out[10:INSET + 10, -INSET - 10:-10] = big[..., None]
    return out


def run_trial(objects, trial: Trial, query: np.ndarray, identifier: Identifier,
              steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig | None = None,
              frames: list | None = None) -> dict:
    """Explore every compartment, choose one by touch, grasp it, lift it out: the decision.

    ``cfg`` defaults to DrawerConfig(). With ``frames`` (a list), video frames with the query
    inset are appended to it.
    """
    drawer = Drawer([objects[n] for n in trial.objects], list(trial.compartments), trial.poses,
                    cfg or DrawerConfig())
    data = mujoco.MjData(drawer.model)
    drawer.reset(data)
    if frames is None:
        return _run_trial(drawer, data, trial, query, identifier, steps)
    with render.FigureRenderer(drawer.model, camera=DRAWER_CAMERA,
                               show_sites=False) as renderer:
        def on_step(data: mujoco.MjData) -> None:
            if round(data.time / drawer.model.opt.timestep) % VIDEO_STRIDE == 0:
                frames.append(inset_query(renderer.frame(data), query))

        on_step(data)
        return _run_trial(drawer, data, trial, query, identifier, steps, on_step)


def _run_trial(drawer: Drawer, data: mujoco.MjData, trial: Trial, query: np.ndarray,
               identifier: Identifier, steps: int, on_step=None) -> dict:
    path = exploration(drawer, steps)
    touch = run(drawer, data, path, on_step)
    measured = np.stack([touch[i] for i in range(len(trial.objects))])  # (p, T, 19) N
    chosen, dist = choose(identifier, query, measured)
    retrieval = grasp(drawer, chosen, path[-1].ctrl[-1])
    run(drawer, data, retrieval, on_step)
    path += retrieval
    unstable = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    grasped = not unstable and drawer.lifted(data, chosen) and all(
        drawer.in_drawer(data, j) for j in range(len(trial.objects)) if j != chosen)
    known = trial.target is not None
    identified = chosen == trial.target if known else None
    return {"objects": list(trial.objects), "compartments": list(trial.compartments),
            "target": trial.objects[trial.target] if known else None,
            "chosen": trial.objects[chosen], "chosen_compartment": trial.compartments[chosen],
            "distances": [round(float(x), 4) for x in dist], "identified": identified,
            "grasped": bool(grasped), "success": bool(identified and grasped) if known else None,
            "unstable": bool(unstable), "sim_steps": sum(len(seg.ctrl) for seg in path)}


def split_objects(objects, split: str, target: str | None = None):
    """The ``split`` of ObjectSet ``objects``; a clear ValueError for a ``target`` not in it."""
    pool = objects.split(split)
    if target is not None and target not in pool.names:
        where = (f" (it is in the {objects[target].split!r} split)"
                 if target in objects.names else "")
        raise ValueError(f"unknown object {target!r} for split {split!r} of {objects.name!r}"
                         f"{where}; available: {', '.join(pool.names)}")
    return pool


def _rate(flags) -> float | None:
    flags = [f for f in flags if f is not None]
    return float(np.mean(flags)) if flags else None


def retrieve(objects, identifier: Identifier | None = None, p: int = 3, split: str = "novel",
             target: str | None = None, query: np.ndarray | None = None, trials: int = 1,
             seed: int = 0, video: str | None = None, progress: bool = True,
             steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig | None = None) -> dict:
    """Retrieve by touch from drawers of ``p`` objects, ``trials`` times: decisions and rates.

    ``identifier`` defaults to an OracleIdentifier over the split. ``target`` (a name) is put
    in every drawer; ``query`` (64, 64) uint8 replaces the rendered image of the target (with
    no target, the trials are scored by grasp alone). ``video``: MP4 of the first trial.
    ``cfg`` defaults to DrawerConfig().
    """
    pool = split_objects(objects, split, target)
    check_p(p, len(pool))
    if query is not None:
        query = check_images(np.asarray(query)[None])[0]
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    identifier = identifier if identifier is not None else OracleIdentifier(pool, seed=seed)
    start = time.perf_counter()
    problems = [sample_trial(pool.names, p, np.random.default_rng([seed, k]), target)
                for k in range(trials)]
    if query is None:
        images = query_images(pool, problems)
    else:
        images = [query] * trials
        if target is None:  # the user's image of an unknown object: grasps alone are scored
            problems = [dataclasses.replace(t, target=None, query_pose=None) for t in problems]
    decisions, frames = [], []
    with progress_bar(trials, "retrieve", "trial", enabled=progress) as bar:
        for k, (trial, image) in enumerate(zip(problems, images, strict=True)):
            decisions.append(run_trial(pool, trial, image, identifier, steps, cfg,
                                       frames if video is not None and k == 0 else None))
            bar.update(1)
    seconds = time.perf_counter() - start
    identified = [d["identified"] for d in decisions]
    result = {
        "object_set": objects.name, "split": split, "p": p, "trials": trials, "seed": seed,
        "steps": steps, "chance": 1.0 / p,
        "identification_accuracy": _rate(identified),
        "grasp_success_given_identified": _rate(
            [d["grasped"] for d in decisions if d["identified"]]),
        "overall_success": _rate([d["success"] for d in decisions]),
        "grasp_success": _rate([d["grasped"] for d in decisions]),
        "seconds_per_trial": seconds / trials,
        "sim_steps_per_trial": float(np.mean([d["sim_steps"] for d in decisions])),
        "decisions": decisions, "video": None,
    }
    if video is not None:
        result["video"] = str(render.write_video(frames, video))
    return result
