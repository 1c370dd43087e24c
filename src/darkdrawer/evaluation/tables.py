"""The tables' machinery: Table 3's k-nearest-neighbour identification of novel objects from
templates, per-object accuracies, and Table 1's image-only baseline.

How Table 3 draws objects and templates: the paper says "We generate a subset of held-out
objects as well as three haptics templates per object. We then classify 1 query image ...
For each trial, we classify 5000 query images following the above procedure." We read that
as a new subset of p objects and new templates for every query (``draw="query"``, the
default); the paper's standard deviations (0.5-0.8 points) are those of 5000 independent
queries, sqrt(a(1-a)/5000), which supports that reading. ``draw="trial"`` keeps one subset
and one set of templates for all queries of a trial; its spread then measures how hard the
drawn subsets are and is much larger.

Each row's ``interval`` is a bootstrap over the target objects (stats.object_draws: the
novel objects asked for, resampled with replacement, each drawn object's queries counted as
often as it was drawn; the distractors stay drawn from the whole pool), the 95 % interval
over object sets that docs/protocol.md gives for retrieval.
"""

from __future__ import annotations

import numpy as np

from darkdrawer import stats
from darkdrawer.methods.protocol import PAPER_P
from darkdrawer.progress import progress_bar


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
        asked = np.zeros(len(counts))  # queries per target object, over all trials
        hits = {name: np.zeros(len(counts)) for name in spaces}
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
                wanted = objects[r, target]
                asked += np.bincount(wanted, minlength=len(counts))
                for name, (t_feat, q_feat) in spaces.items():
                    dist = _sq_dist(t_feat[t_rows], q_feat[q_rows][:, None, :])[:, 0, :]
                    right = _knn_vote(dist, labels, k) == target
                    correct[name] += int(right.sum())
                    hits[name] += np.bincount(wanted, weights=right, minlength=len(counts))
            for name in scores:
                scores[name].append(correct[name] / n_queries)
        seen = asked > 0  # the objects asked for (all but with few trials of draw="trial")
        weights = stats.object_draws(int(seen.sum()), stats.N_BOOT, seed)
        interval = {name: stats.percentile_interval(
            stats.object_bootstrap(h[seen], asked[seen], weights)) for name, h in hits.items()}
        results[str(p)] = {
            **{name: [float(np.mean(v)), float(np.std(v))] for name, v in scores.items()},
            "chance": 1.0 / p,
            "trials": {name: [float(x) for x in v] for name, v in scores.items()},
            "per_object": {name: [float(x / a) if a else None  # None: no query asked for it
                                  for x, a in zip(h, asked, strict=True)]
                           for name, h in hits.items()},
            "interval": {**interval, "level": stats.LEVEL, "draws": stats.N_BOOT,
                         "resampled": "target objects"},
        }
    return results


def per_class_accuracy(guesses: np.ndarray, labels: np.ndarray,
                       names: list[str]) -> dict[str, float | None]:
    """Accuracy of guesses (n,) against labels (n,) in 0..K-1, per class: name -> accuracy
    (None for a class without examples)."""
    total = np.bincount(labels, minlength=len(names))
    right = np.bincount(labels, weights=guesses == labels, minlength=len(names))
    return {n: float(r / t) if t else None for n, r, t in zip(names, right, total, strict=True)}


def nearest_image_classes(train_images: np.ndarray, train_labels: np.ndarray,
                          images: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Image-only baseline: the class (n,) of the nearest training image (pixel L2) of each
    image (n, 64, 64) uint8 among training images (m, 64, 64) with labels (m,)."""
    train = train_images.reshape(len(train_images), -1).astype(np.float32)
    norms = (train ** 2).sum(1)
    out = []
    for i in range(0, len(images), chunk):
        x = images[i:i + chunk].reshape(-1, train.shape[1]).astype(np.float32)
        out.append(np.asarray(train_labels)[(norms[None] - 2.0 * x @ train.T).argmin(1)])
    return np.concatenate(out) if out else np.zeros(0, np.int64)
