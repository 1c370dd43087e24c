"""A video of two explorations of one object side by side: the routine and a learned policy,
in the same drop (the same seed: the same pose and offset)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from darkdrawer.exploration import rollouts
from darkdrawer.sim import render, routine


def film(run: str | Path, path: str | Path, obj: str = "teapot", object_set: str = "default",
         seed: int = 0, routine_steps: int = routine.DEFAULT_STEPS) -> Path:
    """The routine (``routine_steps`` control steps, left) and the learned run's policy (its
    training budget, right) exploring ``obj``: the video written (MP4, or GIF without ffmpeg)."""
    from darkdrawer.envs import ExploreEnv  # noqa: PLC0415
    learned = rollouts.make_policy(rollouts.PolicySpec("learned", str(run)), 0)
    scene, budget = learned.cfg.scene, learned.cfg.budget
    sides = []
    for policy, steps in ((rollouts.Routine(routine_steps), routine_steps), (learned, budget)):
        env = ExploreEnv(object_set, scene=scene, actions="primitives", steps=steps,
                         render_mode="rgb_array", primitive_steps=learned.cfg.primitive_steps)
        frames: list[np.ndarray] = []
        rollouts.run_episode(env, policy, steps, seed, obj, frames)
        sides.append(frames)
        env.close()
    n = max(map(len, sides))
    sides = [s + [s[-1]] * (n - len(s)) for s in sides]  # the shorter one holds its last frame
    return render.write_video([np.concatenate(pair, axis=1) for pair in zip(*sides, strict=True)],
                              Path(path))
