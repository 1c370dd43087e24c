"""Explorations by a policy over primitives: the routine, random primitives, or a learned
policy; many episodes at once, in worker processes, the same arrays whatever their number.

A policy picks each next primitive from the tokens felt so far (evidence.token); an episode
ends when the next primitive would exceed its budget of control steps. Each episode's seed is
derived from (seed, object, episode) alone, so episodes are independent of one another, of
their order and of the number of workers.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from darkdrawer import processes
from darkdrawer.exploration import evidence
from darkdrawer.progress import progress
from darkdrawer.sim import primitives

POLICIES = ("routine", "random", "learned")


@dataclass(frozen=True)
class PolicySpec:
    """Which policy explores: its kind (POLICIES), for "learned" its run folder, for "random"
    its primitives' control steps."""

    kind: str
    run: str | None = None
    primitive_steps: int = primitives.PRIMITIVE_STEPS

    def __post_init__(self):
        if self.kind not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {self.kind!r}")
        if (self.kind == "learned") != (self.run is not None):
            raise ValueError("a learned policy names its run folder (and only it does)")

    def name(self) -> str:
        """How tables and files name it."""
        if self.run is not None:
            return f"learned:{Path(self.run).name}"
        if self.kind == "random" and self.primitive_steps != primitives.PRIMITIVE_STEPS:
            return f"random:{self.primitive_steps}"
        return self.kind


class Routine:
    """The paper's routine compressed into the budget (primitives.routine_primitives)."""

    def __init__(self, budget: int):
        self.plan = primitives.routine_primitives(budget)

    def reset(self, seed: int) -> None:
        """Start an episode (the routine is the same in each)."""

    def act(self, tokens: list[np.ndarray], steps_left: int) -> primitives.Primitive | None:
        """The routine's next phase, or None at its end."""
        return self.plan[len(tokens)] if len(tokens) < len(self.plan) else None


class RandomPrimitives:
    """Grid primitives of ``steps`` control steps drawn uniformly, seeded per episode."""

    def __init__(self, steps: int = primitives.PRIMITIVE_STEPS):
        self.steps = steps

    def reset(self, seed: int) -> None:
        """Start an episode drawing from ``seed``."""
        self.rng = np.random.default_rng(seed)

    def act(self, tokens: list[np.ndarray], steps_left: int) -> primitives.Primitive | None:
        """A uniform grid primitive, or None when none fits ``steps_left``."""
        if steps_left < self.steps:
            return None
        return primitives.from_grid([self.rng.integers(n) for n in primitives.GRID_SHAPE],
                                    self.steps)


def make_policy(spec: PolicySpec, budget: int):
    """The policy ``spec`` names, for episodes of ``budget`` control steps."""
    if spec.kind == "routine":
        return Routine(budget)
    if spec.kind == "random":
        return RandomPrimitives(spec.primitive_steps)
    from darkdrawer.exploration.learned import LearnedPolicy  # noqa: PLC0415 - SB3
    return LearnedPolicy(spec.run)


def episode_seed(seed: int, obj: str, episode: int) -> int:
    """The seed of ``obj``'s episode ``episode``: a function of the three alone."""
    return zlib.crc32(f"{seed}:{obj}:{episode}".encode())


def run_episode(env, policy, budget: int, seed: int, obj: str,
                frames: list | None = None) -> list[np.ndarray]:
    """One episode of ``policy`` in ``env`` (ExploreEnv, primitives) on ``obj``: its tokens;
    with ``frames``, the env's rendered frames appended to it (the first, then the video's
    rate)."""
    env.reset(seed=seed, options={"object": obj})
    policy.reset(seed)
    if frames is not None:
        frames.append(env.render())
    tokens: list[np.ndarray] = []
    used = 0
    while (p := policy.act(tokens, budget - used)) is not None and used + p.steps <= budget:
        tokens.append(evidence.token(p, env.unwrapped.run(p, frames)))
        used += p.steps
    return tokens


