"""Cross-modal retrieval over the whole novel gallery: image -> touch and touch -> image, the
measure of ObjectFolder's cross-sensory retrieval benchmark (Gao et al., CVPR 2023), beside
Table 3's p-way identification.

Definition. Every episode of every novel object gives one query in one modality and one gallery
item in the other; a gallery item is relevant to a query when it is of the query's object. For
a query q the whole gallery (N items) is ranked by distance to q, nearest first, ties in gallery
order. With R_q relevant items at ranks r_1 < ... < r_R,

    AP(q) = (1 / R_q) * sum_j  j / r_j        (precision at each relevant item, averaged)

and mAP is the mean of AP over all queries. Recall@K is the share of queries with at least one
relevant item among the first K. This is ObjectFolder's ``ranking_mAP``: a label matrix of
object identities, every query against every gallery item of the other modality. The query's own
episode is in the gallery (its touch for an image query) and counts as a hit, as in ObjectFolder,
which pairs each object's images with its touch: the two sides are different modalities, and the
paired item is exactly what a cross-modal method should find first. Distances are Table 3's
(squared Euclidean: the same ranking as Euclidean); ObjectFolder ranks by cosine distance, which
``metric="cosine"`` gives.

Chance: the expectation for a uniformly random ranking, exact. For R relevant among N,
E[AP] = (R - 1) / (N - 1) + H_N (N - R) / (N (N - 1)) with H_N the N-th harmonic number (from
E[AP] = (1 / R) sum_k E[rel_k * relevant among the first k] / k), and Recall@K =
1 - C(N - R, K) / C(N, K); both averaged over the queries.

Interval over object sets: the spread that matters is which objects are novel, not which queries
are asked (Table 3's spread over object sets is 0.15-0.27 against 0.5-0.8 points over queries),
so the interval is a bootstrap over objects: each draw resamples the novel objects with
replacement (a fixed seed) and averages the queries of the drawn objects, an object drawn w times
counted w times; the gallery stays the whole novel gallery, every other object a distractor. The
interval is the 2.5th and 97.5th percentile over the draws. The gallery's objects are not
resampled: copies of one object leave about 63 % distinct objects, which raises chance, and such
an interval misses its own point estimate (docs/protocol.md, "Retrieval metrics").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from darkdrawer import stats
from darkdrawer.stats import LEVEL, N_BOOT

KS = (1, 5)  # Recall@K reported
DIRECTIONS = ("image_to_touch", "touch_to_image")
METRICS = ("euclidean", "cosine")
BLOCK = 1 << 20  # distances per block of queries (bounds memory for large galleries)


def distances(queries: np.ndarray, gallery: np.ndarray, metric: str = "euclidean"
              ) -> np.ndarray:
    """Squared Euclidean distances (Q, N) float64 of queries (Q, D) to gallery items (N, D);
    with ``metric="cosine"`` those of the unit-normalised rows (the cosine distance's order)."""
    q, g = queries.astype(np.float64), gallery.astype(np.float64)
    if metric == "cosine":
        norms = [np.linalg.norm(x, axis=1, keepdims=True) for x in (q, g)]
        if any((n == 0).any() for n in norms):
            raise ValueError("cosine distance needs non-zero embeddings")
        q, g = q / norms[0], g / norms[1]
    d = (q ** 2).sum(1)[:, None] + (g ** 2).sum(1)[None, :] - 2.0 * q @ g.T
    return np.maximum(d, 0.0)


def expected_ap(r: np.ndarray, n: int) -> np.ndarray:
    """Exact expected average precision of a random ranking: r relevant (any shape) among n."""
    r = np.asarray(r, dtype=np.float64)
    if n == 1:
        return np.ones_like(r)
    harmonic = float(np.sum(1.0 / np.arange(1, n + 1)))
    return (r - 1) / (n - 1) + harmonic * (n - r) / (n * (n - 1))


def recall_chance(r: np.ndarray, n: int, k: int) -> np.ndarray:
    """Exact Recall@k of a random ranking, 1 - C(n - r, k) / C(n, k), r relevant among n."""
    r = np.asarray(r, dtype=np.int64)
    miss = np.ones(r.shape)
    for i in range(k):  # C(n-r, k) / C(n, k) as a product; zero once n - r < k
        miss *= np.clip(n - r - i, 0, None) / max(n - i, 1)
    return 1.0 - miss


def chance(query_labels: np.ndarray, gallery_labels: np.ndarray, ks: tuple[int, ...] = KS
           ) -> dict[str, float]:
    """mAP and Recall@K of a random ranking for these labels (Q,) and (N,), mean over queries."""
    q_codes, _, sizes = _codes(query_labels, gallery_labels)
    r, n = sizes[q_codes], len(gallery_labels)
    return {"map": float(expected_ap(r, n).mean()),
            **{f"recall@{k}": float(recall_chance(r, n, k).mean()) for k in ks}}


def _codes(query_labels: np.ndarray, gallery_labels: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Labels as codes 0..L-1: queries' (Q,), gallery's (N,), gallery items per code (L,)."""
    q_lab, g_lab = np.asarray(query_labels), np.asarray(gallery_labels)
    names, sizes = np.unique(g_lab, return_counts=True)
    if not np.isin(q_lab, names).all():
        raise ValueError("every query's object needs an item in the gallery: "
                         f"{sorted(set(q_lab.tolist()) - set(names.tolist()))} have none")
    return np.searchsorted(names, q_lab), np.searchsorted(names, g_lab), sizes


def per_query(queries: np.ndarray, gallery: np.ndarray, query_labels: np.ndarray,
              gallery_labels: np.ndarray, *, ks: tuple[int, ...] = KS,
              metric: str = "euclidean") -> dict[str, np.ndarray]:
    """Average precision ("ap") and a hit in the first K ("recall@K") of each query (Q,) float64,
    queries (Q, D) against the gallery (N, D), labels (Q,) and (N,)."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, not {metric!r}")
    if queries.ndim != 2 or gallery.ndim != 2 or queries.shape[1] != gallery.shape[1]:
        raise ValueError(f"queries {queries.shape} and gallery {gallery.shape} must be (Q, D) "
                         "and (N, D)")
    if not (len(queries) and len(gallery)):
        raise ValueError("retrieval needs at least one query and one gallery item")
    if not (np.isfinite(queries).all() and np.isfinite(gallery).all()):
        raise ValueError("embeddings must be finite")
    if np.shape(query_labels) != (len(queries),) or np.shape(gallery_labels) != (len(gallery),):
        raise ValueError(f"labels {np.shape(query_labels)} and {np.shape(gallery_labels)} do not "
                         f"match {len(queries)} queries and {len(gallery)} gallery items")
    q_codes, g_codes, _ = _codes(query_labels, gallery_labels)
    ap = np.zeros(len(queries))
    hits = {k: np.zeros(len(queries)) for k in ks}
    step = max(1, BLOCK // max(len(gallery), 1))  # queries per block
    rank = np.arange(1, len(gallery) + 1)
    for start in range(0, len(queries), step):
        rows = slice(start, start + step)
        order = np.argsort(distances(queries[rows], gallery, metric), axis=1, kind="stable")
        rel = g_codes[order] == q_codes[rows, None]  # (b, N): relevant, in rank order
        found = np.cumsum(rel, axis=1)  # relevant items up to each rank
        ap[rows] = (rel * found / rank).sum(axis=1) / found[:, -1]
        for k in ks:
            hits[k][rows] = rel[:, :k].any(axis=1)
    return {"ap": ap, **{f"recall@{k}": h for k, h in hits.items()}}


def bootstrap(values: np.ndarray, codes: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Mean of per-query values (Q,) of objects ``codes`` (Q,) in 0..L-1 in each draw (B,), the
    queries of object o counted weights[b, o] times (weights (B, L))."""
    n_objects = weights.shape[1]
    return stats.object_bootstrap(np.bincount(codes, weights=values, minlength=n_objects),
                                  np.bincount(codes, minlength=n_objects), weights)


def retrieval(queries: np.ndarray, gallery: np.ndarray, query_labels: np.ndarray,
              gallery_labels: np.ndarray, *, ks: tuple[int, ...] = KS, n_boot: int = N_BOOT,
              seed: int = 0, metric: str = "euclidean") -> dict[str, Any]:
    """mAP and Recall@K of queries (Q, D) against the gallery (N, D) with labels (Q,), (N,),
    their chance values and a bootstrap interval over objects (JSON-ready)."""
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    each = per_query(queries, gallery, query_labels, gallery_labels, ks=ks, metric=metric)
    got = {"map": each.pop("ap"), **each}
    codes = np.unique(np.asarray(query_labels), return_inverse=True)[1].ravel()
    weights = stats.object_draws(int(codes.max()) + 1, n_boot, seed)
    interval: dict[str, Any] = {name: stats.percentile_interval(bootstrap(v, codes, weights))
                                for name, v in got.items()}
    return {
        **{name: float(v.mean()) for name, v in got.items()},
        "chance": chance(query_labels, gallery_labels, ks),
        "interval": {**interval, "level": LEVEL, "draws": n_boot, "seed": seed,
                     "resampled": "objects"},
    }


def cross_modal(images: np.ndarray, touch: np.ndarray, labels: np.ndarray, *,
                n_boot: int = N_BOOT, seed: int = 0, metric: str = "euclidean"
                ) -> dict[str, Any]:
    """Both directions over paired embeddings: image side (N, D) and touch side (N, D) of the
    same N episodes with their objects (N,): image_to_touch, touch_to_image, the gallery."""
    if images.shape != touch.shape:
        raise ValueError(f"image {images.shape} and touch {touch.shape} embeddings must pair")
    kw = {"n_boot": n_boot, "seed": seed, "metric": metric}
    return {"image_to_touch": retrieval(images, touch, labels, labels, **kw),
            "touch_to_image": retrieval(touch, images, labels, labels, **kw),
            "gallery": {"items": len(labels), "objects": int(len(np.unique(labels)))},
            "metric": metric}


def novel_map(model, data) -> float:
    """``model``'s image-to-touch mAP, over every episode of the novel objects of ``data``
    (an EpisodeData): a float in [0, 1]."""
    novel = [i for i, split in enumerate(data.object_splits) if split == "novel"]
    rows = np.flatnonzero(np.isin(data.object, novel))
    images, touch = model.embed_query(data.image[rows]), model.embed_touch(data.touch[rows])
    found = cross_modal(images, touch, data.object[rows], n_boot=1)  # the point alone is used
    return float(found["image_to_touch"]["map"])
