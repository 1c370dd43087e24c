"""What a dataset is: GenerateConfig, the one value that (with the package version) fixes every
byte of a store; generation.generate writes it."""

from __future__ import annotations

from dataclasses import dataclass

from darkdrawer.drawer.mode import CLAMPED, scene_mode
from darkdrawer.drawer.policy import AIMS, check_aim
from darkdrawer.objects import check_folder_options
from darkdrawer.sim import routine, warp_backend

FORCE_LIMIT = 1000.0  # N: a touch force beyond this is a simulation blow-up, not contact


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
    routine: str = routine.ROUTINE_NAME  # the exploration routine (routine.ROUTINES)
    aim: str = AIMS[0]  # the free scene: where the routine runs (drawer.policy.AIMS)

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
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
        routine.named(self.routine)  # an unknown name: ValueError
        if self.routine != routine.ROUTINE_NAME and not clamped:
            raise ValueError(f"routine must be {routine.ROUTINE_NAME!r} in the free drawer's "
                             "scene (its agent explores with the paper's routine)")
        check_aim(self.aim, clamped, "the fixed scene (the object is clamped at the centre)")
        if self.backend == "warp" and not clamped:
            raise ValueError("the warp backend simulates the fixed scene only (the free "
                             "drawer's agent steps in Python)")
