"""The procedural object set: N seeded training shapes from shape families, plus default's novel.

Names: "procedural" (DEFAULT_COUNT train objects), "procedural:N", and "procedural:N:all", which
also draws from the families that imitate a novel object (held out by default, and warned about
when not). Object i is ``proc_<family>_<i:04d>``: its family is train_families()[i % len], its
parameters come from an RNG seeded by (SEED, i), so a set is a prefix of every larger one.
Builders work in cm; each object is then scaled so that its largest extent is its drawn size.

"procedural-val[:V]" is the validation pool for choosing settings: V shapes of the training
families with indices from VAL_START on, beyond any training set, every one of them "novel";
never the default set's novel objects (the test).
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import re
import warnings

import numpy as np

from darkdrawer.objects.default import default_object_set
from darkdrawer.objects.families import FAMILIES, Family
from darkdrawer.objects.shapes import CM
from darkdrawer.objects.types import MAX_PARTS, ObjectModel, ObjectSet, convex_hull, make_object

SEED = 20240601  # base seed; object i draws from np.random.default_rng([SEED, i])
DEFAULT_COUNT = 200  # train objects of "procedural"
MAX_COUNT = 5000  # train objects at most (names keep four digits)
VAL_START = MAX_COUNT  # index of the first validation object: no training set reaches it
MAX_VAL_COUNT = 1000
DEFAULT_VAL_COUNT = 100
SIZE_RANGE_CM = (4.5, 11.5)  # cm, largest extent drawn per object (inside the 4-12 cm contract)


def novel_families() -> frozenset[str]:
    """Family names of the default set's novel objects."""
    return frozenset(o.family for o in default_object_set().split("novel"))


def excluded_families() -> frozenset[str]:
    """Families held out of training by default: the novel objects' and those imitating them."""
    novel = novel_families()
    return novel | {f.name for f in FAMILIES if novel & set(f.resembles)}


def train_families(include_novel_families: bool = False) -> tuple[Family, ...]:
    """The families procedural train objects are drawn from, in round-robin order."""
    if include_novel_families:
        return FAMILIES
    excluded = excluded_families()
    return tuple(f for f in FAMILIES if f.name not in excluded)


# Objects kept for reuse by sets that share a prefix ("procedural:100" inside ":200"); about
# 10 kB each, so ~10 MB. The sets themselves are cached apart (_procedural_set).
OBJECT_CACHE_SIZE = 1024


@functools.lru_cache(maxsize=OBJECT_CACHE_SIZE)
def procedural_object(index: int, include_novel_families: bool = False) -> ObjectModel:
    """Train object number index (0-based), from RNG (SEED, index); size 4.5-11.5 cm."""
    if not 0 <= index < VAL_START + MAX_VAL_COUNT:
        raise ValueError(f"procedural object index must be in 0..{VAL_START + MAX_VAL_COUNT - 1}"
                         f", not {index}")
    families = train_families(include_novel_families)
    family = families[index % len(families)]
    rng = np.random.default_rng([SEED, index])
    size = rng.uniform(*SIZE_RANGE_CM)  # cm
    point_sets = [np.asarray(p, float) for p in family.build(rng, size)]
    if not 1 <= len(point_sets) <= MAX_PARTS:
        raise AssertionError(f"family {family.name} built {len(point_sets)} parts")
    scale = size * CM / float(np.ptp(np.vstack(point_sets), axis=0).max())
    return make_object(f"proc_{family.name}_{index:04d}", "train", family.name,
                        [convex_hull(p * scale) for p in point_sets])


def _check_count(count) -> int:
    """count as an int in 1..MAX_COUNT, or ValueError."""
    if isinstance(count, bool) or not isinstance(count, numbers.Integral) \
            or not 1 <= count <= MAX_COUNT:
        raise ValueError(f"procedural object count must be a whole number from 1 to {MAX_COUNT}, "
                         f"not {count!r}")
    return int(count)


@functools.lru_cache(maxsize=8)
def _procedural_set(count: int, include_novel_families: bool) -> ObjectSet:
    """The set of count train objects plus the novel ones; warns when novel families are in."""
    train = tuple(procedural_object(i, include_novel_families) for i in range(count))
    name = f"procedural:{count}" + (":all" if include_novel_families else "")
    if include_novel_families:
        warnings.warn(f"object set {name!r}: train objects include the families of novel objects "
                      f"({', '.join(sorted(excluded_families()))})", stacklevel=3)
    return ObjectSet(name, train + default_object_set().split("novel").objects)


def procedural_object_set(count: int = DEFAULT_COUNT, *,
                          include_novel_families: bool = False) -> ObjectSet:
    """count procedural train objects (4.5-11.5 cm) + default's 14 novel objects, cached."""
    return _procedural_set(_check_count(count), bool(include_novel_families))


@functools.lru_cache(maxsize=4)
def validation_object_set(count: int = DEFAULT_VAL_COUNT) -> ObjectSet:
    """The validation pool "procedural-val:count": shapes VAL_START.. of the training
    families, all "novel" (held out of every training set and disjoint from the test)."""
    if isinstance(count, bool) or not isinstance(count, numbers.Integral) \
            or not 1 <= count <= MAX_VAL_COUNT:
        raise ValueError(f"validation object count must be a whole number from 1 to "
                         f"{MAX_VAL_COUNT}, not {count!r}")
    objects = tuple(dataclasses.replace(procedural_object(VAL_START + i), split="novel")
                    for i in range(count))
    return ObjectSet(f"procedural-val:{count}", objects)


def load_validation(name: str) -> ObjectSet:
    """The set named "procedural-val" or "procedural-val:V"."""
    fields = name.split(":")
    if fields[0] != "procedural-val" or len(fields) > 2 or (
            len(fields) == 2 and not re.fullmatch(r"\d+", fields[1].strip())):
        raise ValueError(f"bad object set name {name!r}; use 'procedural-val' or "
                         "'procedural-val:V' (V validation objects)")
    return validation_object_set(int(fields[1]) if len(fields) == 2 else DEFAULT_VAL_COUNT)


def load_procedural(name: str) -> ObjectSet:
    """The set named "procedural", "procedural:N", "procedural:all" or "procedural:N:all"."""
    fields = name.split(":")
    include = len(fields) > 1 and fields[-1] == "all"
    rest = fields[1:-1] if include else fields[1:]
    if fields[0] != "procedural" or len(rest) > 1:
        raise ValueError(f"bad object set name {name!r}; use 'procedural', 'procedural:N' or "
                         "'procedural:N:all'")
    if rest and not re.fullmatch(r"[+-]?\d+", rest[0].strip()):
        raise ValueError(f"{name!r}: procedural object count must be a whole number from 1 to "
                         f"{MAX_COUNT}, not {rest[0]!r}")
    count = int(rest[0]) if rest else DEFAULT_COUNT
    return procedural_object_set(count, include_novel_families=include)
