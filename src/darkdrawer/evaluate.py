"""The paper's evaluation protocol: splits, Tables 1-3, and the whole run behind ``paper``.

Table 1: f2 accuracy on held-out poses of the train objects, from true touch and from f1's
touch predicted from the image. Table 2: one f2 per exploration length L, its input touch
averaged over the first L steps. Table 3: novel objects told apart by a k-NN (k=3) over three
touch templates per object, the query being f1's touch predicted from an image; in raw touch
space (standardised by f2's input statistics, so no sensor dominates by its force scale) and
in f2's embedded space.

How Table 3 draws objects and templates: the paper says "We generate a subset of held-out
objects as well as three haptics templates per object. We then classify 1 query image ...
For each trial, we classify 5000 query images following the above procedure." We read that
as a new subset of p objects and new templates for every query (``draw="query"``, the
default); the paper's standard deviations (0.5-0.8 points) are those of 5000 independent
queries, sqrt(a(1-a)/5000), which supports that reading. ``draw="trial"`` keeps one subset
and one set of templates for all queries of a trial; its spread then measures how hard the
drawn subsets are and is much larger.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from darkdrawer.dataset import EpisodeData
from darkdrawer.models import MODELS, dumps_json, save_checkpoint
from darkdrawer.progress import progress_bar
from darkdrawer.train import (
    TrainConfig,
    checkpoint_meta,
    class_labels,
    torch_settings,
    train_f1,
    train_f2,
    train_object_ids,
)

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


# --------------------------------------------------------------------------- splits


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


# --------------------------------------------------------------------------- tables 1, 2


@torch.no_grad()
def _batched(fn: Callable[[torch.Tensor], torch.Tensor], x: np.ndarray,
             batch_size: int = 4096) -> np.ndarray:
    out = [fn(torch.from_numpy(np.ascontiguousarray(x[i:i + batch_size])))
           for i in range(0, len(x), batch_size)]
    return torch.cat(out).numpy()


def predict_classes(f2: nn.Module, touch: np.ndarray) -> np.ndarray:
    """f2's class for each touch vector (N, 19) N: (N,) int64."""
    f2.eval()
    return _batched(lambda t: f2(t).argmax(1), touch.astype(np.float32))


def embed(f2: nn.Module, touch: np.ndarray) -> np.ndarray:
    """Embedded haptics of touch (N, 19) N: (N, 250) float32."""
    f2.eval()
    return _batched(f2.embed, touch.astype(np.float32))


def normalised_touch(f2: nn.Module, touch: np.ndarray) -> np.ndarray:
    """Touch (N, 19) N standardised by f2's input statistics: (N, 19) float32 (Table 3 raw)."""
    return _batched(f2.normalise, touch.astype(np.float32))


def table1(f1: nn.Module, f2: nn.Module, data: EpisodeData, idx_test: np.ndarray) -> dict:
    """Test accuracy of f2 from true touch and from f1's touch predicted from the images."""
    labels = class_labels(data, idx_test)
    truth = predict_classes(f2, data.mean_touch()[idx_test])
    predicted = predict_classes(f2, f1.predict_touch(data.image[idx_test]))
    return {"ground_truth_haptics": float((truth == labels).mean()),
            "predicted_haptics": float((predicted == labels).mean())}


def table2(data: EpisodeData, splits: dict[str, np.ndarray], cfg: TrainConfig,
           lengths: tuple[int, ...] = PAPER_LENGTHS, *, trained: dict[int, nn.Module] | None = None,
           progress: bool = True, method: str = "paper") -> tuple[dict, dict]:
    """One f2 per length L (clipped to T) -> test accuracies by str(L), and histories."""
    n_steps = int(data.touch.shape[1])
    models = dict(trained or {})
    accuracy, histories, used = {}, {}, {}
    for length in lengths:
        steps = min(int(length), n_steps)
        if steps not in models:
            models[steps], histories[f"f2_L{steps}"] = train_f2(
                data, splits["train"], splits["val"], cfg, steps=steps, progress=progress,
                method=method)
        labels = class_labels(data, splits["test"])
        guess = predict_classes(models[steps], data.mean_touch(steps)[splits["test"]])
        accuracy[str(length)] = float((guess == labels).mean())
        used[str(length)] = steps
    return {"accuracy": accuracy, "steps": used}, histories


