"""Choosing a grasp on training objects only: a random search over grasping.space(kind).

The search: ``candidates`` grasps drawn uniformly, then ``rounds`` of refinement, each drawing
``candidates // 2`` perturbations (Gaussian, REFINE_SCALE of each range) of the best four so
far. Each candidate is scored by its success over the same ``trials`` placements: a drawer of
TUNE_P training objects (in the mode's conditions: free mode with offsets), the agent visits
the target's compartment as in a trial (finds it, explores it), then grasps and lifts it out;
success as in a trial (the target held above the rim, the other still in the drawer). The
best TOP candidates are scored again on ``confirm`` fresh placements and the best of those
is chosen, so that the chosen grasp's score is not the maximum of noisy estimates. The novel
objects are never used. A free-mode kind is tuned on the training objects it is meant for (by
their height against grasping.LOW_TOP: the tuner, unlike the agent, may read the objects); at
run time the agent picks the kind by the height it felt.
"""

from __future__ import annotations

import mujoco
import numpy as np

from darkdrawer import processes
from darkdrawer.drawer.agent import Agent, Hand
from darkdrawer.drawer.grasping import LOW_TOP, Grasp, mode_of, sample, space
from darkdrawer.drawer.retrieval import Trial, sample_trial
from darkdrawer.drawer.scene import Drawer, DrawerConfig
from darkdrawer.progress import progress as progress_bar

TUNE_P = 2  # objects per tuning drawer: the target and one neighbour that must stay in
TOP = 5  # candidates re-scored on fresh placements
PARENTS = 4  # candidates a refinement round perturbs
REFINE_SCALE = 0.1  # perturbations' std, as a fraction of each number's search range
_POOL: dict = {}


def grasp_trial(objects, trial: Trial, grasp: Grasp, kind: str, cfg: DrawerConfig) -> bool:
    """Visit the target's compartment, grasp and lift its object with ``grasp`` as the ``kind``
    grasp: whether that succeeded."""
    drawer = Drawer([objects[n] for n in trial.objects], list(trial.compartments), trial.poses,
                    cfg, trial.offsets)
    data = mujoco.MjData(drawer.model)
    drawer.reset(data)
    agent = Agent(Hand(drawer, data), cfg, {kind: grasp})
    found = agent.visit(trial.compartments[trial.target])
    if found.touch is None:
        return False
    agent.retrieve(found)
    return drawer.retrieved(data, trial.target)


def _init(objects, kind, cfg) -> None:
    _POOL.update(objects=objects, kind=kind, cfg=cfg)


def _task(args) -> bool:
    trial, grasp = args
    return grasp_trial(_POOL["objects"], trial, grasp, _POOL["kind"], _POOL["cfg"])


def targets(objects, kind: str) -> list[str]:
    """The training objects a ``kind`` grasp is tuned on."""
    names = objects.names
    if kind == "free-low":
        return [n for n in names if objects[n].extent[2] < LOW_TOP]
    if kind == "free":
        return [n for n in names if objects[n].extent[2] >= LOW_TOP]
    return list(names)


def _placements(names, aims, n: int, seed: int, stream: int) -> list[Trial]:
    return [sample_trial(names, TUNE_P, rng, target=str(rng.choice(aims)))
            for rng in (np.random.default_rng([seed, stream, k]) for k in range(n))]


def perturb(grasp: Grasp, rng: np.random.Generator, kind: str) -> Grasp:
    """``grasp`` with Gaussian noise of REFINE_SCALE of each range, clipped to the box."""
    values = grasp.to_json()
    return Grasp(**{k: float(np.clip(values[k] + rng.normal(0.0, REFINE_SCALE * (hi - lo)),
                                     lo, hi)) for k, (lo, hi) in space(kind).items()})


def tune_grasp(objects, kind: str = "clamped", candidates: int = 48, trials: int = 16,
               confirm: int = 48, seed: int = 0, workers: int | None = 1, rounds: int = 0,
               progress: bool = True, executor: str = "local",
               address: str | None = None) -> dict:
    """Random search for the ``kind`` grasp on the training split of ObjectSet ``objects``:
    the chosen grasp, its confirmation score and every candidate's score. Trials run on
    ``workers`` processes (Ray actors with ``executor="ray"``), with the same result."""
    mode = mode_of(kind)
    cfg = DrawerConfig(mode=mode)
    if min(candidates, trials, confirm) < 1:
        raise ValueError("candidates, trials and confirm must be >= 1")
    pool = objects.split("train")
    aims = targets(pool, kind)
    if not aims:
        raise ValueError(f"no training object of {objects.name!r} is for the {kind} grasp")
    rng = np.random.default_rng([seed, 1])
    grasps = [sample(rng, kind) for _ in range(candidates)]
    search = _placements(pool.names, aims, trials, seed, 0)
    fresh = _placements(pool.names, aims, confirm, seed, 1)
    total = (candidates + rounds * (candidates // 2)) * trials + min(TOP, candidates) * confirm
    with progress_bar(total, f"tune-grasp ({kind})", "trial", enabled=progress) as bar, \
            processes.pool(workers, _init, (pool, kind, cfg), executor, address) as ex:
        def score(grasp_list, placements) -> list[float]:
            tasks = [(t, g) for g in grasp_list for t in placements]
            flags = []
            for ok in ex.map(_task, tasks, chunksize=4):
                flags.append(ok)
                bar.update(1)
            return list(np.mean(np.reshape(flags, (len(grasp_list), -1)), axis=1))

        first = score(grasps, search)
        for _ in range(rounds):
            parents = [grasps[i] for i in np.argsort(first)[::-1][:PARENTS]]
            children = [perturb(parents[k % PARENTS], rng, kind) for k in range(candidates // 2)]
            grasps += children
            first += score(children, search)
        top = list(np.argsort(first)[::-1][:TOP])
        second = score([grasps[i] for i in top], fresh)
    best = top[int(np.argmax(second))]
    return {"kind": kind, "mode": mode, "object_set": objects.name, "split": "train",
            "seed": seed, "objects": list(pool.names), "targets": aims,
            "space": {k: list(v) for k, v in space(kind).items()},
            "trials": trials, "confirm": confirm, "rounds": rounds,
            "grasp": grasps[best].to_json(),
            "confirm_success": float(max(second)),
            "candidates": [{"grasp": g.to_json(), "success": float(s),
                            "confirm_success": (float(second[top.index(i)]) if i in top
                                                else None)}
                           for i, (g, s) in enumerate(zip(grasps, first, strict=True))]}
