"""Choosing a grasp on training objects only: a random search over a mode's grasp box.

The search: ``candidates`` grasps drawn uniformly, then ``rounds`` of refinement, each drawing
``candidates // 2`` perturbations (Gaussian, REFINE_SCALE of each range) of the best four so
far. Each candidate is scored by its success over the same ``trials`` placements: a drawer of
TUNE_P training objects (in the mode's conditions: free mode with offsets), the agent visits
the target's compartment as in a trial (finds it, explores it), reaches it again (docks, or
feels where the object lies now), then grasps and lifts it out; success as in a trial (the
env's: the target held out for SUCCESS_HOLD steps, the other still in the drawer). Everything
up to the grasp is the same for every candidate, so it runs once per placement and each
candidate starts from its snapshot (Drawer.snapshot: the same arrays as running the whole
trial). The best TOP
candidates are scored again on ``confirm`` fresh placements and the best of those is chosen,
so that the chosen grasp's score is not the maximum of noisy estimates. With ``felt_below``
the free search counts only placements whose object the claw felt that low (a ByHeight
pair's low grasp); ``tune_portfolio`` adds, one at a time, the grasps that lift most of what
those before them miss. The novel objects are never used.
"""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np

from darkdrawer import processes
from darkdrawer.drawer.agent import Agent, EpisodeOver, Hand
from darkdrawer.drawer.env import DrawerRetrievalEnv
from darkdrawer.drawer.grasping import ByHeight, Portfolio
from darkdrawer.drawer.mode import Mode, get_mode
from darkdrawer.drawer.policy import policy_for, tuned_grasp
from darkdrawer.drawer.scene import DrawerConfig
from darkdrawer.drawer.trial import Trial, sample_trial, trial_drawer
from darkdrawer.lru import LruCache
from darkdrawer.options import IN_PROCESS, RunOptions
from darkdrawer.progress import progress as progress_bar

TUNE_P = 2  # objects per tuning drawer: the target and one neighbour that must stay in
TOP = 5  # candidates re-scored on fresh placements
PARENTS = 4  # candidates a refinement round perturbs
REFINE_SCALE = 0.1  # perturbations' std, as a fraction of each number's search range
PREPARED = 128  # placements a worker keeps prepared (visited and reached) between rounds
LOW_DRAWS = 8  # tune-grasp --felt-below: placements drawn for each one kept
PORTFOLIO_STREAMS = (3, 4)  # placement streams of a portfolio's search and its confirmation
_POOL: dict = {}


class Placement:
    """One tuning drawer, visited and reached once, through the env: grasps start from its
    snapshot."""

    def __init__(self, objects, trial: Trial, cfg: DrawerConfig):
        self.trial, self.cfg = trial, cfg
        self.drawer, data = trial_drawer(objects, trial, cfg)
        self.env, obs = DrawerRetrievalEnv.around(self.drawer, data, trial)
        agent = Agent(Hand(self.env, obs), cfg, policy_for(cfg.mode))
        self.found, self.reach = None, None
        with contextlib.suppress(EpisodeOver):  # exploring ended the episode: no grasp
            self.found = agent.visit(trial.compartments[trial.target])
            self.reach = None if self.found.touch is None else agent.reach(self.found)
        self.cur, self.steps = agent.cur.copy(), agent.hand.steps
        self.snap = self.drawer.snapshot(data)

    def grasp(self, grasp, attempts: int = 1, touch_grasp: bool = False) -> bool:
        """Whether ``grasp`` (of the mode's class) retrieves the target from the snapshot within
        ``attempts`` (the agent's retries; by touch with ``touch_grasp``): the env's success."""
        if self.reach is None:
            return False
        data = mujoco.MjData(self.drawer.model)
        self.drawer.restore(data, self.snap)
        policy = policy_for(self.cfg.mode, grasps={self.cfg.mode: grasp}, attempts=attempts,
                            touch_grasp=touch_grasp or None)
        agent = Agent(Hand(self.env, self.env.start(self.drawer, data, self.trial, None)[0]),
                      self.cfg, policy)
        agent.cur, agent.hand.steps = self.cur.copy(), self.steps
        with contextlib.suppress(EpisodeOver):
            agent.retrieve(self.found, self.reach, attempts)
        return self.env.outcome()["success"]


