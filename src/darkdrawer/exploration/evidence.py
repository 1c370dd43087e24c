"""What an exploration has felt, as evidence: one token per primitive, and a set encoder over
tokens that classifies training shapes (its embedding identifies novel ones by nearest
neighbour, the paper's embedded haptics).

A token is the primitive (its kind one-hot, its offsets) and its touch summarised (log1p of the
mean, the peak and the held second half's mean of each sensor, N). The encoder embeds each
token, averages over the tokens felt so far, and maps the average to an embedding and a
classifier's logits; it learns from every prefix of its episodes, so that the evidence of the
first k primitives is read as well as a whole episode's. ``log_likelihood`` is the reward's
source (reward.py).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from darkdrawer.sim import hand, primitives

_SENSORS = len(hand.TOUCH_SENSORS)
_KINDS = tuple(primitives.KINDS)
OFFSET_SCALE = 0.03  # m: offsets enter the token in these units
TOKEN_DIM = len(_KINDS) + 3 + 3 * _SENSORS


def token(primitive: primitives.Primitive, touch: np.ndarray) -> np.ndarray:
    """The token (TOKEN_DIM,) float32 of ``primitive`` and its touch (steps, 19) N."""
    touch = np.asarray(touch, np.float64)
    kind = np.zeros(len(_KINDS))
    kind[_KINDS.index(primitive.kind)] = 1.0
    shift = np.array((primitive.dx, primitive.dy, primitive.dz)) / OFFSET_SCALE
    held = touch[len(touch) // 2:]
    felt = np.log1p(np.concatenate([touch.mean(0), touch.max(0), held.mean(0)]))
    return np.concatenate([kind, shift, felt]).astype(np.float32)


def check_training(cfg, sizes: tuple[str, ...]) -> None:
    """Refuse a training config whose ``sizes`` fields are below 1 or whose ``lr`` is not > 0."""
    for name in sizes:
        if getattr(cfg, name) < 1:
            raise ValueError(f"{type(cfg).__name__}.{name} must be >= 1, got "
                             f"{getattr(cfg, name)}")
    if cfg.lr <= 0:
        raise ValueError(f"{type(cfg).__name__}.lr must be > 0, got {cfg.lr}")


@dataclass(frozen=True)
class EvidenceConfig:
    """The set encoder's shape and training (saved with it)."""

    width: int = 128
    dim: int = 64  # the embedding's size
    epochs: int = 60
    batch: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0

    def __post_init__(self):
        check_training(self, ("width", "dim", "epochs", "batch"))


class EvidenceNet(nn.Module):
    """Tokens (B, N, TOKEN_DIM) with a mask (B, N) -> embedding (B, dim) and logits (B, K)."""

    def __init__(self, classes: int, cfg: EvidenceConfig = EvidenceConfig()):
        super().__init__()
        self.cfg, self.classes = cfg, int(classes)
        self.tokens = nn.Sequential(nn.Linear(TOKEN_DIM, cfg.width), nn.ReLU(),
                                    nn.Linear(cfg.width, cfg.width), nn.ReLU())
        self.embedding = nn.Sequential(nn.Linear(cfg.width, cfg.dim), nn.LayerNorm(cfg.dim))
        self.head = nn.Linear(cfg.dim, self.classes)

    def embed(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The evidence's embedding (B, dim); an empty mask embeds no tokens (zeros in)."""
        h = self.tokens(tokens) * mask[..., None]
        return self.embedding(h.sum(1) / mask.sum(1, keepdim=True).clamp(min=1.0))

    def forward(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Logits (B, K) over the training shapes."""
        return self.head(self.embed(tokens, mask))

    def state(self) -> dict:
        """What ``load`` rebuilds it from: its config, class count and weights."""
        return {"config": asdict(self.cfg), "classes": self.classes,
                "weights": self.state_dict()}

    @classmethod
    def load(cls, state: dict) -> EvidenceNet:
        """The net ``state()`` saved."""
        net = cls(state["classes"], EvidenceConfig(**state["config"]))
        net.load_state_dict(state["weights"])
        return net.eval()


def _prefix_masks(n: int, lengths: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Masks (B, n) of a random prefix (1 to length tokens) of each episode."""
    k = rng.integers(1, lengths + 1)
    return (np.arange(n)[None] < k[:, None]).astype(np.float32)


def fit(tokens: np.ndarray, lengths: np.ndarray, labels: np.ndarray, classes: int,
        cfg: EvidenceConfig = EvidenceConfig()) -> EvidenceNet:
    """A set encoder trained to classify episodes' tokens (E, N, TOKEN_DIM), of ``lengths``
    (E,) tokens each, as ``labels`` (E,) in [0, classes), from random prefixes of each."""
    tokens = torch.as_tensor(np.asarray(tokens, np.float32))
    labels = torch.as_tensor(np.asarray(labels, np.int64))
    lengths = np.asarray(lengths, np.int64)
    if len(tokens) != len(labels) or len(tokens) != len(lengths) or not len(tokens):
        raise ValueError(f"fit needs as many episodes as labels and lengths, got "
                         f"{len(tokens)}, {len(labels)} and {len(lengths)}")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    net = EvidenceNet(classes, cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = nn.CrossEntropyLoss()
    n = tokens.shape[1]
    for _ in range(cfg.epochs):
        order = rng.permutation(len(tokens))
        for start in range(0, len(order), cfg.batch):
            idx = order[start:start + cfg.batch]
            mask = torch.as_tensor(_prefix_masks(n, lengths[idx], rng))
            loss = loss_fn(net(tokens[idx], mask), labels[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    return net.eval()


@torch.no_grad()
def embed(net: EvidenceNet, tokens: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Embeddings (E, dim) float32 of episodes' tokens (E, N, TOKEN_DIM) of ``lengths`` (E,)."""
    tokens = torch.as_tensor(np.asarray(tokens, np.float32))
    mask = torch.as_tensor(np.arange(tokens.shape[1])[None] < np.asarray(lengths)[:, None],
                           dtype=torch.float32)
    return net.embed(tokens, mask).numpy()


@torch.no_grad()
def log_likelihood(net: EvidenceNet, tokens: np.ndarray, label: int) -> float:
    """log p(label | tokens) under ``net`` for one episode's tokens (N, TOKEN_DIM), N >= 0
    (none felt: log 1/K, the prior)."""
    if len(tokens) == 0:
        return float(-np.log(net.classes))
    t = torch.as_tensor(np.asarray(tokens, np.float32))[None]
    logits = net(t, torch.ones(t.shape[:2]))
    return float(torch.log_softmax(logits, -1)[0, label])
