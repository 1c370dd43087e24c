"""A dataset store in another format: LeRobot's (darkdrawer.lerobot), one episode per stored
episode."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from darkdrawer import lerobot
from darkdrawer.dataset.store import load_episodes
from darkdrawer.drawer.mode import CLAMPED
from darkdrawer.progress import progress as progress_bar
from darkdrawer.sim import routine

TASK = "explore the object by touch"


def export_store(path, out, *, overwrite: bool = False, verify: bool = True,
                 progress: bool = True) -> Path:
    """A dataset store's episodes as a LeRobot dataset in ``out``, one LeRobot episode per
    stored episode, at the control rate: the folder (checked first: lerobot.check_output)."""
    lerobot.check_output(out, overwrite)
    data = load_episodes(path, verify=verify)
    steps = int(data.touch.shape[1])
    fixed = data.scene == CLAMPED.data_scene  # one routine for every episode: its actions
    controls = routine.controls(steps, routine.named(data.routine)) if fixed else None
    writer = lerobot.LeRobotWriter(out, lerobot.FPS, exploration_features(
        data.sensor_names, lerobot.ACTION_NAMES if fixed else None, data.image.shape[1]),
        overwrite=overwrite)
    with progress_bar(len(data), "export", "episode", enabled=progress) as bar:
        for i in range(len(data)):
            obj = int(data.object[i])
            frames = exploration_frames(data.touch[i], data.image[i], obj, controls)
            writer.add_episode(frames, TASK, {
                                   "object": data.object_names[obj],
                                   "split": data.object_splits[obj],
                                   "pose": None if data.pose is None else data.pose[i],
                                   "seed": None if data.seed is None else int(data.seed[i])})
            bar.update(1)
    return writer.close({"source": str(path), "kind": "exploration", "scene": data.scene,
                         "object_names": list(data.object_names),
                         "object_splits": list(data.object_splits),
                         "object_set_hash": data.object_set_hash, "hand_hash": data.hand_hash})


def exploration_features(sensor_names: Iterable[str], action_names: Iterable[str] | None,
                         image_size: int) -> dict[str, lerobot.Feature]:
    """The features of an exploration episode: the object's image in the episode's pose, the
    19 touch forces (N), the routine's 16 actuator targets (when the scene has one routine),
    and the object's index (meta/darkdrawer.json names them)."""
    out = {"observation.images.object": lerobot.Feature("image", (image_size, image_size, 3)),
           "observation.touch": lerobot.named("float32", sensor_names),
           "object_index": lerobot.Feature("int64", (1,))}
    if action_names is not None:
        out["action"] = lerobot.named("float64", action_names)
    return out


def exploration_frames(touch: np.ndarray, image: np.ndarray, obj: int,
                       controls: np.ndarray | None) -> dict[str, np.ndarray]:
    """One stored episode, touch (T, 19) N and image (H, W) uint8 of object ``obj``, as
    exploration_features' frames (``controls`` (T, 16): the routine's targets, or None)."""
    frames = {"observation.images.object": image, "observation.touch": touch,
              "object_index": np.full(len(touch), obj)}
    if controls is not None:
        frames["action"] = controls
    return frames