def _init(objects, cfg) -> None:
    _POOL.update(objects=objects, cfg=cfg, prepared=LruCache(PREPARED))


def _workers(options: RunOptions, objects, cfg: DrawerConfig):
    """The executor (a context manager) of ``options``' workers, each holding ObjectSet
    ``objects`` and drawer config ``cfg`` for its placements."""
    return processes.pool(options.workers, _init, (objects, cfg), options.executor,
                          options.address)


def _task(args) -> list[bool]:
    key, trial, grasps, attempts, touch_grasp = args
    placement = _POOL["prepared"].get(key, lambda: Placement(_POOL["objects"], trial,
                                                             _POOL["cfg"]))
    return [placement.grasp(g, attempts, touch_grasp) for g in grasps]


def _flags(ex, bar, grasps: list, placements: list[tuple], attempts: int = 1,
           touch_grasp: bool = False) -> np.ndarray:
    """Whether each of ``grasps`` succeeds on each of ``placements`` (within ``attempts``, by
    touch with ``touch_grasp``): (placements, grasps) bool, the placements mapped over
    executor ``ex``, progress bar ``bar`` advanced by a grasp each."""
    flags = []
    for ok in ex.map(_task, [(key, t, grasps, attempts, touch_grasp)
                             for key, t in placements]):
        flags.append(ok)
        bar.update(len(grasps))
    return np.array(flags, dtype=bool).reshape(len(placements), len(grasps))


def _scores(ex, bar, grasps: list, placements: list[tuple], attempts: int = 1,
            touch_grasp: bool = False) -> list[float]:
    """Each of ``grasps``' success over ``placements`` (as ``_flags``)."""
    return [float(x) for x in _flags(ex, bar, grasps, placements, attempts,
                                     touch_grasp).mean(axis=0)]


def _placements(names, n: int, seed: int, stream: int) -> list[tuple]:
    """``n`` tuning drawers of training objects ``names``, each with its key."""
    return [((stream, k), sample_trial(names, TUNE_P, rng, target=str(rng.choice(names))))
            for k, rng in enumerate(np.random.default_rng([seed, stream, k]) for k in range(n))]


def _felt_top(args) -> float | None:
    """The height (m) the claw felt the target of placement ``args`` (key, trial) at when
    reached; None: not reached."""
    key, trial = args
    placement = _POOL["prepared"].get(key, lambda: Placement(_POOL["objects"], trial,
                                                             _POOL["cfg"]))
    return None if placement.reach is None else float(placement.reach.top)


def _felt_below(ex, names, n: int, seed: int, stream: int, below: float | None) -> list[tuple]:
    """``n`` placements (as ``_placements``), or with ``below`` the first ``n`` of up to
    LOW_DRAWS * n whose target the claw felt below ``below`` m; ValueError if too few are."""
    if below is None:
        return _placements(names, n, seed, stream)
    drawn, low = _placements(names, LOW_DRAWS * n, seed, stream), []
    for start in range(0, len(drawn), n):  # n at a time, until n are low
        chunk = drawn[start:start + n]
        low += [p for p, top in zip(chunk, ex.map(_felt_top, chunk), strict=True)
                if top is not None and top < below]
        if len(low) >= n:
            return low[:n]
    raise ValueError(f"only {len(low)} of {len(drawn)} placements felt below {below} m: "
                     "fewer --trials or --confirm, or a higher --felt-below")


def perturb(grasp, rng: np.random.Generator, mode: Mode):
    """``grasp`` with Gaussian noise of REFINE_SCALE of each range, clipped to the box."""
    values = grasp.to_json()
    return mode.make({k: np.clip(values[k] + rng.normal(0.0, REFINE_SCALE * (hi - lo)), lo, hi)
                      for k, (lo, hi) in mode.space.items()})


