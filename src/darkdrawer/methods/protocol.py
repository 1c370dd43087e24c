"""The protocol of the paper's experiments: episode splits, the novel pool, run summaries.

Splits are per train object: 400 / 50 / 50 episodes for training, validation and Table 1's
test (disjoint poses), drawn with the protocol's seed. Table 3 draws from the novel objects of
a pool: the training store's own, or another store's. No novel or validation object may be a
training object (compared by content hash, by name for data older than per-object hashes),
and no evaluated episode a trained one (pose seed and object).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from darkdrawer.dataset.store import EpisodeData
from darkdrawer.devices import check_device
from darkdrawer.options import TORCH_THREADS

if TYPE_CHECKING:
    from darkdrawer.objects.types import ObjectSet

PAPER_LENGTHS = (1, 10, 100, 500)  # steps of exploration in Table 2
PAPER_P = (2, 3, 5)  # objects in the drawer in Table 3


@dataclass(frozen=True)
class ProtocolConfig:
    """Sizes and seeds of the paper's protocol (splits, Table 2 lengths, Table 3 trials)."""

    seed: int = 0  # splits and Table 3 draws
    n_train: int = 400  # episodes per train object
    n_val: int = 50
    n_test: int = 50
    lengths: tuple[int, ...] = PAPER_LENGTHS
    ps: tuple[int, ...] = PAPER_P
    n_trials: int = 20
    n_queries: int = 5000
    n_templates: int = 3
    k: int = 3
    draw: str = "query"  # "query": new objects and templates per query; "trial": per trial

    def quick(self) -> ProtocolConfig:
        """Fewer Table 3 trials and queries, for smoke runs."""
        return replace(self, n_trials=min(self.n_trials, 5), n_queries=min(self.n_queries, 1000))


@dataclass(frozen=True)
class RunSettings:
    """What every method's training takes from the command line: seed, threads, profile,
    device."""

    seed: int = 0
    threads: int = TORCH_THREADS  # torch intra-op threads; weights deterministic per seed, threads
    quick: bool = False  # the small profile (a few epochs), for smoke runs and demos
    device: str = "auto"  # where networks train: auto (CUDA when there is one), cpu or cuda

    def validate(self) -> None:
        """Raise ValueError naming the first bad field."""
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")
        check_device(self.device)


def train_object_ids(data: EpisodeData) -> np.ndarray:
    """Object indices of the "train" objects in class order (K,): class c is object ids[c]."""
    return np.array([i for i, s in enumerate(data.object_splits) if s == "train"], dtype=np.int64)


def class_labels(data: EpisodeData, idx: np.ndarray) -> np.ndarray:
    """f2 class labels (n,) int64 of episodes ``idx``; ValueError if one is a novel object."""
    lookup = np.full(len(data.object_names), -1, dtype=np.int64)
    ids = train_object_ids(data)
    lookup[ids] = np.arange(len(ids))
    labels = lookup[data.object[idx]]
    if (labels < 0).any():
        raise ValueError("f2 is trained on 'train' objects only; some episodes are of novel ones")
    return labels


