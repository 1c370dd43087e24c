"""Shapes nobody designed: random generators beyond the hand-written families.

Three families of generators, each with its sets: "shapes:N" holds N training shapes of the
first, "shapes-val:V" V validation shapes (all "novel"; indices from VAL_START on, beyond any
training set), "solids:N" / "solids-val:V" those of the second and "blobs:N" / "blobs-val:V"
those of the third. Shape i of a family comes from its generator i % len with an RNG seeded
by (SEED, i) ("shapes"), (SEED, 1, i) ("solids") or (SEED, 2, i) ("blobs"), so a set is a
prefix of every larger one; each is scaled so that its largest
extent is its drawn size (4.5-11.5 cm, as the procedural set). Every part is convex (its hull),
so every shape is a union of valid convex parts by construction. The "shapes" generators:

- ``union``: 2 to 6 primitives (boxes, ellipsoids, cylinders, cones, convex superquadrics),
  each of random proportions, placed so that each touches or overlaps one placed before it,
  turned at random: multi-part shapes with no family's structure;
- ``superquadric``: one superellipsoid with random semi-axes and exponents (0.2-2: from
  box-like through ellipsoidal to diamond-like, convex for every exponent in that range);
- ``plate``: a thin flat part (a random convex polygon, 4-10% as thick as wide), alone or
  with one or two lugs or ribs on it;
- ``rods``: 2 to 4 thin rods (capsules) joined end to end or crossing, bent at random.

The "solids" generators (concave bodies, cut into convex parts exactly):

- ``lathe``: a surface of revolution of a random profile (3 to 7 radii up its height), one
  frustum per profile segment;
- ``vessel``: a hollow revolved wall (a cavity: a cup, a bowl, or without a floor a tube
  with a hole through it), as convex wall segments;
- ``extrusion``: a random star-shaped (in general concave) polygon extruded, thin to thick,
  one prism per triangle from its centre;
- ``holed``: a block with a hole cut through it (a CSG difference), rectangular or round and
  anywhere inside it, as the convex pieces around the hole.

The "blobs" generators (noise-displaced bodies):

- ``lump``: one ellipsoid pushed out by 2 to 5 smooth random bumps (its hull: convex, lumpy);
- ``cluster``: 2 to 5 such lumps grown into each other, creased where they meet.

None of them is drawn from a test source (the default set, pybullet's meshes), and no shape
equals a default novel object's (tests/test_generators.py checks the geometry hashes).
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import re
from collections.abc import Callable

import numpy as np

from darkdrawer.objects.shapes import CM, box, chain, ellipsoid, nut, prism, ring, shell, stack
from darkdrawer.objects.types import MAX_PARTS, ObjectModel, ObjectSet, convex_hull, make_object

SEED = 20261217  # shape i draws from np.random.default_rng([SEED, i])
MAX_COUNT = 20_000  # training shapes at most (names keep five digits)
VAL_START = MAX_COUNT  # the first validation shape: no training set reaches it
MAX_VAL_COUNT = 1000
SIZE_RANGE_CM = (4.5, 11.5)  # cm, largest extent drawn per shape (inside the 4-12 cm contract)
EXPONENTS = (0.2, 2.0)  # a superquadric's exponents: convex throughout
OVERLAP = 0.3  # how far (a fraction of its depth) a union's new part reaches into its anchor

Generator = Callable[[np.random.Generator], list[np.ndarray]]


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (3, 3)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def superquadric(radii, e1: float, e2: float, n: int = 12) -> np.ndarray:
    """Points ((n - 2) * n + 2, 3) on a superellipsoid of semi-axes ``radii`` (3,), exponents
    e1 (in latitude) and e2 (in longitude): n - 2 rings of n points, and the two poles."""
    eta = np.linspace(-np.pi / 2, np.pi / 2, n)[1:-1, None]  # the poles apart: one point each
    omega = np.linspace(-np.pi, np.pi, n, endpoint=False)[None, :]
    f = lambda w, e: np.sign(w) * np.abs(w) ** e  # noqa: E731
    x = f(np.cos(eta), e1) * f(np.cos(omega), e2)
    y = f(np.cos(eta), e1) * f(np.sin(omega), e2)
    z = np.broadcast_to(f(np.sin(eta), e1), x.shape)
    rings = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    return np.vstack([rings, [[0, 0, -1], [0, 0, 1]]]) * radii


def _primitive(rng: np.random.Generator) -> np.ndarray:
    """One convex primitive of random kind and proportions, about the origin, size ~1: (N, 3)."""
    a = rng.uniform(0.15, 1.0, 3)
    kind = rng.integers(5)
    if kind == 0:
        return box(a)
    if kind == 1:
        return ellipsoid(a / 2)
    if kind == 2:  # cylinder
        return np.vstack([ring(a[0] / 2, z, 16) * [1, a[1] / a[0], 1]
                          for z in (-a[2] / 2, a[2] / 2)])
    if kind == 3:  # cone or frustum
        top = rng.uniform(0.0, 0.6) * a[0] / 2
        return np.vstack([ring(a[0] / 2, -a[2] / 2, 16), ring(max(top, 1e-3), a[2] / 2, 16)])
    return superquadric(a / 2, *rng.uniform(*EXPONENTS, 2))


def _place(rng: np.random.Generator, parts: list[np.ndarray], part: np.ndarray) -> np.ndarray:
    """``part`` turned at random and moved so that it touches or overlaps one of ``parts``."""
    part = part @ _rotation(rng).T
    anchor = parts[rng.integers(len(parts))]
    centre = anchor.mean(axis=0)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    # the part's near side OVERLAP of its depth inside the anchor's far side along direction
    reach = ((anchor - centre) @ direction).max() + (1 - OVERLAP) * (part @ -direction).max()
    return part + centre + direction * reach


def union(rng: np.random.Generator) -> list[np.ndarray]:
    """2 to 6 random primitives, each touching one placed before it."""
    parts = [_primitive(rng) @ _rotation(rng).T]
    for _ in range(int(rng.integers(1, 6))):
        parts.append(_place(rng, parts, _primitive(rng)))
    return parts


def one_superquadric(rng: np.random.Generator) -> list[np.ndarray]:
    """A single superellipsoid: random semi-axes (1 : 0.2-1 : 0.2-1) and exponents."""
    radii = rng.permutation([1.0, *rng.uniform(0.2, 1.0, 2)])
    return [superquadric(radii, *rng.uniform(*EXPONENTS, 2), n=16)]


def plate(rng: np.random.Generator) -> list[np.ndarray]:
    """A thin convex polygon (4-10 % as thick as wide), with 0 to 2 lugs or ribs on it."""
    k = int(rng.integers(3, 9))
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    radii = rng.uniform(0.6, 1.0, k)
    poly = np.column_stack([radii * np.cos(angles), radii * np.sin(angles) * rng.uniform(0.3, 1)])
    thick = rng.uniform(0.04, 0.1) * 2
    parts = [np.vstack([np.column_stack([poly, np.full(k, z)]) for z in (0.0, thick)])]
    for _ in range(int(rng.integers(0, 3))):
        size = rng.uniform([0.1, 0.1, 0.1], [0.8, 0.25, 0.6])
        centre = [*(poly[rng.integers(k)] * rng.uniform(0, 0.7)), thick + size[2] / 2]
        parts.append(box(size) @ _yaw(rng.uniform(0, np.pi)).T + centre)  # standing on it
    return parts


def _yaw(angle: float) -> np.ndarray:
    """The rotation matrix (3, 3) by ``angle`` (rad) about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rods(rng: np.random.Generator) -> list[np.ndarray]:
    """2 to 4 thin capsules joined at random angles: a bent wire, a cross or a tripod."""
    points = [np.zeros(3)]
    direction = rng.normal(size=3)
    for _ in range(int(rng.integers(2, 5))):
        direction = direction / np.linalg.norm(direction) + rng.normal(scale=0.7, size=3)
        points.append(points[-1] + direction / np.linalg.norm(direction) * rng.uniform(0.5, 1))
    return chain(np.array(points), rng.uniform(0.05, 0.15))


