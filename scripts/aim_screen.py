"""The free mode's aims screened without training (docs/selection-log.md, "The free drawer's
levers"): raw touch 1-NN, leave-one-out, over 40 shapes x 5 free-scene explorations of
procedural-val, one process per aim.

    python scripts/aim_screen.py [centre felt hand]
"""

import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

SHAPES, PER, BINS = 40, 5, 25  # validation shapes, explorations of each, time bins


def explore(aim: str) -> tuple[str, np.ndarray, float]:
    """Every exploration with ``aim``: (aim, touch (SHAPES * PER, T, 19) N, seconds)."""
    from darkdrawer.drawer.episodes import draw_placement, free_episode
    from darkdrawer.objects import load_object_set

    objects = load_object_set("procedural-val").objects[:SHAPES]
    start = time.perf_counter()
    touch = [free_episode(o, *draw_placement(np.random.default_rng([7, i, e])), aim=aim)[0]
             for i, o in enumerate(objects) for e in range(PER)]
    return aim, np.stack(touch), time.perf_counter() - start


def one_nn(features: np.ndarray) -> float:
    """Leave-one-out 1-NN accuracy of ``features`` (SHAPES * PER, F), PER rows per shape."""
    labels = np.repeat(np.arange(SHAPES), PER)
    d = ((features[:, None] - features[None]) ** 2).sum(-1)
    np.fill_diagonal(d, np.inf)
    return float((labels[d.argmin(1)] == labels).mean())


def main(aims: list[str]) -> None:
    with ProcessPoolExecutor(min(2, len(aims))) as ex:
        for aim, touch, seconds in ex.map(explore, aims):
            n, t, s = touch.shape
            binned = np.log1p(touch[:, :t - t % BINS].reshape(n, BINS, -1, s).mean(2))
            print(f"{aim}: binned 1-NN {one_nn(binned.reshape(n, -1)):.3f}, mean-touch 1-NN "
                  f"{one_nn(np.log1p(touch.mean(1))):.3f} ({seconds:.0f} s)", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["centre", "felt"])
