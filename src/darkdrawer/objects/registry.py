"""The one registry of object sets, picked by name: load_object_set(name, **options)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from darkdrawer.objects.default import default_object_set
from darkdrawer.objects.meshes import TARGET_SIZE, check_folder_options, load_folder_set
from darkdrawer.objects.types import ObjectSet


def _procedural_set(name: str = "procedural") -> ObjectSet:
    """The set "procedural[:N][:all]"; its module is imported on first use, not with objects."""
    from darkdrawer.objects.procedural import load_procedural  # one way: it never imports this

    return load_procedural(name)


def _validation_set(name: str = "procedural-val") -> ObjectSet:
    """The validation pool "procedural-val[:V]" (procedural shapes beyond any training set)."""
    from darkdrawer.objects.procedural import load_validation

    return load_validation(name)


SHAPE_FAMILIES = ("shapes", "solids", "blobs")  # generators.FAMILIES, named without importing it
SHAPE_PREFIXES = tuple(f"{f}{val}:" for f in SHAPE_FAMILIES for val in ("", "-val"))


def _shapes_set(name: str) -> ObjectSet:
    """"shapes:N", "solids:N", "blobs:N" or their "-val:V" sets: the random generators'
    shapes (generators.py)."""
    from darkdrawer.objects.generators import load_shapes

    return load_shapes(name)


def _same_size_default() -> ObjectSet:
    """The default set with every object scaled to one largest extent, TARGET_SIZE (8 cm):
    neither an image's area nor a touch's extent alone gives an object away."""
    return default_object_set().same_size(TARGET_SIZE, "default:same-size")


# Builtin sets by name; a factory takes no arguments. "procedural:N[:all]" and "folder:PATH"
# take their parameters from the name, below.
OBJECT_SETS: dict[str, Callable[..., ObjectSet]] = {"default": default_object_set,
                                                    "default:same-size": _same_size_default,
                                                    "procedural": _procedural_set,
                                                    "procedural-val": _validation_set}
FOLDER_PREFIX = "folder:"


def union_of(sets: list[ObjectSet], name: str) -> ObjectSet:
    """The objects of ``sets`` in order, each name once ("A+B": e.g. procedural:600+shapes:600);
    a clear ValueError for one name with two geometries."""
    seen: dict[str, object] = {}
    for obj in (o for s in sets for o in s.objects):
        if obj.name in seen and seen[obj.name].content_hash != obj.content_hash:
            raise ValueError(f"object set {name!r}: two objects named {obj.name!r}")
        seen.setdefault(obj.name, obj)
    return ObjectSet(name, tuple(seen.values()))


def load_object_set(name: str = "default", *, on_error: str = "raise", decompose: str = "auto",
                    cache_dir: Path | None = None, target_size: float = TARGET_SIZE,
                    split: str = "novel", up: str = "auto",
                    workers: int | None = None) -> ObjectSet:
    """Object set by name: "default", "procedural[:N][:all]", "shapes:N", "solids:N",
    "blobs:N", "folder:PATH", or several joined by "+" (union_of) (target_size m; coacd in
    ``workers`` processes, None: all cores)."""
    check_folder_options(on_error=on_error, decompose=decompose, split=split, up=up)
    if "+" in name and not name.startswith(FOLDER_PREFIX):
        return union_of([load_object_set(part) for part in name.split("+")], name)
    if name in OBJECT_SETS:
        return OBJECT_SETS[name]()
    if name.startswith("procedural:"):
        return _procedural_set(name)
    if name.startswith("procedural-val:"):
        return _validation_set(name)
    if name.startswith(SHAPE_PREFIXES):
        return _shapes_set(name)
    if not name.startswith(FOLDER_PREFIX):
        raise ValueError(f"unknown object set {name!r}; valid: "
                         f"{', '.join(map(repr, OBJECT_SETS))}, 'procedural:N[:all]', "
                         "'procedural-val:V', "
                         + "".join(f"'{prefix}{'V' if '-val' in prefix else 'N'}', "
                                   for prefix in SHAPE_PREFIXES) + "'folder:PATH'")
    if not name[len(FOLDER_PREFIX):].strip():
        raise ValueError(f"'{FOLDER_PREFIX}' needs a path: {FOLDER_PREFIX}PATH, e.g. "
                         f"{FOLDER_PREFIX}./meshes")
    return load_folder_set(Path(name[len(FOLDER_PREFIX):]), name=name, on_error=on_error,
                           decompose=decompose, cache_dir=cache_dir, target_size=target_size,
                           split=split, up=up, workers=workers)
