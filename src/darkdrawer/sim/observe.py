"""What a hand's env observes and how it acts: spaces and live views of an episode's MjData.

Both envs (darkdrawer.envs, drawer/env.py) act by the 16 actuator targets and observe the 19
touch forces (N) and ``qpos``: the hand's 22 joint angles then its 3 slides (m, relative to
home), clipped to the joint ranges padded by QPOS_MARGIN, float32, in new arrays each step.
An action outside the ctrlrange needs no clipping for the physics: every hand actuator is
ctrllimited (sim/hand.py), so MuJoCo clamps its target; code that reads ``data.ctrl`` back
clips what it reads (the drawer's clamp rule).
"""

from __future__ import annotations

import mujoco
import numpy as np
from gymnasium import spaces

from darkdrawer.sim import hand

QPOS_MARGIN = 0.3  # rad or m beyond a joint's range that a qpos observation may reach
SLIDE_OBS = slice(len(hand.JOINT_NAMES), len(hand.JOINT_NAMES) + len(hand.SLIDES))  # in qpos


def qpos_space(slide_range) -> spaces.Box:
    """Box of the hand's 22 joint angles (rad) then its 3 slides (m)."""
    ranges = [hand.JOINT_RANGES[j] for j in hand.JOINT_NAMES] + [slide_range[s] for s, _ in
                                                                hand.SLIDES]
    r = np.array(ranges, np.float64)
    return spaces.Box((r[:, 0] - QPOS_MARGIN).astype(np.float32),
                      (r[:, 1] + QPOS_MARGIN).astype(np.float32), dtype=np.float32)


def action_space(model: mujoco.MjModel) -> spaces.Box:
    """Box of the 16 actuator targets, the actuators' ctrlrange."""
    r = model.actuator_ctrlrange
    return spaces.Box(r[:, 0].astype(np.float32), r[:, 1].astype(np.float32), dtype=np.float32)


def touch_space() -> spaces.Box:
    """Box of the 19 touch forces (N)."""
    return spaces.Box(0.0, np.inf, (len(hand.TOUCH_SENSORS),), np.float32)


def hand_qpos_index(model: mujoco.MjModel) -> np.ndarray:
    """Indices (25,) into ``qpos`` of the hand's 22 joints, then its 3 slides."""
    return np.array([model.joint(j).qposadr[0] for j in hand.JOINT_NAMES
                     + tuple(s for s, _ in hand.SLIDES)])


class HandIO:
    """An episode's actions in and observations out, through live views of its MjData."""

    def __init__(self, data: mujoco.MjData, index: np.ndarray, qbounds: tuple):
        self.ctrl, self.qpos, self.touch = data.ctrl, data.qpos, data.sensordata
        self.bad = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # its .number: live too
        self.index, (self.qlow, self.qhigh) = index, qbounds

    def act(self, action) -> None:
        """``data.ctrl`` (16,) set to ``action`` (16,) as given: every hand actuator is
        ctrllimited, so MuJoCo clamps each target to its ctrlrange."""
        self.ctrl[:] = action

    def unstable(self) -> bool:
        """scene.unstable(data): MuJoCo has reset the data for a bad acceleration."""
        return self.bad.number > 0

    def hand(self) -> tuple[np.ndarray, np.ndarray]:
        """Touch (19,) N and qpos ``index`` (25,) clipped to the qpos bounds, float32, in new
        arrays: what a step returns is the caller's to keep."""
        qpos = self.qpos.take(self.index).astype(np.float32)
        return self.touch.astype(np.float32), qpos.clip(self.qlow, self.qhigh, out=qpos)
