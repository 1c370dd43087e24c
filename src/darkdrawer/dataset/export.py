"""A dataset store in another format: LeRobot's (darkdrawer.lerobot), one episode per stored
episode."""

from __future__ import annotations

from pathlib import Path

from darkdrawer import lerobot
from darkdrawer.dataset.store import load_episodes
from darkdrawer.drawer.mode import CLAMPED
from darkdrawer.progress import progress as progress_bar
from darkdrawer.sim import routine


def export_store(path, out, *, overwrite: bool = False, verify: bool = True,
                 progress: bool = True) -> Path:
    """A dataset store's episodes as a LeRobot dataset in ``out``, one LeRobot episode per
    stored episode, at the control rate: the folder (checked first: lerobot.check_output)."""
    lerobot.check_output(out, overwrite)
    data = load_episodes(path, verify=verify)
    steps = int(data.touch.shape[1])
    fixed = data.scene == CLAMPED.data_scene  # one routine for every episode: its actions
    controls = routine.controls(steps, routine.named(data.routine)) if fixed else None
    writer = lerobot.LeRobotWriter(out, lerobot.FPS, lerobot.exploration_features(
        data.sensor_names, lerobot.ACTION_NAMES if fixed else None, data.image.shape[1]),
        overwrite=overwrite)
    with progress_bar(len(data), "export", "episode", enabled=progress) as bar:
        for i in range(len(data)):
            obj = int(data.object[i])
            frames = lerobot.exploration_frames(data.touch[i], data.image[i], obj, controls)
            writer.add_episode(frames, lerobot.EXPLORE_TASK, {
                                   "object": data.object_names[obj],
                                   "split": data.object_splits[obj],
                                   "pose": None if data.pose is None else data.pose[i],
                                   "seed": None if data.seed is None else int(data.seed[i])})
            bar.update(1)
    return writer.close({"source": str(path), "kind": "exploration", "scene": data.scene,
                         "object_names": list(data.object_names),
                         "object_splits": list(data.object_splits),
                         "object_set_hash": data.object_set_hash, "hand_hash": data.hand_hash})
