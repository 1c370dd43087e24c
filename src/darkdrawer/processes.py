"""Worker processes for Python-stepped simulation: forked from a fork server (never from this
process: torch and EGL contexts do not survive a fork) that has imported the heavy modules
once, so that every pool after the first starts without importing them again; this process
alone for one worker, or Ray actors on a cluster (darkdrawer.cluster)."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor

from darkdrawer import cluster


def cores() -> int:
    """Every core this process may use: the default count of workers and physics threads."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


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


# what the fork server imports before it forks a worker: no thread pool, GL context or model yet
PRELOAD = ("darkdrawer", "torch", "mujoco", "darkdrawer.drawer")


def _fork_server() -> multiprocessing.context.BaseContext:
    """The forkserver context, its server preloading PRELOAD (when this process starts it);
    spawn where the platform has no fork server."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    return context


def pool(workers: int | None, initializer: Callable | None = None, initargs: tuple = (),
         executor: str = "local", address: str | None = None):
    """``workers`` processes of the fork server (each running ``initializer(*initargs)``
    first), this process alone when ``workers`` < 2, or with ``executor="ray"`` that many Ray
    actors (all the cluster's CPUs when None) at ``address``; ``map`` keeps the order in every
    case."""
    cluster.check_executor(executor)
    if executor == "ray":
        return cluster.RayPool(workers, initializer, initargs, address)
    if workers is None or workers < 2:
        return InProcess(initializer, initargs)
    return ProcessPoolExecutor(workers, mp_context=_fork_server(),
                               initializer=initializer, initargs=initargs)
