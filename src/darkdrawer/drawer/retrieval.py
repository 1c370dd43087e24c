"""Retrieval by touch: sample a problem, let the agent act through the env, judge, count.

Each trial is one episode of DrawerRetrieval-v0 (env.py) on a drawn Trial: the agent
(agent.py), which holds only the env's observations and the fixture geometry, visits all six
compartments and records the per-step touch of each object it finds (an empty compartment is
recognised by touch alone); the identifier (identify.py) embeds the query image it observes
and each exploration, and the agent picks the compartment nearest the query, grasps its object,
lifts it out and holds it. Only then is the env's ground truth read (``outcome``): success is
the env's (the target retrieved for SUCCESS_HOLD steps, every other object in the drawer), and
a failure is given its cause (CAUSES). Trials are independent problems seeded by (seed,
trial): ``workers`` processes give the same decisions as one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from pathlib import Path

import numpy as np

from darkdrawer import artefacts, cluster, lerobot, processes, stats
from darkdrawer.drawer.agent import Agent, EpisodeOver, Found, Hand
from darkdrawer.drawer.env import DrawerRetrievalEnv
from darkdrawer.drawer.identify import (
    Identifier,
    PixelTemplateIdentifier,
    check_images,
    embed_query,
    embed_touch,
    nearest,
)
from darkdrawer.drawer.layout import MAX_OBJECTS, check_p
from darkdrawer.drawer.scene import DrawerConfig
from darkdrawer.drawer.trial import Trial, query_images, sample_trial, split_objects
from darkdrawer.objects import ObjectModel
from darkdrawer.options import IN_PROCESS, RunOptions
from darkdrawer.progress import progress as progress_bar
from darkdrawer.sim import render, routine, scene, simulate

# each recorded episode's decision keys, kept in the recording's meta/darkdrawer.json
RECORDED = ("objects", "compartments", "target", "chosen", "success", "end", "cause")
VIDEO_STRIDE = 8  # control steps per video frame: twice real time at render.VIDEO_FPS
BARS = (150, 10, 120, 16)  # px: the distance chart's top, left, width, and each bar's height
BAR_RGB = ((150, 150, 150), (60, 200, 90))  # the other compartments, the chosen one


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


CAUSES = ("wrong_compartment", "missed", "dropped", "other_object", "time_limit", "unstable")
# why a trial failed, in the order they are tested: the chosen compartment does not hold the
# target; the grasp never lifted the target out; it was lifted, then lost before SUCCESS_HOLD;
# another object was lifted or knocked out of the drawer; the env's time limit; the physics
_ENDS = {"other": "other_object", "time limit": "time_limit", "unstable": "unstable"}


def failure_cause(decision: dict) -> str | None:
    """Why a trial with a known target failed (one of CAUSES); None for a success."""
    if decision["success"]:
        return None
    end = decision["end"]
    if decision["chosen_compartment"] is None and end in _ENDS:
        return _ENDS[end]  # the episode ended before the agent chose
    if not decision["identified"]:
        return "wrong_compartment"
    if end in _ENDS:
        return _ENDS[end]
    return "dropped" if decision["target_lifted"] else "missed"


class TouchQuery:
    """The touch-query ceiling of ``identifier``: the query is the target's own touch from
    another exploration (T, 19) N, embedded as touch; the image is ignored."""

    def __init__(self, identifier: Identifier, touch: np.ndarray):
        self.identifier, self.touch = identifier, np.asarray(touch, np.float32)[None]
        self.checkpoint = getattr(identifier, "checkpoint", None)  # its metadata, if any

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """The target's other exploration, embedded: (B, 64, 64) -> (B, D)."""
        return np.repeat(self.identifier.embed_touch(self.touch), len(images), axis=0)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """The identifier's own: (B, T, 19) N -> (B, D)."""
        return self.identifier.embed_touch(touch)


