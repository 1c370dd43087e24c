"""The drawer's runner: many trials, on worker processes or Ray actors, filmed, recorded.

``retrieve`` draws ``trials`` problems (trial.py), seeded by (seed, trial), runs each as one
trial through the env (retrieval.run_trial) on ``options.workers`` processes (or Ray actors),
counts the rates with their Wilson intervals and the failures by cause, films the first trial
or the first of each outcome again (trials are deterministic), and hands every trial to its
recording callback (recording.Recording). The workers receive the pool, the identifier, the
Policy and the DrawerConfig once: any number of them gives the same decisions as one.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from darkdrawer import artefacts, cluster, lerobot, processes, stats
from darkdrawer.drawer.baseline import PixelTemplateIdentifier
from darkdrawer.drawer.identify import Identifier, InHandCheck, check_images, explorer_of
from darkdrawer.drawer.layout import check_p
from darkdrawer.drawer.policy import Policy, policy_for
from darkdrawer.drawer.recording import Recording
from darkdrawer.drawer.retrieval import (
    CAUSES,
    TouchQuery,
    identifier_record,
    other_exploration,
    run_trial,
)
from darkdrawer.drawer.scene import DrawerConfig
from darkdrawer.drawer.trial import Trial, query_images, sample_trial, split_objects
from darkdrawer.options import IN_PROCESS, RunOptions
from darkdrawer.progress import progress as progress_bar
from darkdrawer.sim import render


def _rate(flags) -> float | None:
    flags = [f for f in flags if f is not None]
    return float(np.mean(flags)) if flags else None


def _rate_interval(flags) -> list[float] | None:
    flags = [f for f in flags if f is not None]
    return list(stats.wilson(sum(flags), len(flags))) if flags else None


_WORKER: dict = {}


def _on_device(identifier, device: str):
    """A learned identifier's networks moved to ``device`` (the templates have none)."""
    return identifier.to(device) if hasattr(identifier, "to") else identifier


def _init_worker(pool, identifier, policy, cfg, device, record) -> None:
    import torch  # noqa: PLC0415 - a learned identifier's threads: one per worker

    torch.set_num_threads(1)
    _WORKER.update(pool=pool, identifier=_on_device(identifier, device), policy=policy,
                   cfg=cfg, record=record)


def _problem(pool, identifier, trial: Trial, touch_seed: list[int] | None, policy: Policy):
    """The identifier a trial runs with: ``identifier``, or its touch-query ceiling (the
    target's other exploration, seeded by ``touch_seed``)."""
    if touch_seed is None:
        return identifier
    obj = pool[trial.objects[trial.target]]
    return TouchQuery(identifier, other_exploration(obj, policy, np.random.default_rng(touch_seed),
                                                    explorer_of(identifier)))


def _worker_trial(args) -> tuple[dict, list | None]:
    trial, image, touch_seed = args
    w = _WORKER
    ident = _problem(w["pool"], w["identifier"], trial, touch_seed, w["policy"])
    recorded = [] if w["record"] else None
    return run_trial(w["pool"], trial, image, ident, w["policy"], w["cfg"], None,
                     recorded), recorded


