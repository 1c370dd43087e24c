"""Running a store's units: here (``local``) or as Ray tasks (``ray``), with the same bytes.

``local``: mujoco.rollout's threads (or processes, for the free drawer's scene; Warp's batches
for the warp backend) simulate while a writer thread renders and writes. ``ray``: one task per
unit on a Ray cluster, each writing its own chunks; the driver marks them done.
"""

from __future__ import annotations

import numpy as np
import zarr

from darkdrawer import cluster, processes
from darkdrawer.dataset import location, stages
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.location import StoreError
from darkdrawer.dataset.simulators import (
    PerObject,
    WarpGroups,
    simulate_unit,
    start_unit,
    unit_objects,
    unit_span,
)
from darkdrawer.dataset.writer import Opened, Writer, mark_done, write_unit
from darkdrawer.drawer.mode import scene_mode
from darkdrawer.objects import ObjectSet
from darkdrawer.sim.render import Imagers


def run_local(root: zarr.Group, cfg: GenerateConfig, objects: ObjectSet, units: np.ndarray,
              nthread: int, bar, device: str) -> dict[int, np.ndarray]:
    """Simulate ``units`` here (mujoco.rollout's threads, or processes for the free scene),
    each unit's physics starting before the last one's is checked, while a writer thread
    renders and writes them; return each unit's episode-averaged touch
    (k, 19) N."""
    n = len(objects.objects) * cfg.episodes_per_object
    by_index = dict(enumerate(objects.objects))
    pool = None if scene_mode(cfg.scene).clamped else processes.pool(nthread)
    simulator = (WarpGroups(cfg, units, n, by_index, device) if cfg.backend == "warp"
                 else PerObject(cfg, by_index, nthread, pool))
    writer = Writer(root, bar)
    writer.start()

    def hand_over(unit: int, running) -> None:
        writer.put((unit, unit_span(unit, cfg, n), running()))

    try:
        previous = None  # the unit whose physics runs while the next one starts
        for unit in map(int, units):
            running = start_unit(unit, cfg, n, by_index, simulator)
            if previous is not None:
                hand_over(*previous)
            previous = unit, running
        if previous is not None:
            hand_over(*previous)
    finally:
        with stages.stage("drain"):
            writer.queue.put(None)
            writer.join()
        if isinstance(simulator, PerObject):
            simulator.close()
        if pool is not None:
            pool.shutdown()
    if writer.error is not None:
        raise writer.error
    return writer.means


def _ray_unit(task: tuple) -> tuple[int, int, np.ndarray, np.ndarray]:
    """One unit on a Ray worker: simulate (one thread), render, write its chunks; return
    (unit, episodes, checksums, episode-averaged touch) for the driver to mark done."""
    cfg, store, unit, n, objects = task
    opened = Opened(zarr.open_group(store, mode="r+"))
    imagers = Imagers()
    simulator = PerObject(cfg, objects, 1, processes.InProcess())
    try:
        blocks = simulate_unit(unit, cfg, n, objects, simulator)
        span = unit_span(unit, cfg, n)
        return unit, span[1] - span[0], *write_unit(opened, unit, blocks, imagers)
    finally:
        simulator.close()
        imagers.close()


def run_ray(root: zarr.Group, where, cfg: GenerateConfig, objects: ObjectSet,
            units: np.ndarray, bar, address: str | None,
            workers: int | None) -> dict[int, np.ndarray]:
    """Run ``units`` as Ray tasks that write their own chunks; the driver marks them done;
    return each unit's episode-averaged touch (k, 19) N."""
    if str(where).startswith("memory://"):
        raise StoreError("a memory:// store lives in one process; the ray executor's workers "
                         "need a store they can reach (a shared folder or object storage)")
    cluster.connect(address, num_cpus=workers)  # a local Ray of ``workers`` CPUs, if started
    n = len(objects.objects) * cfg.episodes_per_object
    store = location.zarr_path(where)
    tasks = ((cfg, store, int(u), n, {i: objects.objects[i] for i in unit_objects(int(u), cfg, n)})
             for u in units)
    window = 2 * cluster.cpus(address)
    opened, means = Opened(root), {}
    for unit, count, sums, mean in cluster.run_tasks(_ray_unit, tasks, window=window,
                                                     address=address):
        mark_done(opened, unit, sums)
        means[unit] = mean
        bar.update(count)
    return means
