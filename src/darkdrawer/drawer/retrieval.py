"""Retrieval by touch: sample a problem, search every compartment, choose, grasp, judge.

The agent (agent.py) visits all six compartments and records the per-step touch of each object
it finds (an empty compartment is recognised by touch alone); the identifier (identify.py)
embeds the query image and each exploration, and the agent picks the compartment nearest the
query. It then grasps that compartment's object, lifts it out and holds it. Success: the
chosen compartment holds the target, and at the end the target is ``lifted`` by the hand while
every other object is still ``in_drawer`` (scene.py). Trials are independent problems seeded
by (seed, trial): ``workers`` processes give the same decisions as one.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from darkdrawer import cluster, processes
from darkdrawer.drawer.agent import Agent, Found, Hand
from darkdrawer.drawer.identify import Identifier, OracleIdentifier, check_images, choose
from darkdrawer.drawer.layout import FREE_OFFSET, MAX_OBJECTS, check_p, path_order
from darkdrawer.drawer.scene import DRAWER_CAMERA, Drawer, DrawerConfig
from darkdrawer.objects import ObjectModel
from darkdrawer.options import IN_PROCESS, RunOptions
from darkdrawer.progress import progress as progress_bar
from darkdrawer.sim import render, routine, scene, simulate
from darkdrawer.sim.render import inset_image

VIDEO_STRIDE = 8  # control steps per video frame: twice real time at render.VIDEO_FPS
BARS = (150, 10, 120, 16)  # px: the distance chart's top, left, width, and each bar's height
BAR_RGB = ((150, 150, 150), (60, 200, 90))  # the other compartments, the chosen one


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


def draw_distances(frame: np.ndarray, distances: dict[int, float], chosen: int) -> np.ndarray:
    """The frame (H, W, 3) with a bar per explored compartment (longer: nearer the query),
    the chosen one green, top left."""
    top, left, width, height = BARS
    out = frame.copy()
    if not distances:
        return out
    d = np.array(list(distances.values()))
    score = 1.0 - (d - d.min()) / max(float(np.ptp(d)), 1e-9) * 0.8  # nearest: full length
    for k, (c, s) in enumerate(zip(distances, score, strict=True)):
        y = top + k * (height + 4)
        out[y:y + height, left:left + width] = 40
        out[y:y + height, left:left + int(width * s)] = BAR_RGB[c == chosen]
    return out


def run_trial(objects, trial: Trial, query: np.ndarray, identifier: Identifier,
              steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig | None = None,
              frames: list | None = None, grasps: dict | None = None) -> dict:
    """Search every compartment, choose one by touch, grasp its object, lift it out: the decision.

    ``cfg`` defaults to DrawerConfig(); ``grasps`` (mode or name -> grasp) to the mode's own. With
    ``frames`` (a list), video frames with the query inset (and, once chosen, the distances)
    are appended.
    """
    drawer, data = trial_drawer(objects, trial, cfg)
    if frames is None:
        return _run_trial(drawer, data, trial, query, identifier, steps, grasps)
    shown: dict = {}
    with render.FigureRenderer(drawer.model, camera=DRAWER_CAMERA,
                               show_sites=False) as renderer:
        def on_step(data: mujoco.MjData) -> None:
            if round(data.time / drawer.model.opt.timestep) % VIDEO_STRIDE == 0:
                frame = inset_image(renderer.frame(data), query)
                if shown:
                    frame = draw_distances(frame, shown["distances"], shown["chosen"])
                frames.append(frame)

        on_step(data)
        return _run_trial(drawer, data, trial, query, identifier, steps, grasps, on_step,
                          shown)


def decide(agent: Agent, identifier: Identifier,
           query: np.ndarray) -> tuple[list[Found], Found | None, dict[int, float]]:
    """The agent's whole decision: search every compartment, embed, pick the nearest: what it
    found, the chosen compartment's (None: all felt empty) and the distances by compartment."""
    found = agent.search()
    explored = [f for f in found if f.touch is not None]
    if not explored:
        return found, None, {}
    k, dist = choose(identifier, query, np.stack([f.touch for f in explored]))
    return found, explored[k], {f.compartment: float(x) for f, x in zip(explored, dist,
                                                                        strict=True)}


def _run_trial(drawer: Drawer, data: mujoco.MjData, trial: Trial, query: np.ndarray,
               identifier: Identifier, steps: int, grasps: dict | None, on_step=None,
               shown: dict | None = None) -> dict:
    agent = Agent(Hand(drawer, data, on_step), drawer.cfg, grasps, steps)
    found, pick, distances = decide(agent, identifier, query)
    felt_empty = sorted(f.compartment for f in found if f.touch is None)
    chosen_c = None if pick is None else pick.compartment
    attempts = 0
    if pick is not None:
        if shown is not None:
            shown.update(distances=distances, chosen=chosen_c)
        attempts = agent.retrieve(pick)
    # judged by the simulator, which knows where everything is
    where = dict(zip(trial.compartments, range(len(trial.objects)), strict=True))
    chosen = where.get(chosen_c)
    grasped = chosen is not None and drawer.retrieved(data, chosen)
    known = trial.target is not None
    identified = chosen == trial.target if known else None
    return {"mode": drawer.cfg.mode.name, "objects": list(trial.objects),
            "compartments": list(trial.compartments),
            "target": trial.objects[trial.target] if known else None,
            "chosen": None if chosen is None else trial.objects[chosen],
            "chosen_compartment": chosen_c, "felt_empty": felt_empty,
            "empty_correct": felt_empty == sorted(set(range(MAX_OBJECTS))
                                                  - set(trial.compartments)),
            "distances": {str(c): round(x, 4) for c, x in distances.items()},
            "identified": identified, "grasped": bool(grasped), "grasp_attempts": attempts,
            "success": bool(identified and grasped) if known else None,
            "unstable": scene.unstable(data), "sim_steps": agent.hand.steps}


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