GENERATORS: dict[str, Generator] = {"union": union, "superquadric": one_superquadric,
                                    "plate": plate, "rods": rods}


def lathe(rng: np.random.Generator) -> list[np.ndarray]:
    """A surface of revolution: 3 to 7 radii (0.2-1) up a height of 0.4-2.5, one frustum a
    segment."""
    k = int(rng.integers(3, 8))
    z = np.sort(rng.uniform(0, 1, k))
    z = (z - z[0]) / max(z[-1] - z[0], 1e-9) * rng.uniform(0.4, 2.5)  # from 0 to the height
    return stack(list(zip(z, rng.uniform(0.2, 1.0, k), strict=True)), 16)


def vessel(rng: np.random.Generator) -> list[np.ndarray]:
    """A hollow revolved wall (radius 1 at the bottom, 0.5-1.5 at the top, 8-20 % thick), with
    a floor (a cup or a bowl) or without (a tube with a hole through)."""
    height, top, thick = rng.uniform(0.3, 2.0), rng.uniform(0.5, 1.5), rng.uniform(0.08, 0.2)
    parts = shell((0.0, 1.0), (height, top), thick, n=8)
    if rng.uniform() < 0.7:  # the floor: the octagon inside the wall's eight segments
        parts.append(np.vstack([ring(1.0 - thick, z, 8) for z in (0.0, thick)]))
    return parts