def other_exploration(obj: ObjectModel, cfg: DrawerConfig, rng: np.random.Generator,
                      steps: int = routine.DEFAULT_STEPS,
                      explore: str = routine.ROUTINE_NAME) -> np.ndarray:
    """An exploration of ``obj`` with the routine named ``explore``, as the mode's dataset
    explores it, in a fresh random pose (free: and placement): touch (steps, 19) float32 N."""
    if cfg.mode.clamped:
        return simulate.run_episodes(obj, scene.random_poses(rng, 1), steps, 1,
                                     explore=explore).touch[0]
    from darkdrawer.drawer.episodes import draw_placement, free_episode  # noqa: PLC0415

    return free_episode(obj, *draw_placement(rng), steps, explore)[0]


def explored_with(identifier) -> str:
    """The routine an identifier's touch was explored with: a learned model's checkpoint
    records it (its training store's); the paper's routine otherwise."""
    return (getattr(identifier, "checkpoint", None) or {}).get("routine", routine.ROUTINE_NAME)


def identifier_record(identifier) -> dict:
    """What produced a result: a learned model's checkpoint (its folder, method and digest), or
    the baseline by name."""
    if callable(getattr(identifier, "record", None)):  # a learned model (methods.base.Model)
        return identifier.record()
    if isinstance(identifier, PixelTemplateIdentifier):
        return {"kind": "baseline", "name": "pixel-template"}
    return {"kind": type(identifier).__name__}


class Recorded:
    """An env's ``step`` that appends each transition to ``out``: (touch (19,), qpos (25,),
    action (16,), reward, terminated, truncated), the observation the one acted on."""

    def __init__(self, env, obs: dict, out: list):
        self._env, self._obs, self._out = env, obs, out

    def step(self, action):
        """The env's step, recorded."""
        obs, reward, terminated, truncated, _ = result = self._env.step(action)
        self._out.append((self._obs["touch"], self._obs["qpos"], np.array(action, np.float64),
                          float(reward), terminated, truncated))
        self._obs = obs
        return result


def run_trial(objects, trial: Trial, query: np.ndarray | None, identifier: Identifier,
              steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig | None = None,
              frames: list | None = None, grasps: dict | None = None,
              recheck: float | None = None, transitions: list | None = None) -> dict:
    """Search every compartment, choose one by touch, grasp its object, lift it out, all through
    the env (env.py): the decision, judged by the env's ground truth once the agent is done.

    ``query`` (64, 64) uint8 replaces the target's rendered image (None: rendered). ``cfg``
    defaults to DrawerConfig(); ``grasps`` (mode or name -> grasp) to the mode's own,
    ``recheck`` to the mode's (decide). With
    ``frames`` (a list), video frames with the query inset (and, once chosen, the distances)
    are appended; with ``transitions`` (a list), every step (Recorded).
    """
    cfg = cfg or DrawerConfig()
    env = DrawerRetrievalEnv(objects, split="all", p=None, cfg=cfg,
                             render_mode=None if frames is None else "rgb_array")
    obs, _ = env.reset(options={"trial": trial, "query": query})
    shown: dict = {}

    def on_step() -> None:
        if env.elapsed % VIDEO_STRIDE == 0:
            frame = env.render()
            frames.append(draw_distances(frame, shown["distances"], shown["chosen"])
                          if shown else frame)

    if frames is not None:
        frames.append(env.render())
    body = env if transitions is None else Recorded(env, obs, transitions)
    agent, pick, distances = run_agent(
        body, obs, identifier, cfg=cfg, grasps=grasps, recheck=recheck, steps=steps,
        on_step=None if frames is None else on_step,
        on_choice=lambda pick, distances: shown.update(distances=distances,
                                                       chosen=pick.compartment))
    env.close()
    return judge(trial, agent, pick, distances, env.outcome())


def run_agent(env, obs: dict, identifier: Identifier, *, cfg: DrawerConfig | None = None,
              grasps: dict | None = None,
              recheck: float | None = None, steps: int = routine.DEFAULT_STEPS,
              on_step=None, on_choice=None) -> tuple[Agent, Found | None, dict[int, float]]:
    """The scripted agent with ``identifier`` in a drawer env (or a wrapper of one) just reset
    to ``obs``: search every compartment, choose one (decide), grasp its object and lift it
    out, until the episode ends; (the agent, the chosen compartment's Found or None, the
    distances by compartment). The env's ``outcome()`` then judges it. ``cfg`` defaults to the
    env's; ``on_step()`` is called after every step, ``on_choice(pick, distances)`` once the
    choice is made."""
    cfg = cfg or env.unwrapped.cfg
    agent = Agent(Hand(env, obs, on_step), cfg, grasps, steps, explored_with(identifier))
    pick, distances = None, {}
    with contextlib.suppress(EpisodeOver):
        pick, distances = decide(agent, identifier, recheck)
        if pick is not None:
            if on_choice is not None:
                on_choice(pick, distances)
            agent.retrieve(pick)
    return agent, pick, distances


