"""A learned exploration's settings and its policy at work: the run's config
(ExploreTrainConfig), what the policy observes (``belief``) and the trained policy acting
(LearnedPolicy). Training itself is training.py's."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from darkdrawer.exploration import evidence
from darkdrawer.sim import primitives

SCENES = ("clamped", "free")


@dataclass(frozen=True)
class ExploreTrainConfig:
    """One learned-exploration run: the scene, the training shapes, the budget, PPO's settings
    and the reward classifier's."""

    scene: str = "free"
    object_set: str = "procedural:300"  # its "train" split: training shapes only
    budget: int = 150  # control steps an episode (6 grid primitives): a third of the routine's
    primitive_steps: int = primitives.PRIMITIVE_STEPS  # control steps a grid primitive takes
    reward_episodes: int = 6  # random-primitive episodes of each shape for the classifier
    timesteps: int = 60_000  # primitives PPO trains on
    n_envs: int = 2
    n_steps: int = 256  # per env between updates
    batch_size: int = 64
    n_epochs: int = 4
    lr: float = 3e-4
    gamma: float = 0.95
    ent_coef: float = 0.01
    save_every: int = 2048  # primitives between checkpoints
    seed: int = 0
    evidence: evidence.EvidenceConfig = field(default_factory=evidence.EvidenceConfig)

    def __post_init__(self):
        if self.scene not in SCENES:
            raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {self.scene!r}")
        if not 1 <= self.primitive_steps <= self.budget:
            raise ValueError(f"the budget ({self.budget} steps) must hold one primitive of "
                             f"primitive_steps >= 1 ({self.primitive_steps})")
        for name in ("reward_episodes", "timesteps", "n_envs", "n_steps", "batch_size",
                     "n_epochs", "save_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    def to_json(self) -> dict:
        """As JSON (the evidence config nested)."""
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> ExploreTrainConfig:
        """The config ``to_json`` wrote."""
        return cls(**{**d, "evidence": evidence.EvidenceConfig(**d["evidence"])})


QUICK = ExploreTrainConfig(object_set="procedural:8", budget=75, reward_episodes=2,
                           timesteps=64, n_envs=1, n_steps=32, batch_size=16, n_epochs=1,
                           save_every=32, evidence=evidence.EvidenceConfig(epochs=3))


@torch.no_grad()
def belief(net: evidence.EvidenceNet, tokens: list[np.ndarray]) -> np.ndarray:
    """What the policy observes: the classifier's embedding (dim,) float32 of ``tokens``."""
    t = torch.as_tensor(np.array(tokens, np.float32).reshape(1, -1, evidence.TOKEN_DIM))
    return net.embed(t, torch.ones(t.shape[:2])).numpy()[0]


def ppo_class():
    """Stable-Baselines3's PPO; an ImportError naming the extra when it is not installed."""
    try:
        from stable_baselines3 import PPO  # noqa: PLC0415 - the explore extra
    except ImportError as err:
        raise ImportError("learned exploration needs the explore extra: pip install "
                          "'darkdrawer[explore]'") from err
    return PPO


class LearnedPolicy:
    """A trained run's policy, acting deterministically on its classifier's belief."""

    def __init__(self, run: str | Path):
        run = Path(run)
        if not (run / "ppo.zip").is_file() or not (run / "evidence.pt").is_file():
            raise FileNotFoundError(f"{run}: not a trained exploration run (explore-train "
                                    "writes ppo.zip and evidence.pt there)")
        self.cfg = self.config(run)
        self.net = evidence.EvidenceNet.load(torch.load(run / "evidence.pt", weights_only=True))
        self.model = ppo_class().load(run / "ppo.zip", device="cpu")

    @staticmethod
    def config(run: str | Path) -> ExploreTrainConfig:
        """The config a run was trained with (FileNotFoundError: not a run)."""
        path = Path(run) / "config.json"
        if not path.is_file():
            raise FileNotFoundError(f"{run}: not an exploration run (no config.json)")
        return ExploreTrainConfig.from_json(json.loads(path.read_text()))

    def reset(self, seed: int) -> None:
        """Start an episode (the policy is deterministic)."""

    def act(self, tokens: list[np.ndarray], steps_left: int) -> primitives.Primitive | None:
        """The policy's next grid primitive, or None when none fits ``steps_left``."""
        if steps_left < self.cfg.primitive_steps:
            return None
        action, _ = self.model.predict(belief(self.net, tokens), deterministic=True)
        return primitives.from_grid(action, self.cfg.primitive_steps)


def quick(cfg: ExploreTrainConfig) -> ExploreTrainConfig:
    """``cfg`` cut to the quick profile's sizes (its scene and seed kept)."""
    return replace(QUICK, scene=cfg.scene, seed=cfg.seed)