def extrusion(rng: np.random.Generator) -> list[np.ndarray]:
    """A random star-shaped polygon (5-9 corners at radii 0.3-1) extruded 0.1-1.5 thick, one
    prism per triangle from the centre, turned at random."""
    k = int(rng.integers(5, 10))  # corners about evenly round: no gap of half a turn
    angles = (np.arange(k) + rng.uniform(-0.35, 0.35, k)) * 2 * np.pi / k
    corners = np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(0.3, 1.0, (k, 1))
    thick = rng.uniform(0.1, 1.5)
    turn = _rotation(rng)
    return [prism([(0.0, 0.0), corners[i], corners[(i + 1) % k]], 0.0, thick) @ turn.T
            for i in range(k)]


def holed(rng: np.random.Generator) -> list[np.ndarray]:
    """A block (1 x 0.4-1 x 0.2-1) with a hole through it along z: rectangular (the four
    pieces around it) or round (eight pieces of a cylinder around a round hole)."""
    if rng.uniform() < 0.5:
        w, d, h = 1.0, *rng.uniform([0.4, 0.2], [1.0, 1.0])
        hw, hd = rng.uniform(0.2, 0.7) * w, rng.uniform(0.2, 0.7) * d
        cx = rng.uniform(-(w - hw) / 2 + 0.05, (w - hw) / 2 - 0.05)
        cy = rng.uniform(-(d - hd) / 2 + 0.05, (d - hd) / 2 - 0.05)
        x0, x1, y0, y1 = cx - hw / 2, cx + hw / 2, cy - hd / 2, cy + hd / 2
        pieces = [((-w / 2, x0), (-d / 2, d / 2)), ((x1, w / 2), (-d / 2, d / 2)),
                  ((x0, x1), (-d / 2, y0)), ((x0, x1), (y1, d / 2))]
        return [box([b - a, t - u, h], [(a + b) / 2, (u + t) / 2, 0.0])
                for (a, b), (u, t) in pieces]
    hole, height = rng.uniform(0.2, 0.7), rng.uniform(0.2, 1.2)
    return nut(1.0, hole, height, sides=8)


SOLIDS: dict[str, Generator] = {"lathe": lathe, "vessel": vessel, "extrusion": extrusion,
                                "holed": holed}

SPHERE = ellipsoid((1.0, 1.0, 1.0))  # unit directions (162, 3): a lump's mesh before its bumps


def _lump(rng: np.random.Generator, radii) -> np.ndarray:
    """An ellipsoid of semi-axes ``radii`` (3,) pushed out along its directions by 2 to 5
    smooth random bumps (each 0.1-0.6 of the radius high, 0.3-0.8 rad wide): (162, 3)."""
    k = int(rng.integers(2, 6))
    tops = rng.normal(size=(k, 3))
    tops /= np.linalg.norm(tops, axis=1, keepdims=True)
    height, width = rng.uniform(0.1, 0.6, k), rng.uniform(0.3, 0.8, k)
    reach = np.linalg.norm(SPHERE[:, None] - tops[None], axis=2) / width  # (162, k)
    return SPHERE * (1 + (height * np.exp(-reach ** 2)).sum(axis=1))[:, None] * radii


def lump(rng: np.random.Generator) -> list[np.ndarray]:
    """One lumpy body: an ellipsoid (1 : 0.4-1 : 0.4-1) with random bumps, turned at random."""
    radii = rng.permutation([1.0, *rng.uniform(0.4, 1.0, 2)])
    return [_lump(rng, radii) @ _rotation(rng).T]


