"""Dataset generation: parallel, resumable, deterministic, on this machine or a Ray cluster.

Episode ``i`` is object ``i // E``'s episode ``i % E``; its pose comes from a seed derived from
(seed, object, episode, attempt) alone, so the arrays do not depend on the number of workers,
the executor or interruptions. Units are chunk-aligned: whoever simulates a unit writes its
chunks and nothing else, then the driver alone records its checksums and marks it done; after
a crash, rerunning the same command redoes only unfinished units. Executors: ``local`` (this
machine: mujoco.rollout's threads, a writer thread rendering beside them) or ``ray`` (one task
per unit on a Ray cluster, each writing its own chunks). Backends: MuJoCo's C engine, or
MuJoCo Warp (sim/warp_backend.py). Its parts: lifecycle.py (creating, resuming and finishing
the store), simulators.py, writer.py (images and chunks), executors.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from darkdrawer import artefacts, cluster, processes
from darkdrawer.dataset import location, stages
from darkdrawer.dataset.config import GenerateConfig
from darkdrawer.dataset.executors import run_local, run_ray
from darkdrawer.dataset.lifecycle import finalize, open_for_writing, record_device
from darkdrawer.dataset.simulators import episode_problems, episode_seed, unit_span
from darkdrawer.dataset.store import STORE_KIND
from darkdrawer.drawer.mode import SCENES
from darkdrawer.objects import load_object_set
from darkdrawer.options import LOCAL, RunOptions
from darkdrawer.progress import progress
from darkdrawer.sim import warp_backend

__all__ = ["SCENES", "episode_problems", "episode_seed", "generate"]


def generate(cfg: GenerateConfig, out, options: RunOptions = LOCAL, overwrite: bool = False,
             show_progress: bool = True, repair: bool = False):
    """Generate (or resume) the dataset ``cfg`` into the Zarr store ``out`` (a path or an
    fsspec URL) on ``options.executor`` ("local": ``options.workers`` threads here; "ray": one
    task per unit on the Ray cluster at ``options.address``, or on a local Ray of that many
    CPUs when None); return ``out``. ``repair``: regenerate the units of a complete store whose
    chunks fail their checksums. ``options.device``: where the warp backend runs ("auto": a GPU
    when Warp sees one), recorded in the store."""
    cfg.validate()
    options.validate()
    out = location.normalize(out)
    if isinstance(out, Path):  # a folder: never one that is not a store (a URL: a bucket's key)
        artefacts.claim(out, STORE_KIND)
    executor, address, workers, device = (options.executor, options.address, options.workers,
                                          options.device)
    if executor == "ray":
        cluster.require_ray()
        if cfg.backend == "warp":
            raise ValueError("the warp backend runs on this machine's executor (local) only")
    if cfg.backend == "warp":
        device = warp_backend.warp_device(device)
    objects = load_object_set(cfg.object_set, decompose=cfg.decompose,
                              workers=options.local_workers)
    guard = location.lock(out)
    try:
        with stages.stage("bookkeeping"):
            root = open_for_writing(out, cfg, objects, overwrite, repair)
            if cfg.backend == "warp":
                record_device(out, root, device)
            done = root["done"][:]
        n = len(objects.objects) * cfg.episodes_per_object
        todo = np.flatnonzero(~done)
        left = sum(stop - start for start, stop in (unit_span(int(u), cfg, n) for u in todo))
        with progress(n, "generate", "episode", initial=n - left, enabled=show_progress) as bar:
            if executor == "ray":
                means = run_ray(root, out, cfg, objects, todo, bar, address, workers)
            else:
                means = run_local(root, cfg, objects, todo, workers or processes.cores(),
                                  bar, device)
        with stages.stage("bookkeeping"):
            finalize(root, means)
    finally:
        guard.close()
    return out
