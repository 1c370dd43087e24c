"""The built-in default set: 25 household objects (4-12 cm) built in code, 11 train, 14 novel."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from darkdrawer.objects.shapes import (
    CM,
    arc,
    box,
    chain,
    egg,
    ellipsoid,
    nut,
    rev,
    shell,
    stack,
    star,
)
from darkdrawer.objects.types import ObjectSet, convex_hull, make_object

# Fixed split of the default set: 11 train objects, the other 14 are novel.
DEFAULT_TRAIN = ("mug", "bottle", "box", "ball", "cone", "torus", "hammer", "cup", "dumbbell",
                 "t_shape", "egg")

_BANANA = arc((0, -8.0, 0), 8.0, np.linspace(52, 128, 6), plane="xy")
_BANANA_R = np.array([0.7, 1.3, 1.7, 1.7, 1.3, 0.7])
_REMOTE_END = rev([(0, 2.2), (1.2, 2.2), (1.8, 1.8)])  # the remote is the hull of two of these

# name -> builder of its convex parts (cm); each object is its own family.
# pts[:, ::-1] swaps x and z: a body of revolution built about z then lies along x.
_DEFAULT_BUILDERS: dict[str, Callable[[], list[np.ndarray]]] = {
    "mug": lambda: [*shell((0, 4.0), (9.0, 4.0), 0.5), rev([(0, 3.6), (0.6, 3.6)]),
                    *chain(arc((4.0, 0, 4.5), 2.8, [-90, -30, 30, 90]), 0.6)],
    "bottle": lambda: [*stack([(0, 2.6), (7.5, 2.6), (9.5, 1.1), (11.2, 1.1)]),
                       rev([(10.8, 1.3), (11.8, 1.3)])],
    "bowl": lambda: [*shell((0, 3.0), (4.5, 5.5), 0.5), rev([(0, 2.8), (0.6, 2.8)])],
    "can": lambda: [rev([(0, 3.0), (0.4, 3.4), (7.6, 3.4), (8.0, 3.1)])],
    "box": lambda: [box((11.5, 8.5, 3.0))],
    "cube": lambda: [box((4.5, 4.5, 4.5))],
    "ball": lambda: [ellipsoid([3.5] * 3)],
    "cone": lambda: [rev([(0, 3.5), (9.0, 0)])],
    "torus": lambda: chain(arc((0, 0, 0), 3.2, np.arange(0, 361, 45), plane="xy"), 1.3),
    "banana": lambda: chain(_BANANA + np.outer(_BANANA_R, [0, 0, 1]), _BANANA_R),
    "hammer": lambda: [*chain([(-5.6, 0, 0.75), (2.8, 0, 0.75)], [0.75, 0.65]),
                       box((2.2, 6.5, 2.2), (4.0, 0, 1.1))],
    "wine_glass": lambda: [rev([(0, 3.0), (0.3, 3.0), (0.6, 0.6)]),
                           rev([(0.5, 0.45), (5.2, 0.45)]),
                           rev([(5.0, 0.6), (6.5, 3.0), (8.0, 3.8), (10.0, 3.6)])],
    "cup": lambda: [*shell((0, 2.6), (8.0, 4.0), 0.4), rev([(0, 2.4), (0.5, 2.4)])],
    "pyramid": lambda: [[(x, y, 0) for x in (-4, 4) for y in (-4, 4)] + [(0, 0, 6.0)]],
    "cylinder_lying": lambda: [rev([(-5.5, 2.0), (5.5, 2.0)])[:, ::-1]],
    "teapot": lambda: [ellipsoid([3.8, 3.8, 3.0], (0, 0, 3.0)), rev([(5.8, 1.4), (6.4, 0.6)]),
                       ellipsoid([0.6] * 3, (0, 0, 6.7), 1),
                       *chain([(3.0, 0, 2.2), (5.4, 0, 4.8)], [1.0, 0.45]),
                       *chain(arc((-3.6, 0, 3.2), 1.7, [270, 210, 150, 90]), 0.5)],
    "bell": lambda: [*stack([(0, 4.4), (0.8, 3.9), (2.5, 2.9), (5.0, 2.3), (6.3, 1.9)]),
                     rev([(6.3, 1.9), (7.0, 1.3), (7.4, 0)]),
                     *chain([(0, 0, 7.2), (0, 0, 9.0)], 0.45), ellipsoid([0.9] * 3, (0, 0, 9.6))],
    "dumbbell": lambda: [rev(p)[:, ::-1] for p in ([(3.0, 2.4), (4.8, 2.4)],
                                                      [(-4.8, 2.4), (-3.0, 2.4)])]
                        + chain([(-3.2, 0, 0), (3.2, 0, 0)], 0.6),
    "l_bracket": lambda: [box((8, 3, 1), (0, 0, 0.5)), box((1, 3, 6), (-3.5, 0, 3))],
    "t_shape": lambda: [box((9, 2.4, 3), (0, 3.3, 1.5)), box((2.4, 6, 3), (0, -0.9, 1.5))],
    "star": lambda: star(4.5, 1.9, 2.0),
    "hex_nut": lambda: nut(3.3, 1.5, 2.8),
    "vase": lambda: [rev([(0, 2.4), (1.5, 3.3), (4.0, 3.5), (6.5, 3.0), (8.5, 1.5)]),
                     rev([(8.5, 1.5), (10.5, 1.2)]), rev([(10.5, 1.2), (11.5, 2.0)])],
    "egg": lambda: [egg(3.3, 2.3, 2.2)],
    "remote": lambda: [np.vstack([_REMOTE_END + [3.2, 0, 0], _REMOTE_END - [3.2, 0, 0]])],
}


@functools.lru_cache(maxsize=1)
def default_object_set() -> ObjectSet:
    """The built-in 25-object set (sizes 4-12 cm), deterministic, built in code and cached."""
    objects = tuple(
        make_object(name, "train" if name in DEFAULT_TRAIN else "novel", name,
                    [convex_hull(np.asarray(p, float) * CM) for p in build()])
        for name, build in _DEFAULT_BUILDERS.items())
    return ObjectSet("default", objects)
