"""Worker processes for Python-stepped simulation: spawned (never forked: torch and EGL
contexts do not survive a fork), or this process alone for one worker."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor


class InProcess:
    """A pool of one: ``initializer(*initargs)`` once, then ``map`` in this process."""

    def __init__(self, initializer: Callable | None = None, initargs: tuple = ()):
        if initializer is not None:
            initializer(*initargs)

    def map(self, fn: Callable, items: Iterable, chunksize: int = 1) -> Iterator:
        """``fn`` over ``items``, in order."""
        return map(fn, items)

    def shutdown(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> InProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()


def pool(workers: int, initializer: Callable | None = None,
         initargs: tuple = ()) -> Executor | InProcess:
    """``workers`` spawned processes (each running ``initializer(*initargs)`` first), or this
    process alone when ``workers`` < 2; ``map`` keeps the order either way."""
    if workers < 2:
        return InProcess(initializer, initargs)
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=initializer, initargs=initargs)
