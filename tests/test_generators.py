"""The random shape generators: valid convex parts, deterministic, clear of the test sources."""

import numpy as np
import pytest
import trimesh

from darkdrawer.objects import generators as gen
from darkdrawer.objects import load_object_set
from darkdrawer.objects.types import MAX_PARTS
from darkdrawer.sim import scene

SETS = {"shapes": "shapes:24", "solids": "solids:24", "blobs": "blobs:24"}
FAMILIES = pytest.mark.parametrize("family", list(SETS))


def drawn(family: str):
    """The family's set of 24, drawn when a test first asks (the generators cache it)."""
    return load_object_set(SETS[family])


@FAMILIES
def test_every_generator_draws_valid_convex_parts_of_the_set_sizes(family):
    shapes = drawn(family)
    family = gen.FAMILIES[shapes.name.partition(":")[0]]
    assert {o.family for o in shapes.objects} == {f"{family.prefix}_{name}"
                                                   for name in family.generators}
    for obj in shapes.objects:
        assert 1 <= len(obj.parts) <= MAX_PARTS
        extent = np.ptp(np.vstack([p.vertices for p in obj.parts]), axis=0).max()
        assert gen.SIZE_RANGE_CM[0] * 0.01 - 1e-9 <= extent <= gen.SIZE_RANGE_CM[1] * 0.01 + 1e-9
        for part in obj.parts:
            mesh = trimesh.Trimesh(part.vertices, part.faces)
            assert mesh.is_watertight and mesh.is_convex and mesh.volume > 0, obj.name


def test_a_unions_parts_hang_together():
    """Each part of a union touches or overlaps another: their bounding boxes meet."""
    for obj in (o for o in drawn("shapes").objects if o.family == "shape_union"):
        boxes = [(p.vertices.min(0), p.vertices.max(0)) for p in obj.parts]
        for i, (lo, hi) in enumerate(boxes):
            assert any(np.all(lo <= top + 1e-6) and np.all(low <= hi + 1e-6)
                       for j, (low, top) in enumerate(boxes) if j != i), obj.name


@FAMILIES
def test_shapes_are_seeded_and_sets_are_prefixes(family):
    shapes = drawn(family)
    family = shapes.name.partition(":")[0]
    again = gen.shapes_set.__wrapped__(24, family)  # built anew, not from the cache
    assert [o.content_hash for o in again.objects] == [o.content_hash for o in shapes.objects]
    assert load_object_set(f"{family}:8").objects == shapes.objects[:8]
    val = load_object_set(f"{family}-val:8")
    assert {o.split for o in val.objects} == {"novel"} and {o.split for o in shapes.objects} == {
        "train"}
    assert not {o.content_hash for o in val.objects} & {o.content_hash for o in shapes.objects}


def test_the_families_draw_different_shapes_and_the_registry_knows_each():
    from darkdrawer.objects import registry

    hashes = [{o.content_hash for o in f.objects} for f in map(drawn, SETS)]
    assert sum(map(len, hashes)) == len(set().union(*hashes))
    assert tuple(gen.FAMILIES) == registry.SHAPE_FAMILIES


def test_a_clusters_lumps_grow_into_each_other_and_bumps_stand_out():
    """Each lump of a cluster reaches inside another (a point of it lies in another's hull),
    so the blob is one body, as a rule creased where lumps meet (its parts fill less than
    their hull); a lump's bumps only push out (radius >= 1 everywhere, > 1.1 somewhere)."""
    from scipy.spatial import Delaunay

    rng, filled = np.random.default_rng(0), []
    for obj in (o for o in drawn("blobs").objects if o.family == "blob_cluster"):
        cells = [Delaunay(p.vertices) for p in obj.parts]
        assert len(obj.parts) >= 2
        for i, part in enumerate(obj.parts):
            assert any((cells[j].find_simplex(part.vertices) >= 0).any()
                       for j in range(len(cells)) if j != i), obj.name
        points = np.vstack([p.vertices for p in obj.parts])
        samples = rng.uniform(points.min(axis=0), points.max(axis=0), (20000, 3))
        in_parts = np.any([cell.find_simplex(samples) >= 0 for cell in cells], axis=0)
        in_hull = Delaunay(points).find_simplex(samples) >= 0
        filled.append(in_parts.sum() / in_hull.sum())
    assert np.median(filled) < 0.95  # creased: the lumps' union fills less than its hull
    plain, bumpy = gen.SPHERE, gen._lump(rng, np.ones(3))  # noqa: SLF001
    radius = np.linalg.norm(bumpy, axis=1)
    assert np.allclose(np.linalg.norm(plain, axis=1), 1) and radius.min() >= 1 - 1e-12
    assert radius.max() > 1.1


def test_solids_are_cut_exactly_into_their_parts_and_holes_are_holes():
    """A solid's parts do not reach into each other (points well inside one part lie in no
    other), and a vessel or a holed block is concave: its parts fill less than their hull."""
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(0)
    for obj in drawn("solids").objects:
        cells = [Delaunay(p.vertices) for p in obj.parts]
        for i, part in enumerate(obj.parts):
            centre = part.vertices.mean(axis=0)
            inside = rng.dirichlet(np.ones(len(part.vertices)), 200) @ part.vertices
            inside = centre + 0.95 * (inside - centre)
            for j, cell in enumerate(cells):
                assert j == i or (cell.find_simplex(inside) < 0).all(), (obj.name, i, j)
        if obj.family in ("solid_vessel", "solid_holed"):
            volume = sum(trimesh.Trimesh(p.vertices, p.faces).volume for p in obj.parts)
            hull = trimesh.Trimesh(np.vstack([p.vertices for p in obj.parts])).convex_hull
            assert volume < 0.97 * hull.volume, obj.name


def test_no_shape_is_a_test_objects():
    novel = {o.content_hash for o in load_object_set("default").objects}
    assert not novel & {o.content_hash for o in sum((drawn(f).objects for f in SETS), ())}


def test_a_shape_is_explored_like_any_object():
    first = drawn("shapes").objects[0]
    model = scene.build_model(first)
    assert model.ngeom > len(first.parts)


def test_bad_shape_set_names_fail_clearly():
    for bad in ("shapes:0", "shapes:x", f"shapes:{gen.MAX_COUNT + 1}", "shapes-val:0",
                "solids:0", "solids-val:x", "blobs:0", "blobs-val:x"):
        with pytest.raises(ValueError, match="whole number"):
            load_object_set(bad)


def test_sets_join_with_a_plus():
    from darkdrawer.objects import registry

    shapes = drawn("shapes")
    joined = load_object_set("procedural:4+shapes:4")
    proc = load_object_set("procedural:4")
    assert joined.names == proc.names + shapes.names[:4]  # procedural's novel objects included
    assert load_object_set("default+default").names == load_object_set("default").names
    other = shapes.objects[1].__class__(**{**shapes.objects[1].__dict__,
                                           "name": shapes.objects[0].name})
    with pytest.raises(ValueError, match="two objects named"):
        registry.union_of([shapes, shapes.__class__("x", (other,))], "x")
