"""Cross-modal retrieval (evaluation.retrieval) on hand-built embeddings: perfect, random, a case
worked by hand, exact chance, the interval over objects, both directions, refusals."""

import itertools
import math

import numpy as np
import pytest

from darkdrawer import stats
from darkdrawer.evaluation import retrieval as rt


def slow_ap(queries, gallery, query_labels, gallery_labels):
    """The reference: rank the gallery for each query, average the precision at each hit."""
    aps = []
    for q, label in zip(queries, query_labels, strict=True):
        dist = [float(((q - g) ** 2).sum()) for g in gallery]
        hits, precisions = 0, []
        for rank, i in enumerate(sorted(range(len(gallery)), key=dist.__getitem__), start=1):
            if gallery_labels[i] == label:
                hits += 1
                precisions.append(hits / rank)
        aps.append(sum(precisions) / len(precisions))
    return np.array(aps)


def test_perfect_embeddings_score_one_both_ways():
    labels = np.repeat(np.arange(5), [3, 4, 5, 6, 7])
    onehot = np.eye(5)[labels]  # every item at its object's corner: same object, distance 0
    out = rt.cross_modal(onehot, onehot * 2, labels)
    for d in rt.DIRECTIONS:
        for metric in ("map", "recall@1", "recall@5"):
            assert out[d][metric] == 1.0
            assert out[d]["interval"][metric] == [1.0, 1.0]
    assert out["gallery"] == {"items": 25, "objects": 5}


def test_a_case_worked_by_hand():
    # 3 objects x 2 items on a line; touch (the gallery) at 0, 4 | 1, 5 | 9, 10
    labels = np.array([0, 0, 1, 1, 2, 2])
    touch = np.array([0.0, 4.0, 1.0, 5.0, 9.0, 10.0])[:, None]
    image = np.array([0.2, 4.2, 0.6, 6.8, 4.6, 9.6])[:, None]
    # nearest first (object of each ranked item), the ranks r_j of the query's object's items and
    # AP = mean over j of j / r_j:
    # q=0.2 (obj 0): 0 1 0 1 2 2  ranks 1, 3  AP = (1 + 2/3) / 2 = 5/6
    # q=4.2 (obj 0): 0 1 1 0 2 2  ranks 1, 4  AP = (1 + 2/4) / 2 = 3/4
    # q=0.6 (obj 1): 1 0 0 1 2 2  ranks 1, 4  AP = 3/4
    # q=6.8 (obj 1): 1 2 0 2 1 0  ranks 1, 5  AP = (1 + 2/5) / 2 = 7/10
    # q=4.6 (obj 2): 1 0 1 2 0 2  ranks 4, 6  AP = (1/4 + 2/6) / 2 = 7/24
    # q=9.6 (obj 2): 2 2 1 0 1 0  ranks 1, 2  AP = 1
    want = np.array([5 / 6, 3 / 4, 3 / 4, 7 / 10, 7 / 24, 1.0])
    each = rt.per_query(image, touch, labels, labels)
    assert each["ap"] == pytest.approx(want, abs=1e-12)
    assert each["recall@1"].tolist() == [1, 1, 1, 1, 0, 1]  # obj 2's q=4.6 first hits at 4
    assert each["recall@5"].tolist() == [1] * 6
    out = rt.retrieval(image, touch, labels, labels)
    assert out["map"] == pytest.approx(173 / 240, abs=1e-12)  # (100+90+90+84+35+120)/720
    assert out["recall@1"] == pytest.approx(5 / 6)
    # the other direction is the same function with the sides swapped
    both = rt.cross_modal(image, touch, labels)
    assert both["image_to_touch"] == out
    assert both["touch_to_image"] == rt.retrieval(touch, image, labels, labels)
    assert rt.cross_modal(touch, image, labels)["touch_to_image"] == out


@pytest.mark.parametrize(("n", "r"), [(6, 1), (6, 2), (7, 3), (5, 5)])
def test_chance_is_the_exact_expectation_over_every_ranking(n, r):
    # every placement of r relevant items among n ranks, equally likely
    aps, hit1, hit5 = [], [], []
    for ranks in itertools.combinations(range(1, n + 1), r):
        aps.append(np.mean([j / rank for j, rank in enumerate(ranks, start=1)]))
        hit1.append(ranks[0] <= 1)
        hit5.append(ranks[0] <= 5)
    assert rt.expected_ap(r, n) == pytest.approx(np.mean(aps), abs=1e-12)
    assert rt.recall_chance(r, n, 1) == pytest.approx(np.mean(hit1), abs=1e-12)
    assert rt.recall_chance(r, n, 5) == pytest.approx(np.mean(hit5), abs=1e-12)
    assert rt.recall_chance(r, n, 5) == pytest.approx(1 - math.comb(n - r, 5) / math.comb(n, 5))


