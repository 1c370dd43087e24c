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

from dataclasses import dataclass

import numpy as np

from darkdrawer import cluster
from darkdrawer.dataset import location, stages
from darkdrawer.dataset.executors import run_local, run_ray
from darkdrawer.dataset.lifecycle import finalize, open_for_writing, record_device
from darkdrawer.dataset.simulators import FORCE_LIMIT, episode_problems, episode_seed, unit_span
from darkdrawer.drawer.mode import CLAMPED, SCENES, scene_mode
from darkdrawer.objects import check_folder_options, load_object_set
from darkdrawer.options import LOCAL, RunOptions
from darkdrawer.progress import progress
from darkdrawer.sim import routine, simulate, warp_backend

__all__ = ["SCENES", "GenerateConfig", "episode_problems", "episode_seed", "generate"]


@dataclass(frozen=True)
class GenerateConfig:
    """What a dataset is: together with the package version it fixes every stored byte."""

    object_set: str = "default"
    episodes_per_object: int = 500
    steps: int = routine.DEFAULT_STEPS
    seed: int = 0
    rotation: str = "z"  # "z" (the paper) or "full"
    unit_size: int = 50  # episodes per unit of work and per chunk
    max_force: float = FORCE_LIMIT  # N
    decompose: str = "auto"  # how a folder set's meshes become convex parts (auto|coacd|none)
    scene: str = CLAMPED.data_scene  # a Mode's data_scene (SCENES): "fixed" or "drawer-free"
    backend: str = "c"  # the physics: "c" (mujoco.rollout) or "warp" (MuJoCo Warp, batched)

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.episodes_per_object < 1:
            raise ValueError(f"episodes_per_object must be >= 1, got {self.episodes_per_object}")
        if self.steps < len(routine.ROUTINE):
            raise ValueError(f"steps must be >= {len(routine.ROUTINE)}, got {self.steps}")
        if self.rotation not in ("z", "full"):
            raise ValueError(f"rotation must be 'z' or 'full', got {self.rotation!r}")
        if self.unit_size < 1:
            raise ValueError(f"unit_size must be >= 1, got {self.unit_size}")
        if not self.max_force > 0:
            raise ValueError(f"max_force must be > 0, got {self.max_force}")
        check_folder_options(decompose=self.decompose)
        clamped = scene_mode(self.scene).clamped  # a bad scene: ValueError
        warp_backend.check_backend(self.backend)
        if self.backend == "warp" and not clamped:
            raise ValueError("the warp backend simulates the fixed scene only (the free "
                             "drawer's agent steps in Python)")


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
    out = location.normalize(out)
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
                means = run_local(root, cfg, objects, todo, workers or simulate.default_threads(),
                                  bar, device)
        with stages.stage("bookkeeping"):
            finalize(root, means)
    finally:
        guard.close()
    return out
