"""Table 3's kNN identification and the drawer's nearest-embedding choice on hand-built
embeddings: perfect features give exactly 1.0, features that carry nothing give chance (1/p)
within its binomial 99.9 % interval, and one known confusion gives the accuracy derived below.

Why the synthetic stores cannot stand in here: their objects differ in brightness, so an
encoder that reads pixels alone passes any floor set on them. These features are built by hand,
so the value each table must give is known before it runs.
"""

import numpy as np
import pytest
from scipy import stats

from darkdrawer.drawer.identify import choose
from darkdrawer.evaluation.tables import table3

N_TRIALS, N_QUERIES = 4, 5000
DRAWS = N_TRIALS * N_QUERIES  # queries per p, each an independent draw
PS = (2, 3, 5)
LEVEL = 0.999


def binomial_interval(n: int, q: float) -> tuple[float, float]:
    """The central 99.9 % interval of the accuracy of ``n`` independent draws that are right
    with probability ``q`` (Binomial(n, q) / n), computed here with scipy's quantiles."""
    lo, hi = stats.binom.interval(LEVEL, n, q)
    return lo / n, hi / n


def one_hot(objects: np.ndarray, n: int) -> np.ndarray:
    """Perfect features (M, n): episode e's row is the one-hot vector of its object."""
    return np.eye(n)[objects]


def run(space: tuple[np.ndarray, np.ndarray], counts: np.ndarray, **kwargs) -> dict:
    """Table 3 of one space ("s"), on PS with DRAWS queries each."""
    return table3({"s": space}, counts, ps=PS, n_trials=N_TRIALS, n_queries=N_QUERIES,
                  progress=False, **kwargs)


@pytest.mark.parametrize("draw", ["query", "trial"])
def test_perfect_features_identify_every_query(draw):
    counts = np.array([4, 7, 5, 9, 6, 8])  # unequal episode counts: offsets must line up
    feat = one_hot(np.repeat(np.arange(len(counts)), counts), len(counts))
    for p, row in run((feat, feat), counts, draw=draw).items():
        assert row["s"] == [1.0, 0.0] and row["trials"]["s"] == [1.0] * N_TRIALS, p
        per_object = row["per_object"]["s"]  # None where no query asked for the object
        assert set(per_object) <= {1.0, None} and (draw == "trial" or None not in per_object)


def test_features_that_carry_nothing_are_at_chance():
    """Every template and query in one point: every distance ties, the three nearest are the
    first slot's templates (stable order), so the guess is slot 0 and a query is right exactly
    when its target slot, drawn uniformly and afresh per query, is 0: Binomial(DRAWS, 1/p)."""
    counts = np.full(8, 10)
    same = np.zeros((counts.sum(), 4))
    for p, row in run((same, same), counts).items():
        lo, hi = binomial_interval(DRAWS, 1 / int(p))
        assert lo <= row["s"][0] <= hi and row["chance"] == 1 / int(p), (p, row["s"], lo, hi)


def test_random_features_are_at_chance():
    """Templates and queries drawn independently of their objects. Given the features a query
    is right with a probability that differs from 1/p by the features' luck; with 8000
    episodes that is small beside the binomial spread (measured over 20 feature seeds: the
    accuracies' z-scores against Binomial(DRAWS, 1/p) had sd 0.76-0.99 for p = 2, 3, 5, and
    1.3-1.7 with 400 episodes), so the binomial 99.9 % interval holds."""
    rng = np.random.default_rng(7)
    counts = np.full(20, 400)
    space = (rng.normal(size=(counts.sum(), 8)), rng.normal(size=(counts.sum(), 8)))
    for p, row in run(space, counts).items():
        lo, hi = binomial_interval(DRAWS, 1 / int(p))
        assert lo <= row["s"][0] <= hi, (p, row["s"], lo, hi)


def test_two_objects_that_coincide_are_confused_at_the_derived_rate():
    """Objects 0 and 1 share one embedding, the other N - 2 are one-hot apart.

    A query fails only when both 0 and 1 are among the p drawn (probability
    p(p-1) / (N(N-1))) and its target is whichever of the two sits in the later slot: their
    six templates tie at distance 0, the three nearest are the earlier slot's (stable order),
    and the target slot is drawn uniformly and independently of the objects, so it is that
    later slot with probability 1/p. Error rate (p-1) / (N(N-1)); each query an independent
    draw, so the accuracy is Binomial(DRAWS, 1 - (p-1)/(N(N-1))) / DRAWS. The separated
    objects are never mistaken: exactly 1.0 each.
    """
    n = 8
    counts = np.full(n, 10)
    objects = np.repeat(np.arange(n), counts)
    feat = one_hot(np.where(objects == 1, 0, objects), n)
    for p, row in run((feat, feat), counts).items():
        rate = 1 - (int(p) - 1) / (n * (n - 1))
        lo, hi = binomial_interval(DRAWS, rate)
        assert lo <= row["s"][0] <= hi < 1.0, (p, row["s"], lo, hi)
        assert row["per_object"]["s"][2:] == [1.0] * (n - 2)
        assert max(row["per_object"]["s"][:2]) < 1.0