@pytest.mark.parametrize("direction", rt.DIRECTIONS)
def test_random_embeddings_score_chance(direction):
    # gallery items orthonormal (one-hot), queries Gaussian: a query ranks the gallery by its own
    # coordinates, so every query's ranking is uniform and independent of the others'
    counts = np.array([20, 30, 40, 50, 60] * 2)
    labels = np.repeat(np.arange(len(counts)), counts)
    n = len(labels)  # 400
    rng = np.random.default_rng(3)
    onehot, noise = np.eye(n), rng.normal(size=(n, n))
    image, touch = (noise, onehot) if direction == "image_to_touch" else (onehot, noise)
    out = rt.cross_modal(image, touch, labels)[direction]
    queries = noise
    each = rt.per_query(queries, onehot, labels, labels)
    assert each["ap"] == pytest.approx(slow_ap(queries, onehot, labels, labels), abs=1e-12)
    assert out["chance"] == rt.chance(labels, labels)
    r = counts[labels]
    assert out["chance"]["map"] == pytest.approx(rt.expected_ap(r, n).mean())
    # independent queries: the mean is within 4 standard errors of its expectation, the error
    # of AP from the spread of the 400 APs, of a hit from the exact p(1 - p) of each query
    # (measured at this seed: 0.4, 2.1 and 0.6 errors off for mAP, R@1 and R@5)
    assert abs(out["map"] - out["chance"]["map"]) < 4 * each["ap"].std() / math.sqrt(n)
    for k in (1, 5):
        p = rt.recall_chance(r, n, k)
        error = math.sqrt((p * (1 - p)).sum()) / n
        assert abs(out[f"recall@{k}"] - out["chance"][f"recall@{k}"]) < 4 * error
    # chance itself: mAP ~ R/N plus the head's share; R@1 = mean R/N exactly
    assert out["chance"]["recall@1"] == pytest.approx((r / n).mean())


def test_the_interval_brackets_the_point_and_is_fixed_by_its_seed():
    counts = np.array([6, 8, 10, 12, 9, 7, 11, 5])
    labels = np.repeat(np.arange(len(counts)), counts)
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(len(counts), 4))
    image = centres[labels] + rng.normal(size=(len(labels), 4))
    touch = centres[labels] + rng.normal(size=(len(labels), 4))
    out = rt.retrieval(image, touch, labels, labels, n_boot=500, seed=4)
    for metric in ("map", "recall@1", "recall@5"):
        low, high = out["interval"][metric]
        assert low < out[metric] < high
    assert out["interval"]["draws"] == 500 and out["interval"]["level"] == 0.95
    assert rt.retrieval(image, touch, labels, labels, n_boot=500, seed=4) == out
    assert rt.retrieval(image, touch, labels, labels, n_boot=500, seed=5) != out


def test_a_draw_counts_each_object_as_often_as_it_was_drawn():
    draws = stats.object_draws(6, n_boot=50, seed=1)
    assert draws.shape == (50, 6) and (draws.sum(axis=1) == 6).all()
    assert (stats.object_draws(6, n_boot=50, seed=1) == draws).all()
    values = np.array([0.1, 0.5, 0.2, 0.9, 0.4, 0.3, 0.8])
    codes = np.array([0, 0, 1, 2, 2, 2, 3])
    weights = np.array([[2, 0, 1, 1], [0, 4, 0, 0]])
    # the queries of object o repeated weights[o] times, then averaged
    want = [np.mean([0.1, 0.5, 0.1, 0.5, 0.9, 0.4, 0.3, 0.8]), 0.2]
    assert rt.bootstrap(values, codes, weights) == pytest.approx(want, abs=1e-12)


def test_cosine_ranks_the_normalised_rows():
    rng = np.random.default_rng(2)
    labels = np.repeat(np.arange(4), 5)
    a, b = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    unit = [x / np.linalg.norm(x, axis=1, keepdims=True) for x in (a, b)]
    scaled = b * rng.uniform(0.1, 10, size=(20, 1))
    cosine = rt.per_query(a, scaled, labels, labels, metric="cosine")
    assert cosine["ap"] == pytest.approx(rt.per_query(*unit, labels, labels)["ap"], abs=1e-12)
    assert not np.allclose(rt.per_query(a, scaled, labels, labels)["ap"], cosine["ap"])


def test_bad_input_is_refused():
    x, labels = np.zeros((4, 2)), np.array([0, 0, 1, 1])
    with pytest.raises(ValueError, match="labels"):
        rt.per_query(x, x, labels[:3], labels)
    with pytest.raises(ValueError, match=r"\[2\] have none"):
        rt.per_query(x, x, np.array([0, 0, 1, 2]), labels)
    with pytest.raises(ValueError, match="finite"):
        rt.per_query(np.full((4, 2), np.nan), x, labels, labels)
    with pytest.raises(ValueError, match=r"\(Q, D\)"):
        rt.per_query(x, np.zeros((4, 3)), labels, labels)
    with pytest.raises(ValueError, match="metric"):
        rt.per_query(x, x, labels, labels, metric="manhattan")
    with pytest.raises(ValueError, match="non-zero"):
        rt.per_query(x, x, labels, labels, metric="cosine")
    with pytest.raises(ValueError, match="at least one query"):
        rt.per_query(x[:0], x, labels[:0], labels)
    with pytest.raises(ValueError, match="n_boot"):
        rt.retrieval(x, x, labels, labels, n_boot=0)
    with pytest.raises(ValueError, match="pair"):
        rt.cross_modal(x, np.zeros((3, 2)), labels)
