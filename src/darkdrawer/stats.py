"""Intervals for the rates we report: Wilson's for a binomial rate, and a bootstrap over
objects for a rate averaged over objects' queries (which objects are drawn matters far more
than which queries: docs/protocol.md, "Retrieval metrics")."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile: a two-sided 95 % interval
N_BOOT = 1000  # bootstrap draws over objects
LEVEL = 0.95  # the bootstrap interval's coverage


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (low, high) of a binomial rate, ``successes`` of ``n`` (n >= 1)."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    rate, z2 = successes / n, z * z
    centre = (rate + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(rate * (1 - rate) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def object_draws(n_objects: int, n_boot: int = N_BOOT, seed: int = 0) -> np.ndarray:
    """Bootstrap draws over objects (n_boot, n_objects) int64: copies of each object drawn."""
    picks = np.random.default_rng([seed, 26]).integers(0, n_objects, size=(n_boot, n_objects))
    counts = np.zeros((n_boot, n_objects), np.int64)
    np.add.at(counts, (np.arange(n_boot)[:, None], picks), 1)
    return counts


def object_bootstrap(sums: np.ndarray, counts: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The rate in each draw (B,): objects' summed values (L,) over their query counts (L,),
    object o counted weights[b, o] times (weights (B, L))."""
    w = np.asarray(weights, dtype=np.float64)
    return w @ np.asarray(sums, np.float64) / (w @ np.asarray(counts, np.float64))


def percentile_interval(draws: np.ndarray, level: float = LEVEL) -> list[float]:
    """[low, high]: the central ``level`` of bootstrap draws (B,)."""
    tail = 100 * (1 - level) / 2
    return [float(x) for x in np.percentile(draws, [tail, 100 - tail])]
