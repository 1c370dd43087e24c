"""``darkdrawer reproduce``: dataset (generated when missing), training, the three tables."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from darkdrawer import hand
from darkdrawer.dataset import EpisodeData, GenerateConfig, generate, load_episodes, open_store
from darkdrawer.evaluate import ProtocolConfig, identify_novel, paper_splits, run, table1
from darkdrawer.models import load_checkpoint, save_checkpoint
from darkdrawer.train import TrainConfig, checkpoint_meta, train_f1, train_f2

FULL_EPISODES = 500  # per object: the paper's dataset
QUICK_EPISODES = 40  # per object: the quick profile


def dataset_config(object_set: str = "default", quick: bool = False, seed: int = 0
                   ) -> GenerateConfig:
    """The dataset the protocol uses: the paper's (500 episodes per object) or the quick one."""
    return GenerateConfig(object_set=object_set, seed=seed,
                          episodes_per_object=QUICK_EPISODES if quick else FULL_EPISODES)


def default_store(object_set: str, quick: bool) -> Path:
    """Where ``reproduce`` keeps its dataset: data/<set>[-quick].zarr."""
    name = object_set.replace(":", "_").replace("/", "_")
    return Path("data") / f"{name}{'-quick' if quick else ''}.zarr"


def ensure_dataset(cfg: GenerateConfig, store: Path, workers: int | None = None,
                   progress: bool = True) -> EpisodeData:
    """Load the store, generating (or resuming) it first when it is missing or unfinished."""
    store = Path(store)
    try:
        open_store(store)
    except RuntimeError:
        generate(cfg, store, workers=workers, show_progress=progress)
    return load_episodes(store)


def reproduce(out: Path, object_set: str = "default", quick: bool = False,
              method: str = "paper", data_path: Path | None = None, workers: int | None = None,
              seed: int = 0, progress: bool = True) -> dict:
    """Generate the dataset when missing, train ``method``, run Tables 1-3, write the report."""
    store = Path(data_path) if data_path else default_store(object_set, quick)
    data = ensure_dataset(dataset_config(object_set, quick, seed), store, workers, progress)
    cfg = TrainConfig(seed=seed)
    return run(data, cfg, out, method=method, quick=quick, progress=progress,
               protocol=ProtocolConfig(seed=seed))


def train(store: Path, out: Path, quick: bool = False, seed: int = 0,
          progress: bool = True) -> Path:
    """Train the paper's f1 and f2 on a store's train objects; save the checkpoint in ``out``."""
    data = load_episodes(store)
    cfg = TrainConfig(seed=seed)
    cfg = cfg.quick() if quick else cfg
    protocol = ProtocolConfig(seed=seed)
    splits = paper_splits(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)
    f1, _ = train_f1(data, splits["train"], splits["val"], cfg, progress)
    f2, _ = train_f2(data, splits["train"], splits["val"], cfg, progress=progress)
    return save_checkpoint(out, f1, f2, checkpoint_meta(data, cfg, protocol=asdict(protocol)))


def evaluate(store: Path, checkpoint: Path, quick: bool = False, seed: int = 0,
             progress: bool = True) -> dict:
    """Table 1 (test poses of the train objects) and Table 3 (novel objects) of a checkpoint."""
    data = load_episodes(store)
    ckpt = load_checkpoint(checkpoint, expect_sensor_names=list(hand.TOUCH_SENSORS),
                           expect_hand_hash=data.hand_hash,
                           expect_object_set_hash=data.object_set_hash)
    protocol = ProtocolConfig(seed=seed)
    protocol = protocol.quick() if quick else protocol
    splits = paper_splits(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)
    t1 = table1(ckpt.f1, ckpt.f2, data, splits["test"])
    t3 = identify_novel(ckpt.f1, ckpt.f2, data, ps=protocol.ps, n_trials=protocol.n_trials,
                        n_queries=protocol.n_queries, n_templates=protocol.n_templates,
                        k=protocol.k, seed=protocol.seed, draw=protocol.draw, progress=progress)
    return {"table1": t1, "table3": t3, "checkpoint": str(checkpoint),
            "config": {"protocol": asdict(protocol)}}
