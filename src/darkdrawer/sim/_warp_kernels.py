"""Warp kernels of the warp backend (imported only where warp is installed)."""

import warp as wp


@wp.kernel
def set_ctrl(controls: wp.array2d(dtype=float), step: int, ctrl: wp.array2d(dtype=float)):
    """Every world's controls to row ``step`` of ``controls`` (T, nu)."""
    world, i = wp.tid()
    ctrl[world, i] = controls[step, i]


@wp.kernel
def record(sensordata: wp.array2d(dtype=float), step: int, out: wp.array3d(dtype=float)):
    """Every world's sensor readings into ``out`` (nworld, T, nsensordata) at ``step``."""
    world, i = wp.tid()
    out[world, step, i] = sensordata[world, i]


@wp.kernel
def gather_overflow(overflow: wp.array(dtype=int), seen: wp.array(dtype=int)):
    """OR each world's overflow bits of this step into ``seen``."""
    world = wp.tid()
    seen[world] = seen[world] | overflow[world]
