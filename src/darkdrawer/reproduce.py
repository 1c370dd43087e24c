"""``darkdrawer reproduce``: dataset (generated when missing), training, the tables, per method."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from darkdrawer import hand
from darkdrawer.dataset import EpisodeData, GenerateConfig, generate, load_episodes, open_store
from darkdrawer.evaluate import (
    METHODS,
    ProtocolConfig,
    check_pool,
    identify_novel,
    paper_splits,
    pool_ps,
    pool_summary,
    run,
    table1,
)
from darkdrawer.methods import evaluate_method, method_config, train_method
from darkdrawer.models import load_checkpoint, save_checkpoint
from darkdrawer.report import write_summary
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


def parse_methods(spec: str) -> list[str]:
    """Method names from "NAME", "a,b,c" or "all" (every registered method, paper first)."""
    names = list(METHODS) if spec.strip() == "all" else [
        n.strip() for n in spec.split(",") if n.strip()]
    unknown = [n for n in names if n not in METHODS]
    if unknown or not names:
        raise KeyError(f"unknown method {', '.join(unknown) or repr(spec)}; known: "
                       f"{', '.join(METHODS)} (or 'all', or a comma-separated list)")
    return list(dict.fromkeys(names))


def store_object_set(store: Path) -> str | None:
    """The object set name a store was generated from (its attributes)."""
    return open_store(store).attrs.get("object_set", {}).get("name")


def novel_pool(novel_set: str | None = None, novel_data: Path | None = None, quick: bool = False,
               seed: int = 0, workers: int | None = None, progress: bool = True
               ) -> tuple[EpisodeData | None, str | None]:
    """Table 3's novel pool from another store (``novel_data``), or from an object set such as
    "folder:PATH" whose store is generated when missing (data/<set>.zarr, every object of a
    folder being novel); (None, None) when neither is given: the training store's own."""
    if novel_data is not None:
        return load_episodes(Path(novel_data)), store_object_set(Path(novel_data))
    if novel_set is None:
        return None, None
    store = default_store(novel_set, quick)
    return ensure_dataset(dataset_config(novel_set, quick, seed), store, workers, progress), \
        novel_set


def reproduce(out: Path, object_set: str = "default", quick: bool = False,
              method: str = "paper", data_path: Path | None = None, workers: int | None = None,
              seed: int = 0, progress: bool = True, novel_set: str | None = None,
              novel_data: Path | None = None, threads: int | None = None) -> dict:
    """Generate the dataset when missing, train ``method`` (a name, "a,b,c" or "all"), run its
    tables, write the report. Several methods: each in out/<name>/, the comparison in out/."""
    names = parse_methods(method)
    store = Path(data_path) if data_path else default_store(object_set, quick)
    data = ensure_dataset(dataset_config(object_set, quick, seed), store, workers, progress)
    pool, pool_name = novel_pool(novel_set, novel_data, quick, seed, workers, progress)
    cfg = TrainConfig(seed=seed) if threads is None else TrainConfig(seed=seed, threads=threads)
    train_set = store_object_set(store)
    options = {"quick": quick, "progress": progress, "protocol": ProtocolConfig(seed=seed),
               "novel": pool, "train_set": train_set, "novel_set": pool_name or train_set}
    if len(names) == 1:
        return run(data, cfg, out, method=names[0], **options)
    runs = {name: run(data, cfg, Path(out) / name, method=name, **options) for name in names}
    return write_summary(runs, Path(out))


def train(store: Path, out: Path, quick: bool = False, seed: int = 0,
          progress: bool = True, method: str = "paper", threads: int | None = None) -> Path:
    """Train ``method``'s networks on a store's train objects; save the checkpoint in ``out``."""
    if method not in METHODS:
        raise KeyError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    data = load_episodes(store)
    cfg = TrainConfig(seed=seed) if threads is None else TrainConfig(seed=seed, threads=threads)
    cfg = cfg.quick() if quick else cfg
    protocol = ProtocolConfig(seed=seed)
    splits = paper_splits(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)
    if method != "paper":
        mcfg = method_config(method, seed=seed, threads=cfg.threads)
        mcfg = mcfg.quick() if quick else mcfg
        f1, f2, _ = train_method(method, data, splits["train"], splits["val"], mcfg, progress)
        meta = checkpoint_meta(data, cfg, protocol=asdict(protocol), method_config=mcfg.to_dict())
        return save_checkpoint(out, f1, f2, meta, method=method)
    f1, _ = train_f1(data, splits["train"], splits["val"], cfg, progress)
    f2, _ = train_f2(data, splits["train"], splits["val"], cfg, progress=progress)
    return save_checkpoint(out, f1, f2, checkpoint_meta(data, cfg, protocol=asdict(protocol)),
                           method="paper")


def evaluate(store: Path, checkpoint: Path, quick: bool = False, seed: int = 0,
             progress: bool = True, *, method: str | None = None, novel_set: str | None = None,
             novel_data: Path | None = None, workers: int | None = None) -> dict:
    """Table 1 (test poses of the train objects) and Table 3 (novel objects of the store, or of
    the novel pool) of a checkpoint; ``method``, when given, must be the checkpoint's."""
    data = load_episodes(store)
    ckpt = load_checkpoint(checkpoint, expect_sensor_names=list(hand.TOUCH_SENSORS),
                           expect_hand_hash=data.hand_hash,
                           expect_object_set_hash=data.object_set_hash, expect_method=method)
    pool, pool_name = novel_pool(novel_set, novel_data, quick, seed, workers, progress)
    pool = check_pool(data, pool)
    protocol = ProtocolConfig(seed=seed)
    protocol = protocol.quick() if quick else protocol
    splits = paper_splits(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)
    name = ckpt.config["method"]
    if name == "paper":
        tables = {"table1": table1(ckpt.f1, ckpt.f2, data, splits["test"]),
                  "table3": identify_novel(ckpt.f1, ckpt.f2, pool, ps=pool_ps(pool, protocol),
                                           n_trials=protocol.n_trials,
                                           n_queries=protocol.n_queries,
                                           n_templates=protocol.n_templates, k=protocol.k,
                                           seed=protocol.seed, draw=protocol.draw,
                                           progress=progress)}
    else:
        tables = evaluate_method(ckpt.f1, ckpt.f2, data, splits, pool, protocol, progress)
    return {"method": name, **tables, "checkpoint": str(checkpoint),
            "novel_pool": pool_summary(pool, protocol.n_templates,
                                       pool_name or store_object_set(Path(store)),
                                       pool is not data),
            "config": {"protocol": asdict(protocol)}}
