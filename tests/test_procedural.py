"""The procedural object set: determinism, prefixes, held-out families, limits, MuJoCo, names."""

import re
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from darkdrawer import objects  # importing darkdrawer chooses MUJOCO_GL first
from darkdrawer.objects import ObjectSet, load_object_set, procedural

N = 150


def _clear_caches():
    procedural.procedural_object.cache_clear()
    procedural._procedural_set.cache_clear()


def _hash(obj: objects.ObjectModel) -> str:
    return ObjectSet("one", (obj,)).content_hash()


@pytest.fixture(scope="module")
def big():
    _clear_caches()
    return load_object_set(f"procedural:{N}")


@pytest.fixture(scope="module")
def with_novel_families():
    _clear_caches()
    with pytest.warns(UserWarning, match="include the families of novel objects"):
        return load_object_set("procedural:52:all")


def test_deterministic():
    first = procedural.procedural_object_set(40)
    _clear_caches()
    again = procedural.procedural_object_set(40)
    assert again is not first and again.objects[0] is not first.objects[0]
    assert again.content_hash() == first.content_hash()
    assert procedural.procedural_object_set(40) is again  # cached


def test_prefix_of_larger_sets(big):
    _clear_caches()  # rebuild from scratch, so equal objects are not just the cached ones
    small = load_object_set("procedural:60")
    assert small.split("train").names == big.split("train").names[:60]
    for a, b in zip(small.split("train"), big.split("train"), strict=False):
        assert _hash(a) == _hash(b), a.name


def test_train_plus_default_novel(big):
    default = objects.default_object_set()
    assert big.name == f"procedural:{N}"
    assert len(big.split("train")) == N and len(big.split("novel")) == 14
    assert big.split("novel").names == default.split("novel").names
    for a, b in zip(big.split("novel"), default.split("novel"), strict=True):
        assert _hash(a) == _hash(b) and a.family == b.family, a.name
    assert len(set(big.names)) == len(big)
    for i, obj in enumerate(big.split("train")):
        assert obj.name == f"proc_{obj.family}_{i:04d}"
    assert len({_hash(o) for o in big.split("train")}) == N  # all distinct


def test_default_name_and_registry():
    s = load_object_set("procedural")
    assert s.name == f"procedural:{procedural.DEFAULT_COUNT}"
    assert len(s.split("train")) == procedural.DEFAULT_COUNT
    assert load_object_set(f"procedural:{procedural.DEFAULT_COUNT}") is s
    assert load_object_set(s.name) is s  # the name a dataset records loads the same set
    assert "procedural" in objects.OBJECT_SETS


def test_novel_families_held_out_by_default(big):
    default = objects.default_object_set()
    novel = {o.family for o in default.split("novel")}
    excluded = procedural.excluded_families()
    assert novel <= excluded
    # families that imitate a novel object under another name are held out too
    assert {"cylinder", "cube", "l_shape", "nut", "curved_tube", "slab"} <= excluded
    allowed = procedural.train_families()
    assert {f.name for f in allowed} == {  # the 13 training families of docs/task.md
        "block", "ellipsoid", "cone", "cup", "mug", "bottle", "torus", "dumbbell", "hammer",
        "t_shape", "u_shape", "prism", "stack"}
    train_default = {o.family for o in default.split("train")}
    for fam in procedural.FAMILIES:
        assert set(fam.resembles) <= {o.family for o in default}, fam.name
    for fam in allowed:
        assert fam.name not in excluded and set(fam.resembles) <= train_default, fam.name
    used = {o.family for o in big.split("train")}
    assert used == {f.name for f in allowed}
    assert not used & excluded


@pytest.mark.filterwarnings("ignore:object set 'procedural.200.all'")
def test_include_option_allows_novel_families(with_novel_families):
    s = with_novel_families
    assert s.name == "procedural:52:all"
    assert len(s.split("train")) == 52 and s.split("novel").names == \
        objects.default_object_set().split("novel").names
    used = {o.family for o in s.split("train")}
    assert used == {f.name for f in procedural.FAMILIES}
    assert used & procedural.excluded_families()
    assert procedural.procedural_object_set(52, include_novel_families=True) is s
    assert load_object_set("procedural:all").name == f"procedural:{procedural.DEFAULT_COUNT}:all"