def tune_grasp(objects, mode: Mode | str = "clamped", candidates: int = 48, trials: int = 16,
               confirm: int = 48, seed: int = 0, rounds: int = 0, progress: bool = True,
               options: RunOptions = IN_PROCESS, felt_below: float | None = None) -> dict:
    """Random search for drawer mode ``mode``'s grasp (a Mode or its name) on the training split of
    ObjectSet ``objects`` (free, with ``felt_below``: on placements whose object the claw
    felt below that height, m, alone, and the grasp chosen is the pair of the best and the
    mode's chosen grasp above it: ByHeight): the chosen grasp, the best candidate, its
    confirmation score and every candidate's score. Placements run on ``options.workers``
    processes (Ray actors with ``options.executor="ray"``), with the same result."""
    mode = get_mode(mode)
    cfg = DrawerConfig(mode=mode)
    options.validate()
    if min(candidates, trials, confirm) < 1:
        raise ValueError("candidates, trials and confirm must be >= 1")
    if felt_below is not None and (mode.clamped or not felt_below > 0):
        raise ValueError("felt_below is a height > 0 m, and the free mode's (the clamped "
                         "grasp runs from the dock)")
    pool = objects.split("train")
    rng = np.random.default_rng([seed, 1])
    grasps = [mode.sample(rng) for _ in range(candidates)]
    total = (candidates + rounds * (candidates // 2)) * trials + min(TOP, candidates) * confirm
    with progress_bar(total, f"tune-grasp ({mode})", "grasp", enabled=progress) as bar, \
            _workers(options, pool, cfg) as ex:
        search, fresh = (_felt_below(ex, pool.names, n, seed, stream, felt_below)
                         for n, stream in ((trials, 0), (confirm, 1)))
        first = _scores(ex, bar, grasps, search)
        for _ in range(rounds):
            parents = [grasps[i] for i in np.argsort(first)[::-1][:PARENTS]]
            children = [perturb(parents[k % PARENTS], rng, mode) for k in range(candidates // 2)]
            grasps += children
            first += _scores(ex, bar, children, search)
        top = list(np.argsort(first)[::-1][:TOP])
        second = _scores(ex, bar, [grasps[i] for i in top], fresh)
    best = top[int(np.argmax(second))]
    chosen = (grasps[best] if felt_below is None  # else the pair, the mode's grasp above
              else ByHeight(grasps[best], tuned_grasp(mode), felt_below))
    # "kind": the older name of "mode", still written for readers of older grasp files
    return {"kind": mode.name, "mode": mode.name, "object_set": objects.name, "split": "train",
            "seed": seed, "objects": list(pool.names),
            "space": {k: list(v) for k, v in mode.space.items()},
            "trials": trials, "confirm": confirm, "rounds": rounds, "felt_below": felt_below,
            "grasp": chosen.to_json(), "best": grasps[best].to_json(),
            "confirm_success": float(max(second)),
            "candidates": [{"grasp": g.to_json(), "success": float(s),
                            "confirm_success": (float(second[top.index(i)]) if i in top
                                                else None)}
                           for i, (g, s) in enumerate(zip(grasps, first, strict=True))]}


def score_grasp(objects, grasp, mode: Mode | str, trials: int = 96, seed: int = 0,
                progress: bool = True, attempts: int | None = None,
                options: RunOptions = IN_PROCESS, touch_grasp: bool = False) -> dict:
    """How often ``grasp`` (of drawer mode ``mode``) retrieves the target from tuning drawers of
    every object of ObjectSet ``objects`` (e.g. a validation pool), at the first attempt
    and within ``attempts`` (default: the mode's), by touch with ``touch_grasp`` (the free
    mode's closed loop), on ``options.workers`` processes (Ray actors with
    ``options.executor="ray"``)."""
    mode = get_mode(mode)
    cfg = DrawerConfig(mode=mode)
    options.validate()
    if trials < 1 or (attempts is not None and attempts < 1):
        raise ValueError("trials and attempts must be >= 1")
    placements = _placements(objects.names, trials, seed, 2)
    attempts = {"first": 1, "within": attempts or policy_for(mode).attempts}
    with progress_bar(2 * trials, f"grasp-score ({mode})", "drawer", enabled=progress) as bar, \
            _workers(options, objects, cfg) as ex:
        out = {name: _scores(ex, bar, [grasp], placements, n, touch_grasp)[0]
               for name, n in attempts.items()}
    return {"kind": mode.name, "object_set": objects.name, "objects": list(objects.names),
            "trials": trials, "seed": seed, "attempts": attempts["within"],
            "touch_grasp": touch_grasp,
            "grasp": grasp.to_json(), "success_first_attempt": out["first"],
            "success_within_attempts": out["within"]}


def complement(flags: np.ndarray, first: int, size: int) -> list[int]:
    """``size`` columns of ``flags`` ((placements, candidates) bool), ``first`` first, each next
    the one that succeeds on the most placements that none before it did (ties: on the most
    placements; then the lowest index): their indices."""
    chosen, covered = [first], flags[:, first].copy()
    total = flags.sum(axis=0)
    while len(chosen) < min(size, flags.shape[1]):
        gain = flags[~covered].sum(axis=0) * (flags.shape[0] + 1) + total
        gain[chosen] = -1
        chosen.append(int(np.argmax(gain)))
        covered |= flags[:, chosen[-1]]
    return chosen


def tune_portfolio(objects, size: int = 5, candidates: int = 384, trials: int = 96,
                   confirm: int = 96, seed: int = 0, first=None, progress: bool = True,
                   options: RunOptions = IN_PROCESS) -> dict:
    """A free portfolio of ``size`` grasps on the training split of ObjectSet ``objects``:
    ``first`` (default: the free mode's chosen grasp), then, one by one, the grasp of
    ``candidates`` uniform draws that lifts the most of ``trials`` placements the grasps before
    it miss (``complement``); then the portfolio and ``first`` alone, each within ``size``
    attempts, on ``confirm`` fresh placements. The portfolio, its coverage and both scores."""
    mode = get_mode("free")
    cfg = DrawerConfig(mode=mode)
    options.validate()
    if min(size, candidates, trials, confirm) < 1:
        raise ValueError("size, candidates, trials and confirm must be >= 1")
    pool = objects.split("train")
    first = first or tuned_grasp(mode)
    rng = np.random.default_rng([seed, 2])
    grasps = [first] + [mode.sample(rng) for _ in range(candidates)]
    search, fresh = (_placements(pool.names, n, seed, stream)
                     for n, stream in zip((trials, confirm), PORTFOLIO_STREAMS, strict=True))
    total = len(grasps) * trials + 2 * confirm
    with progress_bar(total, "tune-grasp (free portfolio)", "grasp", enabled=progress) as bar, \
            _workers(options, pool, cfg) as ex:
        flags = _flags(ex, bar, grasps, search)
        chosen = complement(flags, 0, size)
        portfolio = Portfolio(tuple(grasps[i] for i in chosen))
        alone, together = _scores(ex, bar, [first, portfolio], fresh, attempts=size)
    covered = np.maximum.accumulate(flags[:, chosen], axis=1).mean(axis=0)
    return {"kind": mode.name, "mode": mode.name, "object_set": objects.name, "split": "train",
            "seed": seed, "objects": list(pool.names), "space": {k: list(v) for k, v in
                                                                  mode.space.items()},
            "candidates": candidates, "trials": trials, "confirm": confirm, "size": size,
            "grasp": portfolio.to_json(),
            "coverage": [float(c) for c in covered],
            "confirm_success": together, "confirm_first_alone": alone}
