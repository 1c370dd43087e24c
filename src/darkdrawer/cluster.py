"""Ray, the optional cluster executor: one connection, tasks with retries, an ordered actor map.

``pip install "darkdrawer[ray]"`` brings Ray; without it, asking for ``executor="ray"`` fails
with one line saying so. Work sent here is pure functions of their arguments (every episode and
trial is seeded by its own coordinates), so a Ray run gives the same results as a local one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

EXECUTORS = ("local", "ray")  # local: this machine's processes and threads (the default)
INSTALL = 'pip install "darkdrawer[ray]"'
TASK_RETRIES = 3  # re-runs of a task whose worker process died (a node lost, kill -9, OOM)


class ExecutorError(RuntimeError):
    """An executor that cannot run here: Ray missing, or a cluster that cannot be reached."""


def check_executor(executor: str) -> None:
    """Raise ValueError unless ``executor`` is one of EXECUTORS."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")


def require_ray():
    """The ray module, or ExecutorError with the line that installs it."""
    try:
        import ray  # noqa: PLC0415 - optional dependency
    except ImportError:
        raise ExecutorError(f"the ray executor needs Ray: {INSTALL}") from None
    return ray


def connect(address: str | None = None, num_cpus: int | None = None):
    """Ray, connected to the cluster at ``address`` ("auto", "HOST:PORT", "ray://HOST:PORT"),
    or to a local Ray started here with ``num_cpus`` when None; an open connection is reused."""
    ray = require_ray()
    if not ray.is_initialized():
        try:
            ray.init(address=address, num_cpus=None if address else num_cpus,
                     logging_level="warning", log_to_driver=True)
        except ConnectionError as err:
            raise ExecutorError(f"no Ray cluster at {address!r}: {err}") from err
    return ray


def cpus(address: str | None = None) -> int:
    """CPUs of the connected cluster (the default number of Ray workers)."""
    return max(1, int(connect(address).cluster_resources().get("CPU", 1)))


def _reraise(ray, err) -> None:
    """A task's own exception as its type (a StoreError stays a StoreError)."""
    if isinstance(err, ray.exceptions.RayTaskError):
        raise err.as_instanceof_cause() from None
    raise err


def run_tasks(fn: Callable[[Any], Any], items: Iterable, *, window: int,
              address: str | None = None) -> Iterator:
    """``fn(item)`` for every item as Ray tasks, at most ``window`` in flight; results as they
    finish (not in order). A task whose worker dies is run again (TASK_RETRIES times)."""
    ray = connect(address)
    task = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(fn)
    items, pending = iter(items), []
    try:
        while True:
            for item in items:
                pending.append(task.remote(item))
                if len(pending) >= window:
                    break
            if not pending:
                return
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                yield ray.get(ready[0])
            except ray.exceptions.RayError as err:
                _reraise(ray, err)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


class _Actor:
    """One Ray worker of a RayPool: its initializer ran once, then it maps items."""

    def __init__(self, initializer: Callable | None, initargs: tuple):
        if initializer is not None:
            initializer(*initargs)

    def call(self, fn: Callable, item: Any) -> Any:
        return fn(item)


class RayPool:
    """``workers`` Ray actors (one CPU each; all the cluster's CPUs by default and at most),
    each running ``initializer(*initargs)`` once; ``map`` keeps the order, as
    processes.pool's does."""

    def __init__(self, workers: int | None = None, initializer: Callable | None = None,
                 initargs: tuple = (), address: str | None = None):
        self.ray = connect(address)
        total = cpus(address)
        workers = min(workers or total, total)  # more actors than CPUs would wait for ever
        actor = self.ray.remote(num_cpus=1, max_restarts=TASK_RETRIES,
                                max_task_retries=TASK_RETRIES)(_Actor)
        # held as long as the pool: a restarted actor (its worker died) reads initargs again
        self.initargs = self.ray.put(initargs)
        self.actors = [actor.remote(initializer, self.initargs) for _ in range(workers)]

    def map(self, fn: Callable, items: Iterable, chunksize: int = 1) -> Iterator:
        """``fn`` over ``items`` on the actors, in order."""
        from ray.util import ActorPool  # noqa: PLC0415 - optional dependency

        results = ActorPool(self.actors).map(lambda a, item: a.call.remote(fn, item), list(items))
        try:
            yield from results
        except self.ray.exceptions.RayError as err:
            _reraise(self.ray, err)

    def shutdown(self) -> None:
        """Stop the actors."""
        for a in self.actors:
            self.ray.kill(a)
        self.actors = []

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()
