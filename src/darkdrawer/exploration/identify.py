"""A learned exploration in the free drawer: its policy explores each compartment (the agent's
``explorer``), and the set encoder trained on its explorations of the training shapes
identifies: from the query image by the run's image encoder (``retrieve --explore RUN``), or
from the target's own touch (``--touch-query``, the ceiling).

The policy is deterministic, so an exploration's touch (T, 19) alone gives back its primitives:
replaying the policy on it, each next primitive is the one chosen after the touch before it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from darkdrawer.exploration import evidence, image
from darkdrawer.exploration.learned import LearnedPolicy
from darkdrawer.sim import primitives, routine


class ExplorationIdentifier:
    """The drawer's Identifier and agent.Explorer of a trained exploration run."""

    def __init__(self, run: str | Path):
        run = Path(run)
        self.policy = LearnedPolicy(run)
        if self.policy.cfg.scene != "free":
            raise ValueError(f"{run}: trained in the {self.policy.cfg.scene} scene; the drawer "
                             "explores by primitives in the free mode only")
        path = run / "identifier.pt"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing (explore-train writes it after PPO: run "
                                    "it again on the same folder to finish)")
        state = torch.load(path, weights_only=True)
        self.net = evidence.EvidenceNet.load(state)
        encoder = run / "image.pt"
        self.image = (image.load(torch.load(encoder, weights_only=True)) if encoder.is_file()
                      else None)
        self.explorer, self.run = self, run
        from darkdrawer.objects import load_object_set  # noqa: PLC0415
        trained = load_object_set(self.policy.cfg.object_set).split("train")
        self.checkpoint = {"scene": "drawer-free", "aim": "felt", "routine": routine.ROUTINE_NAME,
                           "steps": self.policy.cfg.budget, "train_objects": list(trained.names),
                           "train_object_hashes": [o.content_hash() for o in trained]}

    def __reduce__(self):
        return ExplorationIdentifier, (str(self.run),)  # workers load the run themselves

    def next(self, felt: list[tuple[primitives.Primitive, np.ndarray]],
             steps_left: int) -> primitives.Primitive | None:
        """The policy's next primitive after ``felt`` (agent.Explorer)."""
        return self.policy.act([evidence.token(p, t) for p, t in felt], steps_left)

    def primitives_of(self, touch: np.ndarray) -> list[np.ndarray]:
        """The tokens of one exploration's touch (T, 19) N, its primitives replayed."""
        felt, at = [], 0
        while (p := self.next(felt, len(touch) - at)) is not None and at + p.steps <= len(touch):
            felt.append((p, touch[at:at + p.steps]))
            at += p.steps
        return [evidence.token(p, t) for p, t in felt]

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        """Embeddings (B, dim) of B explorations' touch (B, T, 19) N."""
        tokens = [self.primitives_of(t) for t in np.asarray(touch, np.float32)]
        n = max(1, max(map(len, tokens)))
        padded = np.zeros((len(tokens), n, evidence.TOKEN_DIM), np.float32)
        for i, t in enumerate(tokens):
            padded[i, :len(t)] = t
        return evidence.embed(self.net, padded, np.array([len(t) for t in tokens]))

    def require_image(self) -> None:
        """Refuse a run without an image encoder, before any trial asks it for one."""
        if self.image is None:
            raise ValueError(f"{self.run}: no image encoder (image.pt): run its explore-train "
                             "again on the same folder to add it, or use --touch-query")

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        """Embeddings (B, dim) of B query images (B, 64, 64) uint8, in the set encoder's space."""
        self.require_image()
        return image.embed(self.image, images)

    def record(self) -> dict:
        """What a result names as its identifier."""
        return {"kind": "learned-exploration", "run": str(self.run),
                "budget": self.policy.cfg.budget}
