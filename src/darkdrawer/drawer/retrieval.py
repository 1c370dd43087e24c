"""One retrieval by touch: the agent acts through the env on a drawn problem, then is judged.

Each trial is one episode of DrawerRetrieval-v0 (env.py) on a drawn Trial: the agent
(agent.py), which holds only the env's observations and the fixture geometry, visits all six
compartments and records the per-step touch of each object it finds (an empty compartment is
recognised by touch alone); the identifier (identify.py) embeds the query image it observes
and each exploration, and the agent picks the compartment nearest the query, grasps its object,
lifts it out and holds it. Only then is the env's ground truth read (``outcome``): success is
the env's (the target retrieved for SUCCESS_HOLD steps, every other object in the drawer), and
a failure is given its cause (CAUSES). Many trials, their workers, films and recordings: the
runner (runner.py).
"""

from __future__ import annotations

import contextlib

import numpy as np

from darkdrawer.drawer.agent import Agent, EpisodeOver, Found, Hand
from darkdrawer.drawer.baseline import PixelTemplateIdentifier
from darkdrawer.drawer.env import DrawerRetrievalEnv
from darkdrawer.drawer.identify import Identifier, InHandCheck, explorer_of
from darkdrawer.drawer.layout import MAX_OBJECTS
from darkdrawer.drawer.policy import Policy, policy_for
from darkdrawer.drawer.recording import Recorded
from darkdrawer.drawer.scene import DrawerConfig
from darkdrawer.drawer.trial import Trial
from darkdrawer.objects import ObjectModel
from darkdrawer.sim import scene, simulate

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
        self.explorer = explorer_of(identifier)

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """The target's other exploration, embedded: (B, 64, 64) -> (B, D)."""
        return np.repeat(self.identifier.embed_touch(self.touch), len(images), axis=0)

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """The identifier's own: (B, T, 19) N -> (B, D)."""
        return self.identifier.embed_touch(touch)


def other_exploration(obj: ObjectModel, policy: Policy, rng: np.random.Generator,
                      explorer=None) -> np.ndarray:
    """An exploration of ``obj`` as the policy's mode's dataset explores it (its routine,
    steps and aim; free: or by ``explorer``, agent.Explorer), in a fresh random pose (free: and
    placement): touch (steps, 19) float32 N."""
    if policy.mode.clamped:
        return simulate.run_episodes(obj, scene.random_poses(rng, 1), policy.steps, 1,
                                     explore=policy.routine).touch[0]
    from darkdrawer.drawer.episodes import draw_placement, free_episode  # noqa: PLC0415

    return free_episode(obj, *draw_placement(rng), policy.steps, policy.routine, policy.aim,
                        explorer)[0]


def identifier_record(identifier) -> dict:
    """What produced a result: a learned model's checkpoint (its folder, method and digest), or
    the baseline by name."""
    if isinstance(identifier, InHandCheck):
        return {**identifier_record(identifier.identifier),
                "check_in_hand": identifier_record(identifier.checker)}
    if callable(getattr(identifier, "record", None)):  # a learned model (methods.base.Model)
        return identifier.record()
    if isinstance(identifier, PixelTemplateIdentifier):
        return {"kind": "baseline", "name": "pixel-template"}
    return {"kind": type(identifier).__name__}


def run_trial(objects, trial: Trial, query: np.ndarray | None, identifier: Identifier,
              policy: Policy | None = None, cfg: DrawerConfig | None = None,
              frames: list | None = None, transitions: list | None = None) -> dict:
    """Search every compartment, choose one by touch, grasp its object, lift it out, all through
    the env (env.py): the decision, judged by the env's ground truth once the agent is done.

    ``query`` (64, 64) uint8 replaces the target's rendered image (None: rendered). ``cfg``
    defaults to DrawerConfig(), ``policy`` to the mode's for ``identifier`` (policy_for). With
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
        body, obs, identifier, cfg=cfg, policy=policy,
        on_step=None if frames is None else on_step,
        on_choice=lambda pick, distances: shown.update(distances=distances,
                                                       chosen=pick.compartment))
    env.close()
    return judge(trial, agent, pick, distances, env.outcome())


def run_agent(env, obs: dict, identifier: Identifier, *, cfg: DrawerConfig | None = None,
              policy: Policy | None = None,
              on_step=None, on_choice=None) -> tuple[Agent, Found | None, dict[int, float]]:
    """The scripted agent with ``identifier`` in a drawer env (or a wrapper of one) just reset
    to ``obs``: search every compartment, choose one (Agent.decide), grasp its object and lift
    it out, until the episode ends; (the agent, the chosen compartment's Found or None, the
    distances by compartment). The env's ``outcome()`` then judges it. ``cfg`` defaults to the
    env's, ``policy`` to the mode's for ``identifier`` (policy_for); ``on_step()`` is called
    after every step, ``on_choice(pick, distances)`` once the choice is made."""
    cfg = cfg or env.unwrapped.cfg
    agent = Agent(Hand(env, obs, on_step), cfg, policy or policy_for(cfg.mode, identifier),
                  explorer_of(identifier))
    pick, distances = None, {}
    with contextlib.suppress(EpisodeOver):
        pick, distances = agent.decide(identifier)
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
        "checked_in_hand": {str(c): round(x, 4) for c, x in agent.checked.items()},
        "identified": chosen == trial.target if known else None,
        "grasped": bool(grasped), "grasp_attempts": agent.attempts,
        "success": bool(outcome["success"]) if known else None,
        "end": outcome["end"], "target_lifted": outcome["target_lifted"],
        "unstable": outcome["end"] == "unstable", "sim_steps": outcome["steps"]}
    decision["cause"] = failure_cause(decision) if known else None
    return decision