def judge(trial: Trial, agent: Agent, pick: Found | None, distances: dict[int, float],
          outcome: dict) -> dict:
    """A trial's decision record from what the agent did and the env's ground truth."""
    felt_empty = sorted(f.compartment for f in agent.found if f.touch is None)
    chosen_c = None if pick is None else pick.compartment
    where = dict(zip(trial.compartments, range(len(trial.objects)), strict=True))
    chosen = where.get(chosen_c)
    known = trial.target is not None
    # with a target, the env's success; without one (a user's image), the chosen object out
    grasped = (chosen is not None and trial.objects[chosen] in outcome["retrieved"]
               if not known else chosen == trial.target and outcome["success"])
    decision = {
        "mode": agent.cfg.mode.name, "objects": list(trial.objects),
        "compartments": list(trial.compartments),
        "target": trial.objects[trial.target] if known else None,
        "chosen": None if chosen is None else trial.objects[chosen],
        "chosen_compartment": chosen_c, "felt_empty": felt_empty,
        "empty_correct": felt_empty == sorted(set(range(MAX_OBJECTS)) - set(trial.compartments)),
        "distances": {str(c): round(x, 4) for c, x in distances.items()},
        "identified": chosen == trial.target if known else None,
        "grasped": bool(grasped), "grasp_attempts": agent.attempts,
        "success": bool(outcome["success"]) if known else None,
        "end": outcome["end"], "target_lifted": outcome["target_lifted"],
        "unstable": outcome["end"] == "unstable", "sim_steps": outcome["steps"]}
    decision["cause"] = failure_cause(decision) if known else None
    return decision


def decide(agent: Agent, identifier: Identifier,
           recheck: float | None = None) -> tuple[Found | None, dict[int, float]]:
    """The agent's whole decision: search every compartment, embed its touch and the query
    image it observes, pick the nearest: the chosen compartment's Found (None: all felt
    empty) and the distances by compartment. ``recheck`` (a relative margin; default the
    mode's): when the second nearest is within it of the nearest, both are explored again and
    each one's embedding is the mean of its two explorations'."""
    recheck = agent.cfg.mode.recheck if recheck is None else recheck
    found = agent.search()
    explored = [f for f in found if f.touch is not None]
    if not explored:
        return None, {}
    q = embed_query(identifier, agent.hand.query())
    emb = embed_touch(identifier, np.stack([f.touch for f in explored]))
    k, dist = nearest(q, emb)
    if recheck is not None and recheck > 0 and len(explored) > 1:
        first, second = np.argsort(dist, kind="stable")[:2]
        if dist[second] - dist[first] <= recheck * dist[first]:
            for j in (first, second):
                again = agent.visit(explored[j].compartment)
                if again.touch is not None:
                    emb[j] = (emb[j] + embed_touch(identifier, again.touch[None])[0]) / 2
            k, dist = nearest(q, emb)
    return explored[k], {f.compartment: float(x) for f, x in zip(explored, dist, strict=True)}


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


def _init_worker(pool, identifier, steps, cfg, grasps, device, recheck, record) -> None:
    import torch  # noqa: PLC0415 - a learned identifier's threads: one per worker

    torch.set_num_threads(1)
    _WORKER.update(pool=pool, identifier=_on_device(identifier, device), steps=steps, cfg=cfg,
                   grasps=grasps, recheck=recheck, record=record)


def _problem(pool, identifier, trial: Trial, touch_seed: list[int] | None, cfg, steps):
    """The identifier a trial runs with: ``identifier``, or its touch-query ceiling (the
    target's other exploration, seeded by ``touch_seed``)."""
    if touch_seed is None:
        return identifier
    obj = pool[trial.objects[trial.target]]
    return TouchQuery(identifier, other_exploration(obj, cfg, np.random.default_rng(touch_seed),
                                                    steps, explored_with(identifier)))


