"""The drawer's trials as demonstrations: each trial an episode of a LeRobot dataset.

``Recorded`` wraps an env's ``step`` and keeps every transition; ``Recording`` is the runner's
callback (runner.retrieve's ``record``) that writes each trial's transitions, its query image
and its decision as one episode. The schema of a drawer episode (its features, task and
decision keys) lives here; the LeRobot format itself in darkdrawer.lerobot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from darkdrawer import lerobot
from darkdrawer.sim import hand
from darkdrawer.sim.render import IMAGE_SIZE

TASK = "find the object shown in the query image by touch and lift it out of the drawer"
DECISION_KEYS = ("objects", "compartments", "target", "chosen", "success", "end", "cause")
SUMMARY_KEYS = ("object_set", "split", "p", "mode", "trials", "seed", "overall_success",
                "identifier")  # the run's, kept in the dataset's meta/darkdrawer.json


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


def features(image_size: int = IMAGE_SIZE) -> dict[str, lerobot.Feature]:
    """The features of a drawer demonstration: the query image, the 19 touch forces (N), the
    hand's 25 joint and slide positions (rad, m), the 16 actuator targets (float64, as the
    agent applied them, so that a recording replays bit for bit), and after the step its
    reward, whether the episode ended, and whether it ended in success."""
    return {"observation.images.query": lerobot.Feature("image", (image_size, image_size, 3)),
            "observation.touch": lerobot.named("float32", hand.TOUCH_SENSORS),
            "observation.state": lerobot.named("float32", lerobot.QPOS_NAMES),
            "action": lerobot.named("float64", lerobot.ACTION_NAMES),
            "next.reward": lerobot.Feature("float32", (1,)),
            "next.done": lerobot.Feature("bool", (1,)),
            "next.success": lerobot.Feature("bool", (1,))}


def transitions_to_frames(transitions: list[tuple], query: np.ndarray,
                          success: bool) -> dict[str, np.ndarray]:
    """An episode's recorded transitions (touch, qpos, action, reward, terminated, truncated;
    Recorded) as the features' frames; ``query`` (H, W) uint8. The last frame ends the
    episode (the env's end, or the agent's stop) with its ``success``."""
    touch, qpos, action, reward, terminated, truncated = zip(*transitions, strict=True)
    done = np.logical_or(terminated, truncated)
    done[-1] = True
    ended = np.zeros(len(done), bool)
    ended[-1] = success
    return {"observation.images.query": np.asarray(query, np.uint8),
            "observation.touch": np.stack(touch), "observation.state": np.stack(qpos),
            "action": np.stack(action), "next.reward": np.array(reward, np.float32),
            "next.done": done, "next.success": ended}


class Recording:
    """The runner's callback that records each trial into the new LeRobot dataset ``root``
    (replacing one there only with ``overwrite``; checked first: lerobot.check_output)."""

    def __init__(self, root, overwrite: bool = False):
        lerobot.check_output(root, overwrite)
        self.writer = lerobot.LeRobotWriter(root, lerobot.FPS, features(), overwrite=overwrite)

    def __call__(self, decision: dict, transitions: list, query: np.ndarray) -> None:
        """One trial's decision, its transitions and its query image (H, W) uint8."""
        self.writer.add_episode(transitions_to_frames(transitions, query,
                                                      bool(decision["success"])),
                                TASK, {k: decision[k] for k in DECISION_KEYS})

    def close(self, result: dict) -> Path:
        """Finish the dataset with the run's ``result`` summarised: its folder."""
        return self.writer.close({"kind": "drawer", **{k: result[k] for k in SUMMARY_KEYS}})