def _check(obj: objects.ObjectModel) -> None:
    lo, hi = (x / 100 for x in procedural.SIZE_RANGE_CM)  # the size drawn: inside 4-12 cm
    assert lo <= obj.size <= hi, (obj.name, obj.size)
    assert 1 <= len(obj.parts) <= objects.MAX_PARTS, obj.name
    hulls = []
    for p in obj.parts:
        assert p.vertices.dtype == np.float64 and p.faces.dtype == np.int32
        assert 4 <= len(p.vertices) <= objects.MAX_PART_VERTS, obj.name
        assert np.isfinite(p.vertices).all()
        mesh = trimesh.Trimesh(p.vertices, p.faces, process=False)
        assert mesh.volume > objects.MIN_PART_VOLUME, obj.name
        # convex: every vertex on or behind every face's plane (the faces turned outwards)
        behind = np.einsum("fvk,fk->fv", p.vertices[None] - p.vertices[p.faces[:, 0]][:, None],
                           mesh.face_normals)
        assert behind.max() < 1e-9, obj.name
        hulls.append(mesh)
    vols = np.array([h.volume for h in hulls])
    centre = vols @ np.array([h.center_mass for h in hulls]) / vols.sum()
    assert np.linalg.norm(centre) < 1e-6, obj.name  # centred like the default objects


def test_parts_within_limits_and_sizes(big, with_novel_families):
    for obj in big.split("train"):
        _check(obj)
    for obj in with_novel_families.split("train"):
        _check(obj)
    sizes = [o.size for o in big.split("train")]
    # the whole range is used: 4.62 to 11.49 cm measured over these 150, of 4.5 to 11.5 drawn
    assert min(sizes) < 0.047 and max(sizes) > 0.113


def test_sample_compiles_in_mujoco(big, with_novel_families):
    import mujoco  # after darkdrawer, so that MUJOCO_GL is already chosen

    n_allowed = len(procedural.train_families())
    sample = list(big.objects[:n_allowed]) + list(with_novel_families.objects[n_allowed:26])
    spec = mujoco.MjSpec()
    for i, obj in enumerate(sample):
        body = spec.worldbody.add_body(name=obj.name, pos=[0.2 * i, 0, 0.1])
        body.add_freejoint()
        for j, p in enumerate(obj.parts):
            spec.add_mesh(name=f"{obj.name}_{j}", uservert=p.vertices.flatten().tolist(),
                          userface=p.faces.flatten().tolist())
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{obj.name}_{j}")
    model = spec.compile()
    assert model.ngeom == sum(len(o.parts) for o in sample) and model.nbody == len(sample) + 1
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 20)
    assert np.isfinite(data.qpos).all()


@pytest.mark.parametrize("name", ["procedural:0", "procedural:-3", "procedural:2.5",
                                  "procedural:abc", "procedural:", "procedural:5001",
                                  "procedural:1e3"])
def test_bad_count_in_name(name):
    with pytest.raises(ValueError, match="whole number from 1 to 5000"):
        load_object_set(name)


@pytest.mark.parametrize("name", ["procedural:5:x", "procedural:1:2", "procedural:all:5"])
def test_bad_name(name):
    with pytest.raises(ValueError, match=re.escape("'procedural:N:all'")):
        load_object_set(name)


@pytest.mark.parametrize("count", [0, -1, 2.5, "3", True, None, procedural.MAX_COUNT + 1])
def test_bad_count_argument(count):
    with pytest.raises(ValueError, match="whole number from 1 to 5000"):
        procedural.procedural_object_set(count)


def test_numpy_count_and_procedural_not_imported_by_objects():
    assert procedural.procedural_object_set(np.int64(3)).name == "procedural:3"
    code = ("import darkdrawer.objects, sys; "
            "print('darkdrawer.objects.procedural' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