def _worker_trial(args) -> tuple[dict, list | None]:
    trial, image, touch_seed = args
    w = _WORKER
    ident = _problem(w["pool"], w["identifier"], trial, touch_seed, w["cfg"], w["steps"])
    recorded = [] if w["record"] else None
    return run_trial(w["pool"], trial, image, ident, w["steps"], w["cfg"], None, w["grasps"],
                     w["recheck"], recorded), recorded


def retrieve(objects, identifier: Identifier | None = None, p: int = 3, split: str = "novel",
             target: str | None = None, query: np.ndarray | None = None, trials: int = 1,
             seed: int = 0, video: str | None = None, progress: bool = True,
             steps: int = routine.DEFAULT_STEPS, cfg: DrawerConfig | None = None,
             grasps: dict | None = None, options: RunOptions = IN_PROCESS,
             touch_query: bool = False, video_failures: str | None = None,
             video_success: str | None = None,
             recheck: float | None = None, record: str | None = None,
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
    (the clamped mode), ``grasps`` and ``recheck`` (decide) to the mode's own;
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
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if recheck is not None and recheck < 0:
        raise ValueError(f"recheck is a margin >= 0 (0: never), got {recheck}")
    options.validate()
    for named in (video, video_success):  # as named, and as written: .mp4 (.gif: no ffmpeg)
        for path in () if named is None else (Path(named), Path(named).with_suffix(".mp4"),
                                              Path(named).with_suffix(".gif")):
            artefacts.claim(path, artefacts.VIDEO)
    if video_failures is not None:
        artefacts.claim(video_failures, artefacts.VIDEOS)
    if record is not None:
        lerobot.check_output(record, overwrite)
    workers, executor, address, device = (options.workers, options.executor, options.address,
                                          options.device)
    identifier = identifier if identifier is not None else PixelTemplateIdentifier(
        pool, seed=seed, mode=cfg.mode)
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

    writer = None if record is None else lerobot.LeRobotWriter(
        record, lerobot.FPS, lerobot.drawer_features(render.IMAGE_SIZE), overwrite=overwrite)

    def one(job, frames=None, transitions=None) -> dict:
        trial, image, touch_seed = job
        return run_trial(pool, trial, image, _problem(pool, identifier, trial, touch_seed, cfg,
                                                      steps), steps, cfg, frames, grasps,
                         recheck, transitions)

    frames: list = []
    decisions: list[dict] = []

    def done(decision: dict, transitions: list | None, bar) -> None:
        if writer is not None:
            image = jobs[len(decisions)][1]
            writer.add_episode(lerobot.transitions_to_frames(transitions, image,
                                                             bool(decision["success"])),
                               lerobot.DRAWER_TASK, {k: decision[k] for k in RECORDED})
        decisions.append(decision)
        bar.update(1)

    with progress_bar(trials, "retrieve", "trial", enabled=progress) as bar:
        if video is not None:  # the first trial, filmed, here
            recorded = [] if writer is not None else None
            done(one(jobs[0], frames, recorded), recorded, bar)
        rest = jobs[len(decisions):]
        if executor == "local" and (workers is None or workers == 1 or len(rest) < 2):
            identifier = _on_device(identifier, device)
            for job in rest:
                recorded = [] if writer is not None else None
                done(one(job, None, recorded), recorded, bar)
        else:
            with processes.pool(min(workers or cluster.cpus(address), len(rest)), _init_worker,
                                (pool, identifier, steps, cfg, grasps, device, recheck,
                                 writer is not None), executor, address) as ex:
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
        "trials": trials, "seed": seed, "steps": steps, "routine": explored_with(identifier),
        "identifier": identifier_record(identifier),
        "chance": 1.0 / p, "workers": workers,
        "executor": executor,
        "grasps": {cfg.mode.name: cfg.mode.grasp_of(grasps).to_json()},
        "recheck": cfg.mode.recheck if recheck is None else recheck,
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
    if writer is not None:
        result["record"] = str(writer.close({
            "kind": "drawer", **{k: result[k] for k in (
                "object_set", "split", "p", "mode", "trials", "seed", "overall_success",
                "identifier")}}))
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