def _split_sizes(n: int, n_train: int, n_val: int, n_test: int) -> tuple[int, int, int]:
    if n >= n_train + n_val + n_test:
        return n_train, n_val, n_test
    total = n_train + n_val + n_test
    val, test = max(1, n * n_val // total), max(1, n * n_test // total)
    return n - val - test, val, test


def paper_splits(data: EpisodeData, seed: int, n_train: int = 400, n_val: int = 50,
                 n_test: int = 50) -> dict[str, np.ndarray]:
    """Disjoint train/val/test episode indices (sorted int64) over the "train" objects."""
    parts: dict[str, list[np.ndarray]] = {"train": [], "val": [], "test": []}
    for obj in train_object_ids(data):
        episodes = np.flatnonzero(data.object == obj)
        if len(episodes) < 3:
            raise ValueError(f"object {data.object_names[obj]!r} has {len(episodes)} episodes; "
                             "a train/val/test split needs at least 3")
        episodes = np.random.default_rng([seed, int(obj)]).permutation(episodes)
        a, b, c = _split_sizes(len(episodes), n_train, n_val, n_test)
        parts["train"].append(episodes[:a])
        parts["val"].append(episodes[a:a + b])
        parts["test"].append(episodes[a + b:a + b + c])
    if not parts["train"]:
        raise ValueError("the dataset has no 'train' objects")
    return {k: np.sort(np.concatenate(v)).astype(np.int64) for k, v in parts.items()}


def label_free_splits(data: EpisodeData, seed: int, n_train: int = 400, n_val: int = 50,
                      n_test: int = 50) -> dict[str, np.ndarray]:
    """Disjoint train/val/test indices (sorted int64) over the train objects' episodes taken as
    one pool, not balanced per object: no episode's label decides its split. Sizes are the
    protocol's proportions of the pool, at most K x n_train / n_val / n_test (K objects)."""
    ids = train_object_ids(data)
    if not len(ids):
        raise ValueError("the dataset has no 'train' objects")
    pool = np.flatnonzero(np.isin(data.object, ids))  # the store's train partition
    total, n = n_train + n_val + n_test, len(pool)
    val = min(max(1, n * n_val // total), len(ids) * n_val)
    test = min(max(1, n * n_test // total), len(ids) * n_test)
    train = min(n - val - test, len(ids) * n_train)
    if train < 1:
        raise ValueError(f"{n} episodes of train objects cannot fill a train/val/test split")
    order = np.random.default_rng([seed, 1 << 20]).permutation(pool)
    return {k: np.sort(order[a:b]).astype(np.int64) for k, (a, b) in (
        ("train", (0, train)), ("val", (train, train + val)),
        ("test", (train + val, train + val + test)))}


def protocol_splits(data: EpisodeData, protocol: ProtocolConfig,
                    label_free: bool = False) -> dict[str, np.ndarray]:
    """The protocol's train/val/test episode indices over the train objects of ``data``:
    balanced per object, or drawn from one pool without labels for a label-free method."""
    split = label_free_splits if label_free else paper_splits
    return split(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)


def novel_episodes(data: EpisodeData, n_templates: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Episodes of the novel objects with more than n_templates episodes, object by object
    (flat (M,) int64), and their count per object (n_objects,)."""
    novel = [i for i, s in enumerate(data.object_splits) if s == "novel"]
    episodes = [np.flatnonzero(data.object == o) for o in novel]
    episodes = [e for e in episodes if len(e) > n_templates]
    if not episodes:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(episodes).astype(np.int64), np.array([len(e) for e in episodes])


def check_pool(data: EpisodeData, novel: EpisodeData | None) -> EpisodeData:
    """The novel pool of Table 3: ``novel`` (checked to share sensors and hand) or ``data``."""
    if novel is None:
        return data
    if tuple(novel.sensor_names) != tuple(data.sensor_names) or novel.hand_hash != data.hand_hash:
        raise ValueError("the novel pool was recorded with other touch sensors or another hand "
                         f"(hand {novel.hand_hash!r}, training data {data.hand_hash!r})")
    if not any(s == "novel" for s in novel.object_splits):
        raise ValueError("the novel pool has no 'novel' objects")
    if novel.scene != data.scene:
        raise ValueError(f"the novel pool comes from the {novel.scene!r} scene, the training "
                         f"data from {data.scene!r}: generate both in one scene")
    return novel


def pool_ps(pool: EpisodeData, protocol: ProtocolConfig) -> tuple[int, ...]:
    """Table 3's drawer sizes that the pool can fill (p <= its usable novel objects)."""
    n = len(novel_episodes(pool, protocol.n_templates)[1])
    ps = tuple(p for p in protocol.ps if p <= n)
    if not ps:
        raise ValueError(f"Table 3 needs at least {min(protocol.ps)} novel objects with more "
                         f"than {protocol.n_templates} episodes; the pool has {n}")
    return ps


def pool_summary(pool: EpisodeData, n_templates: int, name: str | None,
                 separate: bool) -> dict[str, Any]:
    """Which novel objects and how many episodes of each Table 3 drew from (JSON-ready)."""
    flat, counts = novel_episodes(pool, n_templates)
    firsts = flat[np.cumsum(counts) - counts] if len(flat) else flat  # first episode of each
    objects = [pool.object_names[int(pool.object[i])] for i in firsts]
    return {"name": name, "separate_store": separate, "objects": objects,
            "episodes_per_object": counts.tolist(), "object_set_hash": pool.object_set_hash}


def dataset_summary(data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, Any]:
    """Sizes and identity of the dataset a run used (JSON-ready)."""
    return {
        "n_episodes": len(data),
        "n_steps": int(data.touch.shape[1]),
        "n_sensors": int(data.touch.shape[2]),
        "object_names": list(data.object_names),
        "train_objects": [data.object_names[i] for i in train_object_ids(data)],
        "novel_objects": [n for n, s in zip(data.object_names, data.object_splits, strict=True)
                          if s == "novel"],
        "episodes_per_object": np.bincount(data.object, minlength=len(data.object_names)).tolist(),
        "split_sizes": {k: len(v) for k, v in splits.items()},
        "object_set_hash": data.object_set_hash,
        "hand_hash": data.hand_hash,
        "sensor_names": list(data.sensor_names),
    }


class LeakageError(ValueError):
    """Evaluation episodes or novel objects that the checkpoint was trained on."""


def _name_key(name: str) -> int:
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


def episode_ids(data: EpisodeData, idx: np.ndarray | None = None) -> np.ndarray | None:
    """Identities (n,) uint64 of episodes ``idx`` (all when None): pose seed and object name
    mixed, equal for the same episode in any store; None for data without seeds."""
    if data.seed is None:
        return None
    idx = np.arange(len(data)) if idx is None else np.asarray(idx, np.int64)
    names = np.array([_name_key(n) for n in data.object_names], np.uint64)
    return np.asarray(data.seed, np.uint64)[idx] ^ names[data.object[idx]]


def store_fingerprint(data: EpisodeData) -> str | None:
    """Content identity of a dataset (16 hex): object set, episode identities, lengths."""
    ids = episode_ids(data)
    if ids is None:
        return None
    digest = hashlib.sha256(f"{data.object_set_hash}:{data.touch.shape}".encode())
    digest.update(ids.tobytes())
    return digest.hexdigest()[:16]


def split_record(data: EpisodeData, splits: dict[str, np.ndarray]) -> dict[str, Any]:
    """What a checkpoint keeps of its training data: the store's fingerprint, the exact split
    indices, the identities of the episodes it trained (and validated) on, and its training
    objects by name and content hash (None for a store without per-object hashes)."""
    ids = episode_ids(data, np.concatenate([splits["train"], splits["val"]]))
    objects = train_object_ids(data)
    return {"store": {"fingerprint": store_fingerprint(data), "n_episodes": len(data)},
            "splits": {k: v.tolist() for k, v in splits.items()},
            "trained_episodes": None if ids is None else np.sort(ids).tolist(),
            "train_objects": [data.object_names[i] for i in objects],
            "train_object_hashes": None if data.object_hashes is None else [
                data.object_hashes[i] for i in objects]}


def check_unseen(record: dict[str, Any], data: EpisodeData, idx: np.ndarray, what: str) -> None:
    """Raise LeakageError if any of episodes ``idx`` of ``data`` is one ``record`` trained on."""
    trained, ids = record.get("trained_episodes"), episode_ids(data, idx)
    if trained is None or ids is None:
        return
    seen = np.isin(ids, np.asarray(trained, np.uint64))
    if seen.any():
        raise LeakageError(
            f"{int(seen.sum())} of the {len(ids)} episodes of {what} are episodes the checkpoint "
            "was trained on (the same object in the same pose: this store shares episodes with "
            "the training store, as the quick store does with the full one); evaluate on the "
            "store it was trained on, or on one generated with another --seed")


def shared_objects(names: list[str], hashes: list[str] | None, other_names: list[str],
                   other_hashes: list[str] | None) -> list[str]:
    """Which of the objects ``names`` are among the others: by content hash when both sides
    record hashes, else by name (stores and checkpoints made before per-object hashes)."""
    if hashes is not None and other_hashes is not None:
        return [n for n, h in zip(names, hashes, strict=True) if h in set(other_hashes)]
    return [n for n in names if n in set(other_names)]


def check_new_objects(record: dict[str, Any], names: list[str], hashes: list[str] | None,
                      what: str) -> None:
    """Raise LeakageError if any of the objects ``names`` (content ``hashes``) is one that
    ``record`` (a checkpoint's, or split_record's) trained on; by hash, else by name."""
    trained = record.get("train_objects") or record.get("f2_classes") or []
    seen = shared_objects(names, hashes, trained, record.get("train_object_hashes"))
    if seen:
        raise LeakageError(
            f"{what} holds {len(seen)} object(s) the checkpoint was trained on "
            f"({', '.join(seen)}; compared by content hash whatever the name or pose, by name "
            "where a store or checkpoint records no hashes): novel objects must be objects it "
            "never touched; take them from another object set")


def pool_objects(pool: EpisodeData) -> tuple[list[str], list[str] | None]:
    """Names and content hashes (None for an older store) of the novel objects of ``pool``."""
    ids = [i for i, s in enumerate(pool.object_splits) if s == "novel"]
    hashes = None if pool.object_hashes is None else [pool.object_hashes[i] for i in ids]
    return [pool.object_names[i] for i in ids], hashes


def check_unseen_pool(record: dict[str, Any], pool: EpisodeData, n_templates: int,
                      what: str) -> None:
    """Raise LeakageError if a novel object of ``pool`` is a training object of ``record`` (by
    content hash, else name) or one of its episodes was trained on (pose seed and object)."""
    check_unseen(record, pool, novel_episodes(pool, n_templates)[0], what)
    check_new_objects(record, *pool_objects(pool), what)


def check_drawer_objects(record: dict[str, Any], objects: ObjectSet, split: str) -> None:
    """Raise LeakageError if the ``split`` "novel" of the drawer's ObjectSet ``objects`` holds
    an object that the checkpoint ``record`` trained on (other splits are not claimed new)."""
    if split == "novel":
        pool = objects.split("novel")
        check_new_objects(record, pool.names, [o.content_hash() for o in pool],
                          f"the novel split of {objects.name!r}")


def checkpoint_splits(record: dict[str, Any], data: EpisodeData, protocol: ProtocolConfig,
                      label_free: bool = False) -> dict[str, np.ndarray]:
    """Splits to evaluate a checkpoint on ``data``: its own ones on its own store; on another
    store the protocol's, refused (LeakageError) when a test episode is one it trained on."""
    fingerprint = (record.get("store") or {}).get("fingerprint")
    if fingerprint and fingerprint == store_fingerprint(data) and "splits" in record:
        return {k: np.asarray(v, np.int64) for k, v in record["splits"].items()}
    splits = protocol_splits(data, protocol, label_free)
    check_unseen(record, data, splits["test"], "Table 1's test split")
    return splits