@dataclass(frozen=True)
class Explorations:
    """Episodes' tokens (E, N, TOKEN_DIM) float32 padded with zeros, their lengths (E,), the
    objects' labels (E,) in the split and names, and how they were explored."""

    tokens: np.ndarray
    lengths: np.ndarray
    labels: np.ndarray
    names: tuple[str, ...]
    meta: dict

    def save(self, path: Path) -> None:
        """Write them as one .npz (open arrays, the meta as JSON)."""
        import json  # noqa: PLC0415
        np.savez_compressed(path, tokens=self.tokens, lengths=self.lengths, labels=self.labels,
                            names=np.array(self.names), meta=json.dumps(self.meta))

    @classmethod
    def load(cls, path: Path) -> Explorations:
        """Those ``save`` wrote."""
        import json  # noqa: PLC0415
        with np.load(path) as z:
            return cls(z["tokens"], z["lengths"], z["labels"], tuple(z["names"].tolist()),
                       json.loads(str(z["meta"])))


_WORKER: dict = {}


def _init(scene: str, object_set: str, split: str, spec: PolicySpec | None, budget: int) -> None:
    from darkdrawer.envs import ExploreEnv  # noqa: PLC0415 - gymnasium, in the worker
    _WORKER.update(env=ExploreEnv(object_set, split, scene=scene, actions="primitives",
                                  steps=budget, image=spec is None),
                   policy=None if spec is None else make_policy(spec, budget), budget=budget)


def _task(task: tuple[str, int]) -> list[np.ndarray]:
    obj, seed = task
    return run_episode(_WORKER["env"], _WORKER["policy"], _WORKER["budget"], seed, obj)


def _image(task: tuple[str, int]) -> np.ndarray:
    obj, seed = task
    return _WORKER["env"].reset(seed=seed, options={"object": obj})[1]["image"]


def _each_episode(fn, scene: str, object_set: str, split: str, spec: PolicySpec | None,
                  budget: int, episodes: int, seed: int, workers, desc: str,
                  show_progress) -> tuple[tuple[str, ...], list]:
    """``fn`` of each (object, episode seed) of ``object_set``'s ``split``, in worker
    processes: the objects' names and the outputs, object by object, episode by episode."""
    from darkdrawer.objects import load_object_set  # noqa: PLC0415
    names = tuple(load_object_set(object_set).split(split).names)
    if not names or episodes < 1 or budget < 1:
        raise ValueError(f"explore needs objects, episodes >= 1 and a budget >= 1 step; got "
                         f"{len(names)} objects, {episodes} episodes, {budget} steps")
    tasks = [(o, episode_seed(seed, o, e)) for o in names for e in range(episodes)]
    workers = min(processes.cores(), len(tasks)) if workers is None else workers
    out = []
    with processes.pool(workers, _init, (scene, object_set, split, spec, budget)) as pool, \
            progress(len(tasks), desc, unit="episode", enabled=show_progress) as bar:
        for result in pool.map(fn, tasks, chunksize=4):
            out.append(result)
            bar.update(1)
    return names, out


def explore(scene: str, object_set: str, split: str, spec: PolicySpec, budget: int,
            episodes: int, seed: int = 0, workers: int | None = None,
            show_progress: bool = True) -> Explorations:
    """``episodes`` explorations of each object of ``object_set``'s ``split`` in ``scene``
    by ``spec``'s policy, ``budget`` control steps each."""
    names, out = _each_episode(_task, scene, object_set, split, spec, budget, episodes, seed,
                               workers, f"explore {spec.name()} ({scene}, {budget} steps)",
                               show_progress)
    n = max(1, max(len(t) for t in out))
    padded = np.zeros((len(out), n, evidence.TOKEN_DIM), np.float32)
    for i, t in enumerate(out):
        if t:
            padded[i, :len(t)] = np.stack(t)
    labels = np.repeat(np.arange(len(names)), episodes)
    meta = {"scene": scene, "object_set": object_set, "split": split, "policy": spec.name(),
            "budget": budget, "episodes": episodes, "seed": seed}
    return Explorations(padded, np.array([len(t) for t in out]), labels, names, meta)


def images(scene: str, object_set: str, split: str, episodes: int, seed: int = 0,
           workers: int | None = None, show_progress: bool = True) -> np.ndarray:
    """The image (64, 64) uint8 of the pose each episode of ``explore`` (the same scene, objects,
    episodes and seed, any policy) starts from, in its order: (E, 64, 64). Nothing is explored:
    each episode's reset alone places the object."""
    _, out = _each_episode(_image, scene, object_set, split, None, 1, episodes, seed, workers,
                           f"images ({scene})", show_progress)
    return np.stack(out)
