"""Building blocks every method's networks share: layer stacks, device lookup, safe statistics.

A network of a method keeps its normalisation statistics as buffers (so a saved one takes raw
inputs: pixels 0-255, touch in newtons); these helpers are what such networks have in common.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from darkdrawer.sim.hand import TOUCH_SENSORS

N_TOUCH = len(TOUCH_SENSORS)  # touch sensors of the hand (19)
STD_FLOOR = 1e-6  # N or pixel value; a std below this (a constant channel) is replaced by 1


def module_device(module: nn.Module) -> torch.device:
    """Where a network's weights are."""
    return next(module.parameters()).device


def relu_layers(widths: list[int]) -> list[nn.Module]:
    """Linear + ReLU for each consecutive pair of ``widths``: [Linear, ReLU, Linear, ReLU, ...]."""
    layers: list[nn.Module] = []
    for a, b in zip(widths[:-1], widths[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return layers


def safe_std(std: np.ndarray) -> np.ndarray:
    """Per-channel std with constant channels (std below STD_FLOOR) replaced by 1: same shape."""
    return np.where(std > STD_FLOOR, std, 1.0)