def test_the_interval_resamples_the_target_objects():
    """Perfect features: every object set scores 1, the interval is [1, 1]. Objects 5-9 share
    one embedding, 0-4 are apart: a target among 5-9 is right at p = 2 with probability
    1 - (4/9)(1/2), the others always, so which objects are drawn moves the score (the bootstrap's
    sd, over Binomial(10, 1/2) confusable objects: 0.035) far more than which queries are asked
    (the trials' spread): the interval holds the point and is many times wider than that spread."""
    n, counts = 10, np.full(10, 20)
    objects = np.repeat(np.arange(n), counts)
    perfect = one_hot(objects, n)
    for row in run((perfect, perfect), counts).values():
        assert row["interval"]["s"] == [1.0, 1.0]
        assert row["interval"]["level"] == 0.95 and row["interval"]["resampled"] == "target objects"
    merged = one_hot(np.minimum(objects, 5), n)
    row = run((merged, merged), counts)["2"]
    (low, high), (acc, spread) = row["interval"]["s"], row["s"]
    assert acc == pytest.approx(1 - 0.5 * (4 / 9) / 2, abs=0.01)
    assert low < acc < high and 0.09 < high - low < 0.3 and high - low > 20 * spread


def test_each_space_is_scored_on_the_same_draws_alone():
    """Spaces in one call (raw and embedded, say) see the same draws and do not mix: each
    space's row equals that space run alone, the perfect one 1.0 beside the blind one."""
    counts = np.full(6, 8)
    perfect = one_hot(np.repeat(np.arange(6), counts), 6)
    blind = np.zeros_like(perfect)
    both = table3({"raw": (perfect, perfect), "embedded": (blind, blind)}, counts, ps=PS,
                  n_trials=2, n_queries=300, progress=False)
    for name, feat in (("raw", perfect), ("embedded", blind)):
        alone = table3({name: (feat, feat)}, counts, ps=PS, n_trials=2, n_queries=300,
                       progress=False)
        for p in alone:
            assert alone[p][name] == both[p][name]
            assert alone[p]["per_object"][name] == both[p]["per_object"][name]
    assert all(both[p]["raw"][0] == 1.0 > both[p]["embedded"][0] for p in both)


class CodeIdentifier:
    """Hand-built embeddings: an image shows object ``image[0, 0]``, whose query embedding is
    its code (K, 19); explored touch embeds as its average over the steps."""

    def __init__(self, codes: np.ndarray):
        self.codes = codes

    def embed_query(self, images: np.ndarray) -> np.ndarray:
        return self.codes[images[:, 0, 0]]

    def embed_touch(self, touch: np.ndarray) -> np.ndarray:
        return touch.mean(axis=1)


def explore(codes: np.ndarray, objects: np.ndarray, steps: int = 4) -> np.ndarray:
    """Touch (p, steps, 19) whose step average is each object's code: code +- 1 by step."""
    swing = np.where(np.arange(steps) % 2, 1.0, -1.0)[None, :, None]
    return (codes[objects][:, None, :] + swing).astype(np.float32)


def image(obj: int) -> np.ndarray:
    """A query image (64, 64) uint8 that shows object ``obj`` to CodeIdentifier."""
    return np.full((64, 64), obj, np.uint8)


CODES = 10.0 * np.eye(19)[:12]  # 12 objects, one-hot 10 N apart


def drawer_accuracy(query_of, p: int, trials: int, seed: int) -> float:
    """Share of ``trials`` drawers of p of CODES' objects where choose() finds the target;
    the query image shows ``query_of(rng, target, objects)``."""
    rng = np.random.default_rng(seed)
    ident, right = CodeIdentifier(CODES), 0
    for _ in range(trials):
        objects = rng.choice(len(CODES), p, replace=False)
        target = int(rng.integers(p))
        chosen, dist = choose(ident, image(query_of(rng, objects[target], objects)),
                              explore(CODES, objects))
        right += chosen == target
    return right / trials


@pytest.mark.parametrize("p", [2, 3, 6])
def test_the_drawer_finds_every_target_with_perfect_embeddings(p):
    assert drawer_accuracy(lambda rng, target, objects: target, p, 500, seed=p) == 1.0


@pytest.mark.parametrize("p", [2, 3, 6])
def test_the_drawer_is_at_chance_when_the_query_shows_a_random_object(p):
    """The query shows an object drawn uniformly from all 12, whatever the target: the choice
    is then independent of the target's compartment, drawn uniformly, so each trial is right
    with probability 1/p exactly: Binomial(2000, 1/p)."""
    acc = drawer_accuracy(lambda rng, target, objects: int(rng.integers(len(CODES))), p, 2000,
                          seed=10 + p)
    lo, hi = binomial_interval(2000, 1 / p)
    assert lo <= acc <= hi, (p, acc, lo, hi)


def test_a_tie_goes_to_the_compartment_explored_first():
    """Objects 0 and 1 feel the same (one code), the rest apart. choose() takes np.argmin of
    the distances, so a tie goes to the first explored: over every target of a drawer of all
    p = 12 objects, the one explored second of the pair is lost: exactly (p-1)/p right."""
    codes = CODES.copy()
    codes[1] = codes[0]
    ident = CodeIdentifier(codes)
    for order in (np.arange(12), np.r_[1, 0, 2:12], np.r_[2:7, 1, 7:12, 0]):
        touch = explore(codes, order)
        chosen = [choose(ident, image(int(obj)), touch)[0] for obj in order]
        first, lost = sorted(int(np.flatnonzero(order == obj)[0]) for obj in (0, 1))
        expected = list(range(12))
        expected[lost] = first
        assert chosen == expected  # 11 of 12 right