# --------------------------------------------------------------------------- table 3


def _knn_vote(dist: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """Majority label among the k nearest (rows of dist (Q, M)); ties go to the nearest."""
    k = min(k, dist.shape[1])
    order = np.argsort(dist, axis=1, kind="stable")[:, :k]
    near = np.take_along_axis(np.broadcast_to(labels, dist.shape), order, axis=1)  # (Q, k)
    votes = (near[:, :, None] == near[:, None, :]).sum(axis=2)  # votes for each neighbour's label
    return near[np.arange(len(near)), votes.argmax(axis=1)]  # first maximum is the nearest


def _sq_dist(templates: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances, (..., M, D) templates x (..., Q, D) queries -> (..., Q, M)."""
    t, q = templates.astype(np.float64), queries.astype(np.float64)
    return ((q[..., :, None, :] - t[..., None, :, :]) ** 2).sum(-1)


def knn_predict(templates: np.ndarray, template_labels: np.ndarray, queries: np.ndarray,
                k: int = 3, chunk: int = 1024) -> np.ndarray:
    """k-NN labels (Q,) of queries (Q, D) among templates (M, D) with labels (M,), Euclidean."""
    labels = np.asarray(template_labels)
    out = [_knn_vote(_sq_dist(templates, queries[i:i + chunk]), labels, k)
           for i in range(0, len(queries), chunk)]
    return np.concatenate(out) if out else np.zeros(0, dtype=labels.dtype)


def _distinct(rng: np.random.Generator, n: np.ndarray, size: int) -> np.ndarray:
    """A uniform random subset of ``size`` distinct ints in [0, n_r) for every row r (R, size)."""
    n = np.asarray(n, dtype=np.int64)
    chosen = np.empty((len(n), size), dtype=np.int64)
    for i in range(size):  # Floyd's algorithm, vectorised over rows
        top = n - size + i
        pick = (rng.random(len(n)) * (top + 1)).astype(np.int64)
        taken = (chosen[:, :i] == pick[:, None]).any(axis=1)
        chosen[:, i] = np.where(taken, top, pick)
    return chosen


def _skip(rng: np.random.Generator, n: np.ndarray, excluded: np.ndarray) -> np.ndarray:
    """A uniform random int in [0, n_r) not in excluded[r] (R, E), for every row r."""
    value = (rng.random(len(n)) * (n - excluded.shape[1])).astype(np.int64)
    for e in np.sort(excluded, axis=1).T:
        value += value >= e
    return value


def _draw(rng: np.random.Generator, counts: np.ndarray, p: int, n_templates: int,
          rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Objects (R, p), template ranks (R, p, n_t), target slot (R,), query rank (R,)."""
    objects = _distinct(rng, np.full(rows, len(counts)), p)
    n = counts[objects]  # (R, p) episodes of each drawn object
    templates = _distinct(rng, n.ravel(), n_templates).reshape(rows, p, n_templates)
    target = (rng.random(rows) * p).astype(np.int64)
    r = np.arange(rows)
    query = _skip(rng, n[r, target], templates[r, target])
    return objects, templates, target, query


def novel_episodes(data: EpisodeData, n_templates: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Episodes of the novel objects with more than n_templates episodes, object by object
    (flat (M,) int64), and their count per object (n_objects,)."""
    novel = [i for i, s in enumerate(data.object_splits) if s == "novel"]
    episodes = [np.flatnonzero(data.object == o) for o in novel]
    episodes = [e for e in episodes if len(e) > n_templates]
    if not episodes:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(episodes).astype(np.int64), np.array([len(e) for e in episodes])


def identify_novel(f1: nn.Module, f2: nn.Module, data: EpisodeData, *,
                   ps: tuple[int, ...] = PAPER_P, n_trials: int = 20, n_queries: int = 5000,
                   n_templates: int = 3, k: int = 3, seed: int = 0, draw: str = "query",
                   progress: bool = True, chunk: int = 1000) -> dict[str, dict]:
    """Table 3: k-NN accuracy of novel objects from images, raw and embedded; by str(p).

    Each entry: "raw" and "embedded" as [mean, std (ddof 0)] over trials, "chance" 1/p, and
    the per-trial accuracies. The draws follow ``seed`` (and, for draw="query", ``chunk``).
    """
    flat, counts = novel_episodes(data, n_templates)
    if len(counts) < max(ps):
        raise ValueError(f"Table 3 needs {max(ps)} novel objects with more than {n_templates} "
                         f"episodes; the dataset has {len(counts)}")
    truth = data.mean_touch()[flat]
    predicted = f1.predict_touch(data.image[flat])
    spaces = {"raw": (normalised_touch(f2, truth), normalised_touch(f2, predicted)),
              "embedded": (embed(f2, truth), embed(f2, predicted))}
    return table3(spaces, counts, ps=ps, n_trials=n_trials, n_queries=n_queries,
                  n_templates=n_templates, k=k, seed=seed, draw=draw, progress=progress,
                  chunk=chunk)


def table3(spaces: dict[str, tuple[np.ndarray, np.ndarray]], counts: np.ndarray, *,
           ps: tuple[int, ...] = PAPER_P, n_trials: int = 20, n_queries: int = 5000,
           n_templates: int = 3, k: int = 3, seed: int = 0, draw: str = "query",
           progress: bool = True, chunk: int = 1000) -> dict[str, dict]:
    """Table 3 in each space: name -> (template features, query features), both (M, D) over
    the novel episodes object by object (``counts`` per object); results by str(p)."""
    if draw not in ("query", "trial"):
        raise ValueError(f"draw must be 'query' or 'trial', not {draw!r}")
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) < max(ps) or (counts <= n_templates).any():
        raise ValueError(f"Table 3 needs {max(ps)} novel objects with more than {n_templates} "
                         f"episodes; the dataset has {int((counts > n_templates).sum())}")
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    results: dict[str, dict] = {}
    for p in ps:
        rng = np.random.default_rng([seed, p])
        scores: dict[str, list[float]] = {name: [] for name in spaces}
        for _ in progress_bar(range(n_trials), desc=f"table 3, p={p}", enabled=progress,
                              unit="trial"):
            correct = dict.fromkeys(scores, 0)
            shared = _draw(rng, counts, p, n_templates, 1) if draw == "trial" else None
            for start in range(0, n_queries, chunk):
                rows = min(chunk, n_queries - start)
                if shared is None:
                    objects, templates, target, query = _draw(rng, counts, p, n_templates, rows)
                else:
                    objects, templates, _, _ = (np.repeat(a, rows, axis=0) for a in shared)
                    target = (rng.random(rows) * p).astype(np.int64)
                    r = np.arange(rows)
                    query = _skip(rng, counts[objects[r, target]], templates[r, target])
                r = np.arange(rows)
                t_rows = (offsets[objects][:, :, None] + templates).reshape(rows, -1)  # (R, p*n_t)
                q_rows = offsets[objects[r, target]] + query  # (R,)
                labels = np.repeat(np.arange(p), n_templates)
                for name, (t_feat, q_feat) in spaces.items():
                    dist = _sq_dist(t_feat[t_rows], q_feat[q_rows][:, None, :])[:, 0, :]
                    correct[name] += int((_knn_vote(dist, labels, k) == target).sum())
            for name in scores:
                scores[name].append(correct[name] / n_queries)
        results[str(p)] = {
            **{name: [float(np.mean(v)), float(np.std(v))] for name, v in scores.items()},
            "chance": 1.0 / p,
            "trials": {name: [float(x) for x in v] for name, v in scores.items()},
        }
    return results


# --------------------------------------------------------------------------- the whole run


def confusion_matrix(labels: np.ndarray, guesses: np.ndarray, n_classes: int) -> np.ndarray:
    """Counts (K, K) int64: row = true class, column = predicted class."""
    return np.bincount(labels * n_classes + guesses, minlength=n_classes * n_classes).reshape(
        n_classes, n_classes)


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


def run_paper(data: EpisodeData, cfg: TrainConfig | None, out_dir: str | os.PathLike,
              quick: bool = False, progress: bool = True, *,
              protocol: ProtocolConfig | None = None, novel: EpisodeData | None = None,
              train_set: str | None = None, novel_set: str | None = None) -> dict[str, Any]:
    """Train f1 and f2, run Tables 1-3, write checkpoint/, results.json, report.md; results.

    Table 3 uses the novel objects of ``novel`` (another store: the novel pool) when given,
    else those of ``data``; ``train_set`` and ``novel_set`` name the two in the results.
    """
    from darkdrawer import __version__
    from darkdrawer.report import write_report

    cfg = cfg or TrainConfig()
    protocol = protocol or ProtocolConfig()
    if quick:
        cfg, protocol = cfg.quick(), protocol.quick()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    timing: dict[str, float] = {}

    pool = check_pool(data, novel)
    ps = pool_ps(pool, protocol)
    splits = paper_splits(data, protocol.seed, protocol.n_train, protocol.n_val, protocol.n_test)
    f1, h1 = train_f1(data, splits["train"], splits["val"], cfg, progress)
    timing["f1"] = time.perf_counter() - clock
    f2, h2 = train_f2(data, splits["train"], splits["val"], cfg, progress=progress)
    timing["f2"] = time.perf_counter() - clock - timing["f1"]
    histories = {"f1": h1, "f2": h2}

    mark = time.perf_counter()
    with torch_settings(cfg.threads):
        t1 = table1(f1, f2, data, splits["test"])
        n_steps = int(data.touch.shape[1])
        t2, extra = table2(data, splits, cfg, protocol.lengths, trained={n_steps: f2},
                           progress=progress)
        histories.update(extra)
        timing["table1_2"] = time.perf_counter() - mark
        mark = time.perf_counter()
        t3 = identify_novel(f1, f2, pool, ps=ps, n_trials=protocol.n_trials,
                            n_queries=protocol.n_queries, n_templates=protocol.n_templates,
                            k=protocol.k, seed=protocol.seed, draw=protocol.draw,
                            progress=progress)
        timing["table3"] = time.perf_counter() - mark
        labels = class_labels(data, splits["test"])
        guesses = predict_classes(f2, data.mean_touch()[splits["test"]])
        artifacts = _report_artifacts(f1, f2, data, splits, protocol.seed)

    classes = [data.object_names[i] for i in train_object_ids(data)]
    ckpt_dir = save_checkpoint(out_dir / "checkpoint", f1, f2,
                               checkpoint_meta(data, cfg, protocol=asdict(protocol)))
    results: dict[str, Any] = {
        "method": "paper",
        "table1": t1,
        "table2": t2["accuracy"],
        "table2_steps": t2["steps"],
        "table3": t3,
        "chance": {"table1": 1.0 / len(classes), "table2": 1.0 / len(classes)},
        "confusion": {"classes": classes,
                      "matrix": confusion_matrix(labels, guesses, len(classes)).tolist()},
        "training": {name: _summary(h) for name, h in histories.items()},
        "config": {"method": "paper", "quick": quick, "train": cfg.to_dict(),
                   "protocol": asdict(protocol), "package_version": __version__},
        "dataset": {**dataset_summary(data, splits), "object_set": train_set},
        "novel_pool": pool_summary(pool, protocol.n_templates, novel_set, novel is not None),
        "checkpoint": str(ckpt_dir),
    }
    results = finish_results(results, timing, clock, out_dir)
    write_report(results, out_dir, histories, **artifacts)
    return results


def finish_results(results: dict[str, Any], timing: dict[str, float], clock: float,
                   out_dir: Path) -> dict[str, Any]:
    """Add timings (s since ``clock``) and the methods row, write results.json; JSON-typed copy."""
    timing["total"] = time.perf_counter() - clock
    results["timing_seconds"] = timing
    results["methods"] = {results["method"]: method_row(results)}
    text = dumps_json(results)
    (Path(out_dir) / "results.json").write_text(text + "\n")
    return json.loads(text)  # JSON types only (lists, not tuples): equal to the file


def _summary(hist: dict[str, Any]) -> dict[str, Any]:
    keys = ("best_epoch", "best_val_loss", "epochs_run", "stopped_early", "seconds")
    out = {k: hist[k] for k in keys if k in hist}
    if hist.get("val_acc"):
        out["best_val_acc"] = hist["val_acc"][hist["best_epoch"] - 1]
    if hist.get("epoch_seconds"):
        out["seconds_per_epoch"] = float(np.mean(hist["epoch_seconds"]))
    return out


def _report_artifacts(f1: nn.Module, f2: nn.Module, data: EpisodeData,
                      splits: dict[str, np.ndarray], seed: int, n_examples: int = 6,
                      per_object: int = 100) -> dict[str, Any]:
    """Arrays for the report's plots: novel embeddings and a few query examples."""
    from darkdrawer.report import Embedding, QueryExamples

    rng = np.random.default_rng([seed, 7])
    novel = [i for i, s in enumerate(data.object_splits) if s == "novel"]
    picked = [rng.permutation(np.flatnonzero(data.object == o))[:per_object] for o in novel]
    rows = np.concatenate(picked) if picked else np.zeros(0, dtype=np.int64)
    embedding = Embedding(features=embed(f2, data.mean_touch()[rows]),
                          labels=data.object[rows],
                          names=tuple(data.object_names)) if len(rows) else None
    pool = np.concatenate([splits["test"], rows]) if len(rows) else splits["test"]
    ex = rng.choice(pool, size=min(n_examples, len(pool)), replace=False)
    examples = QueryExamples(
        images=data.image[ex], true_touch=data.mean_touch()[ex],
        predicted_touch=f1.predict_touch(data.image[ex]),
        titles=tuple(f"{data.object_names[data.object[i]]} ({data.object_splits[data.object[i]]})"
                     for i in ex),
        sensor_names=tuple(data.sensor_names))
    return {"embedding": embedding, "examples": examples}


def check_pool(data: EpisodeData, novel: EpisodeData | None) -> EpisodeData:
    """The novel pool of Table 3: ``novel`` (checked to share sensors and hand) or ``data``."""
    if novel is None:
        return data
    if tuple(novel.sensor_names) != tuple(data.sensor_names) or novel.hand_hash != data.hand_hash:
        raise ValueError("the novel pool was recorded with other touch sensors or another hand "
                         f"(hand {novel.hand_hash!r}, training data {data.hand_hash!r})")
    if not any(s == "novel" for s in novel.object_splits):
        raise ValueError("the novel pool has no 'novel' objects")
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


def method_row(results: dict[str, Any]) -> dict[str, Any]:
    """One row of the "methods" table of results: Tables 1 and 3 and what the run trained on."""
    ds = results.get("dataset", {})
    return {
        "table1": results["table1"],
        "table3": {p: {k: v for k, v in row.items() if k != "trials"}
                   for p, row in results["table3"].items()},
        "train_set": ds.get("object_set"),
        "n_train_objects": len(ds.get("train_objects", [])),
        "n_train_episodes": ds.get("split_sizes", {}).get("train"),
        "novel_pool": results.get("novel_pool", {}).get("name"),
        "seconds": results.get("timing_seconds", {}).get("total"),
    }


def _embedding_method(name: str) -> Callable[..., dict[str, Any]]:
    def run_method(data: EpisodeData, cfg: TrainConfig | None, out_dir: str | os.PathLike,
                   **kwargs: Any) -> dict[str, Any]:
        from darkdrawer.methods import run_method as run_embedding

        return run_embedding(name, data, cfg, out_dir, **kwargs)

    run_method.__name__ = run_method.__qualname__ = f"run_{name.replace('-', '_')}"
    run_method.__doc__ = f"Train and evaluate the embedding method {name!r} (darkdrawer.methods)."
    return run_method


# Methods by name: each takes (data, cfg, out_dir, quick, progress, **options) and returns the
# results dict; the embedding methods are defined in darkdrawer.methods.
METHODS: dict[str, Callable[..., dict[str, Any]]] = {
    "paper": run_paper,
    **{name: _embedding_method(name) for name in MODELS if name != "paper"},
}


def run(data: EpisodeData, cfg: TrainConfig | None, out_dir: str | os.PathLike, *,
        method: str = "paper", quick: bool = False, progress: bool = True,
        **kwargs: Any) -> dict[str, Any]:
    """Run the protocol of ``method`` (a key of METHODS) on ``data``; its results dict."""
    if method not in METHODS:
        raise KeyError(f"unknown method {method!r}; known: {sorted(METHODS)}")
    return METHODS[method](data, cfg, out_dir, quick=quick, progress=progress, **kwargs)