def cluster(rng: np.random.Generator) -> list[np.ndarray]:
    """2 to 5 lumps (semi-axes 0.3-0.8) grown into each other: each centred 60-100 % of the
    way from a placed lump's centre to a point on its surface, so the blob has creases."""
    parts = [_lump(rng, rng.uniform(0.3, 0.8, 3)) @ _rotation(rng).T]
    for _ in range(int(rng.integers(1, 5))):
        anchor = parts[rng.integers(len(parts))]
        centre = anchor.mean(axis=0)
        centre = centre + (anchor[rng.integers(len(anchor))] - centre) * rng.uniform(0.6, 1.0)
        parts.append(_lump(rng, rng.uniform(0.3, 0.8, 3)) @ _rotation(rng).T + centre)
    return parts


BLOBS: dict[str, Generator] = {"lump": lump, "cluster": cluster}


@dataclasses.dataclass(frozen=True)
class Family:
    """A family of generators: its sets' name, its shapes' name prefix, its seed's key."""

    name: str
    prefix: str
    generators: dict[str, Generator]
    key: tuple[int, ...]  # shape i draws from np.random.default_rng([SEED, *key, i])


FAMILIES = {f.name: f for f in (Family("shapes", "shape", GENERATORS, ()),
                                Family("solids", "solid", SOLIDS, (1,)),
                                Family("blobs", "blob", BLOBS, (2,)))}


@functools.lru_cache(maxsize=1024)
def generated_shape(index: int, family: str = "shapes") -> ObjectModel:
    """Shape number ``index`` (0-based; VAL_START on: validation) of ``family`` (FAMILIES),
    from RNG (SEED, *its key, index)."""
    if not 0 <= index < VAL_START + MAX_VAL_COUNT:
        raise ValueError(f"shape index must be in 0..{VAL_START + MAX_VAL_COUNT - 1}, "
                         f"not {index}")
    fam = FAMILIES[family]
    name, generate = list(fam.generators.items())[index % len(fam.generators)]
    rng = np.random.default_rng([SEED, *fam.key, index])
    size = rng.uniform(*SIZE_RANGE_CM)  # cm
    point_sets = [np.asarray(p, float) for p in generate(rng)][:MAX_PARTS]
    scale = size * CM / float(np.ptp(np.vstack(point_sets), axis=0).max())
    return make_object(f"{fam.prefix}_{name}_{index:05d}", "train", f"{fam.prefix}_{name}",
                       [convex_hull(p * scale) for p in point_sets])


def _count(text: str, name: str, most: int) -> int:
    if not re.fullmatch(r"\d+", text.strip()) or not 1 <= int(text) <= most:
        raise ValueError(f"{name!r}: the shape count must be a whole number from 1 to {most}, "
                         f"not {text!r}")
    return int(text)


@functools.lru_cache(maxsize=8)
def shapes_set(count: int, family: str = "shapes") -> ObjectSet:
    """"shapes:count" (or "solids:count"): the first ``count`` training shapes of ``family``."""
    if isinstance(count, bool) or not isinstance(count, numbers.Integral):
        raise ValueError(f"shape count must be a whole number, not {count!r}")
    return ObjectSet(f"{family}:{count}", tuple(generated_shape(i, family) for i in range(count)))


@functools.lru_cache(maxsize=4)
def shapes_validation_set(count: int, family: str = "shapes") -> ObjectSet:
    """"shapes-val:count" (or "solids-val:count"): validation shapes VAL_START.., all
    "novel"."""
    return ObjectSet(f"{family}-val:{count}", tuple(
        dataclasses.replace(generated_shape(VAL_START + i, family), split="novel")
        for i in range(count)))


def load_shapes(name: str) -> ObjectSet:
    """The set named "FAMILY:N" or "FAMILY-val:V", FAMILY one of FAMILIES (shapes, solids,
    blobs)."""
    head, _, tail = name.partition(":")
    family, val = head.removesuffix("-val"), head.endswith("-val")
    if family in FAMILIES and tail:
        if val:
            return shapes_validation_set(_count(tail, name, MAX_VAL_COUNT), family)
        return shapes_set(_count(tail, name, MAX_COUNT), family)
    raise ValueError(f"bad object set name {name!r}; use "
                     + ", ".join(f"'{f}:N', '{f}-val:V'" for f in FAMILIES))
