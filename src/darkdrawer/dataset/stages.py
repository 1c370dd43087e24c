"""Where generation's time goes: seconds per stage, summed only inside ``recording()``.

Off (the default) a stage costs one check of a global; on, two perf_counter calls. Stages run in
three threads beside each other (the physics in the rollout thread, ``prepare`` and ``checks``
of the next and last batches in the main thread, rendering and writing in the writer's), so
their sum may exceed the wall time, and the wall time less ``simulate`` is the physics' idle
time; ``wait`` and ``drain`` are the main thread's waiting for the writer to take a unit, and
the writer finishing after the last unit's physics.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager

STAGES = ("prepare", "simulate", "checks", "render", "encode_write", "bookkeeping", "wait", "drain")

_seconds: dict[str, float] | None = None
_lock = threading.Lock()


@contextmanager
def recording():
    """Record the stages of the generation inside the block into the dict yielded: s each."""
    global _seconds  # noqa: PLW0603 - one switch, read by every stage
    seconds = dict.fromkeys(STAGES, 0.0)
    _seconds = seconds
    try:
        yield seconds
    finally:
        _seconds = None


@contextmanager
def stage(name: str):
    """Add the block's wall time to stage ``name`` while recording; nothing otherwise."""
    seconds = _seconds
    if seconds is None:
        yield
        return
    start = time.perf_counter()
    try:
        yield
    finally:
        elapsed = time.perf_counter() - start
        with _lock:
            seconds[name] += elapsed