_WORKER: dict = {}


def _on_device(identifier, device: str):
    """A learned identifier's networks moved to ``device`` (the oracle has none)."""
    return identifier.to(device) if hasattr(identifier, "to") else identifier


def _init_worker(pool, identifier, steps, cfg, grasps, device) -> None:
    import torch  # noqa: PLC0415 - a learned identifier's threads: one per worker

    torch.set_num_threads(1)
    _WORKER.update(pool=pool, identifier=_on_device(identifier, device), steps=steps, cfg=cfg,
                   grasps=grasps)


def _worker_trial(args) -> dict:
    trial, image = args
    w = _WORKER
    return run_trial(w["pool"], trial, image, w["identifier"], w["steps"], w["cfg"], None,
                     w["grasps"])


def retrieve(objects, identifier: Identifier | None = None, p: int = 3, split: str = "novel",
             target: str | None = None, query: np.ndarray | None = None, trials: int = 1,
             seed: int = 0, video: str | None = None, progress: bool = True,
             steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig | None = None,
             grasps: dict | None = None, options: RunOptions = IN_PROCESS) -> dict:
    """Retrieve by touch from drawers of ``p`` objects, ``trials`` times: decisions and rates.

    ``identifier`` defaults to an OracleIdentifier over the split. ``target`` (a name) is put
    in every drawer; ``query`` (64, 64) uint8 replaces the rendered image of the target (with
    no target, the trials are scored by grasp alone). ``video``: MP4 of the first trial.
    ``cfg`` defaults to DrawerConfig() (the clamped mode), ``grasps`` to the mode's own;
    ``options.workers`` processes run the trials, or Ray actors on the cluster at
    ``options.address`` (all its CPUs when None) with ``options.executor="ray"``: the same
    decisions for any number and either one. A learned identifier's networks run on
    ``options.device`` ("auto", "cpu", "cuda"); by default, all of it in this process, on the CPU.
    """
    cfg = cfg or DrawerConfig()
    cfg.validate()
    pool = split_objects(objects, split, target)
    check_p(p, len(pool))
    if query is not None:
        query = check_images(np.asarray(query)[None])[0]
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    options.validate()
    workers, executor, address, device = (options.workers, options.executor, options.address,
                                          options.device)
    identifier = identifier if identifier is not None else OracleIdentifier(pool, seed=seed,
                                                                            mode=cfg.mode)
    start = time.perf_counter()
    problems = [sample_trial(pool.names, p, np.random.default_rng([seed, k]), target)
                for k in range(trials)]
    if query is None:
        images = query_images(pool, problems)
    else:
        images = [query] * trials
        if target is None:  # the user's image of an unknown object: grasps alone are scored
            problems = [dataclasses.replace(t, target=None, query_pose=None) for t in problems]
    frames: list = []
    with progress_bar(trials, "retrieve", "trial", enabled=progress) as bar:
        decisions = []
        if video is not None:  # the first trial, filmed, here
            decisions.append(run_trial(pool, problems[0], images[0], identifier, steps, cfg,
                                       frames, grasps))
            bar.update(1)
        rest = list(zip(problems, images, strict=True))[len(decisions):]
        if executor == "local" and (workers is None or workers == 1 or len(rest) < 2):
            identifier = _on_device(identifier, device)
            for trial, image in rest:
                decisions.append(run_trial(pool, trial, image, identifier, steps, cfg, None,
                                           grasps))
                bar.update(1)
        else:
            with processes.pool(min(workers or cluster.cpus(address), len(rest)), _init_worker,
                                (pool, identifier, steps, cfg, grasps, device), executor,
                                address) as ex:
                for decision in ex.map(_worker_trial, rest):
                    decisions.append(decision)
                    bar.update(1)
    seconds = time.perf_counter() - start
    identified = [d["identified"] for d in decisions]
    result = {
        "object_set": objects.name, "split": split, "p": p, "mode": cfg.mode.name,
        "trials": trials, "seed": seed, "steps": steps, "chance": 1.0 / p, "workers": workers,
        "executor": executor,
        "grasps": {cfg.mode.name: cfg.mode.grasp_of(grasps).to_json()},
        "identification_accuracy": _rate(identified),
        "grasp_success_given_identified": _rate(
            [d["grasped"] for d in decisions if d["identified"]]),
        "overall_success": _rate([d["success"] for d in decisions]),
        "grasp_success": _rate([d["grasped"] for d in decisions]),
        "empty_recognised": _rate([d["empty_correct"] for d in decisions]),
        "seconds_per_trial": seconds / trials,
        "sim_steps_per_trial": float(np.mean([d["sim_steps"] for d in decisions])),
        "decisions": decisions, "video": None,
    }
    if video is not None:
        result["video"] = str(render.write_video(frames, video))
    return result