def retrieve(objects, identifier: Identifier | None = None, p: int = 3, split: str = "novel",
             target: str | None = None, query: np.ndarray | None = None, trials: int = 1,
             seed: int = 0, video: str | None = None, progress: bool = True,
             cfg: DrawerConfig | None = None, policy: Policy | None = None,
             options: RunOptions = IN_PROCESS,
             touch_query: bool = False, video_failures: str | None = None,
             video_success: str | None = None, record: str | None = None,
             overwrite: bool = False) -> dict:
    """Retrieve by touch from drawers of ``p`` objects, ``trials`` times: decisions, rates with
    their 95 % Wilson intervals, and the failures counted by cause (CAUSES).

    ``identifier`` defaults to a PixelTemplateIdentifier over the split. ``target`` (a name) is
    put in every drawer; ``query`` (64, 64) uint8 replaces the rendered image of the target
    (with no target, the trials are scored by grasp alone). ``touch_query``: the query is the
    target's touch from another exploration instead of its image (the identifier's
    touch-query ceiling, on the same drawers). ``video``: MP4 of the first trial;
    ``video_failures``: a folder, MP4s of the first failed trial of each cause, and
    ``video_success`` an MP4 of the first successful one (each run again, deterministically);
    ``record``: a new folder, every trial as an episode of a LeRobot
    dataset (darkdrawer.lerobot), replacing one there only with ``overwrite``; every output is
    checked before the first trial (darkdrawer.artefacts). ``cfg`` defaults to DrawerConfig()
    (the clamped mode), ``policy`` to the mode's for the identifier (policy.policy_for);
    ``options.workers`` processes run the trials, or Ray actors on the cluster at
    ``options.address`` (all its CPUs when None) with
    ``options.executor="ray"``: the same decisions for any number and either one. A learned
    identifier's networks run on ``options.device`` ("auto", "cpu", "cuda"); by default, all
    of it in this process, on the CPU.
    """
    cfg = cfg or DrawerConfig()
    cfg.validate()
    pool = split_objects(objects, split, target)
    check_p(p, len(pool))
    if query is not None:
        query = check_images(np.asarray(query)[None])[0]
        if touch_query:
            raise ValueError("touch_query replaces the query image: give one or the other")
    if touch_query and isinstance(identifier, InHandCheck):
        raise ValueError("the touch-query ceiling is the search's identifier's: run it without "
                         "the in-hand check")
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if policy is not None:
        policy.validate(cfg.mode)
    options.validate()
    for named in (video, video_success):  # as named, and as written: .mp4 (.gif: no ffmpeg)
        for path in () if named is None else (Path(named), Path(named).with_suffix(".mp4"),
                                              Path(named).with_suffix(".gif")):
            artefacts.claim(path, artefacts.VIDEO)
    if video_failures is not None:
        artefacts.claim(video_failures, artefacts.VIDEOS)
    if record is not None:
        lerobot.check_output(record, overwrite)  # before any work; Recording creates it
    workers, executor, address, device = (options.workers, options.executor, options.address,
                                          options.device)
    identifier = identifier if identifier is not None else PixelTemplateIdentifier(
        pool, seed=seed, mode=cfg.mode)
    policy = policy or policy_for(cfg.mode, identifier)
    start = time.perf_counter()
    problems = [sample_trial(pool.names, p, np.random.default_rng([seed, k]), target)
                for k in range(trials)]
    if query is None:
        images = query_images(pool, problems)  # one renderer per target object, here
    else:
        images = [query] * trials
        if target is None:  # the user's image of an unknown object: grasps alone are scored
            problems = [dataclasses.replace(t, target=None, query_pose=None) for t in problems]
    seeds = [[seed, k, 1] if touch_query else None for k in range(trials)]
    jobs = list(zip(problems, images, seeds, strict=True))

    on_trial = None if record is None else Recording(record, overwrite)

    def one(job, frames=None, transitions=None) -> dict:
        trial, image, touch_seed = job
        return run_trial(pool, trial, image, _problem(pool, identifier, trial, touch_seed,
                                                      policy), policy, cfg, frames, transitions)

    frames: list = []
    decisions: list[dict] = []

    def done(decision: dict, transitions: list | None, bar) -> None:
        if on_trial is not None:
            on_trial(decision, transitions, jobs[len(decisions)][1])
        decisions.append(decision)
        bar.update(1)

    with progress_bar(trials, "retrieve", "trial", enabled=progress) as bar:
        if video is not None:  # the first trial, filmed, here
            recorded = [] if on_trial is not None else None
            done(one(jobs[0], frames, recorded), recorded, bar)
        rest = jobs[len(decisions):]
        if executor == "local" and (workers is None or workers == 1 or len(rest) < 2):
            identifier = _on_device(identifier, device)
            for job in rest:
                recorded = [] if on_trial is not None else None
                done(one(job, None, recorded), recorded, bar)
        else:
            with processes.pool(min(workers or cluster.cpus(address), len(rest)), _init_worker,
                                (pool, identifier, policy, cfg, device, on_trial is not None),
                                executor, address) as ex:
                for decision, recorded in ex.map(_worker_trial, rest):
                    done(decision, recorded, bar)
    seconds = time.perf_counter() - start
    identified = [d["identified"] for d in decisions]
    given_id = [d["grasped"] for d in decisions if d["identified"]]
    success = [d["success"] for d in decisions]
    causes = [d["cause"] for d in decisions]
    result = {
        "object_set": objects.name, "split": split, "p": p, "mode": cfg.mode.name,
        "query": "touch" if touch_query else "image",
        "trials": trials, "seed": seed, "steps": policy.steps, "routine": policy.routine,
        "aim": policy.aim,
        "identifier": identifier_record(identifier),
        "chance": 1.0 / p, "workers": workers,
        "executor": executor,
        "policy": policy.to_json(),
        "identification_accuracy": _rate(identified),
        "grasp_success_given_identified": _rate(given_id),
        "overall_success": _rate(success),
        "intervals": {"identification_accuracy": _rate_interval(identified),
                      "grasp_success_given_identified": _rate_interval(given_id),
                      "overall_success": _rate_interval(success)},
        "failures": {c: causes.count(c) for c in CAUSES} if target is not None or query is None
        else None,
        "grasp_success": _rate([d["grasped"] for d in decisions]),
        "empty_recognised": _rate([d["empty_correct"] for d in decisions]),
        "seconds_per_trial": seconds / trials,
        "sim_steps_per_trial": float(np.mean([d["sim_steps"] for d in decisions])),
        "decisions": decisions, "video": None, "failure_videos": {}, "success_video": None,
    }
    if video is not None:
        result["video"] = str(render.write_video(frames, video))
    if on_trial is not None:
        result["record"] = str(on_trial.close(result))
    if video_failures is not None:
        result["failure_videos"] = film_failures(decisions, lambda k, fr: one(jobs[k], fr),
                                                 video_failures)
    first = next((k for k, d in enumerate(decisions) if d["success"]), None)
    if video_success is not None and first is not None:
        result["success_video"] = film_again(decisions, lambda k, fr: one(jobs[k], fr), first,
                                             Path(video_success))
    return result


def film_again(decisions: list[dict], rerun, k: int, path: Path) -> str:
    """The MP4 at ``path`` of trial k, ``rerun(k, frames)`` filming it again: the same
    decision, or a RuntimeError (trials are deterministic); the path written."""
    frames: list = []
    again = rerun(k, frames)
    if (again["cause"], again["success"]) != (decisions[k]["cause"], decisions[k]["success"]):
        raise RuntimeError(f"trial {k} ran again ended {again['cause']!r}, first "
                           f"{decisions[k]['cause']!r}: the trials are not deterministic")
    return str(render.write_video(frames, path))


def film_failures(decisions: list[dict], rerun, folder: str) -> dict[str, str]:
    """MP4s in ``folder`` of the first failed trial of each cause (film_again): cause -> path."""
    out: dict[str, str] = {}
    Path(folder).mkdir(parents=True, exist_ok=True)
    for cause in CAUSES:
        k = next((k for k, d in enumerate(decisions) if d["cause"] == cause), None)
        if k is not None:
            out[cause] = film_again(decisions, rerun, k, Path(folder) / f"{cause}-trial{k}.mp4")
    return out
