"""Object sets: the default set's contract, folder loading, caching and bad meshes."""

import dataclasses
import hashlib
import importlib.util
import itertools

import numpy as np
import pytest
import trimesh

from darkdrawer import objects  # importing darkdrawer chooses MUJOCO_GL before mujoco
from darkdrawer.objects import MeshError, load_mesh_file, load_object_set, meshes


@pytest.fixture(scope="module")
def default():
    return load_object_set("default")


def _centroid(obj: objects.ObjectModel) -> np.ndarray:
    hulls = [trimesh.Trimesh(p.vertices, p.faces) for p in obj.parts]
    vols = np.array([h.volume for h in hulls])
    return vols @ np.array([h.center_mass for h in hulls]) / vols.sum()


def _check_parts(obj: objects.ObjectModel) -> None:
    assert 1 <= len(obj.parts) <= objects.MAX_PARTS, obj.name
    for p in obj.parts:
        assert p.vertices.dtype == np.float64 and p.vertices.shape[1] == 3
        assert p.faces.dtype == np.int32 and p.faces.shape[1] == 3
        assert 4 <= len(p.vertices) <= objects.MAX_PART_VERTS, obj.name
        assert np.isfinite(p.vertices).all()
        mesh = trimesh.Trimesh(p.vertices, p.faces, process=False)
        assert mesh.volume > objects.MIN_PART_VOLUME, obj.name
        # convex: the part is its own hull (same volume)
        assert mesh.convex_hull.volume == pytest.approx(mesh.volume, rel=1e-6), obj.name


def _compile(objs):
    import mujoco  # after darkdrawer, so that MUJOCO_GL is already chosen

    spec = mujoco.MjSpec()
    for i, obj in enumerate(objs):
        body = spec.worldbody.add_body(name=obj.name, pos=[0.2 * i, 0, 0.1])
        body.add_freejoint()
        for j, p in enumerate(obj.parts):
            mesh_name = f"{obj.name}_{j}"
            spec.add_mesh(name=mesh_name, uservert=p.vertices.flatten().tolist(),
                          userface=p.faces.flatten().tolist())
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name)
    return spec.compile()


def test_default_set_contract(default):
    assert len(default.objects) == 25
    assert len(set(default.names)) == 25
    assert len(default.split("train").objects) == 11
    assert len(default.split("novel").objects) == 14
    assert sorted(default.split("train").names) == sorted(objects.DEFAULT_TRAIN)
    assert len(default.split("all").objects) == 25
    for obj in default.objects:  # 4.5 (cube) to 11.8 cm (bottle), inside the 4-12 cm contract
        assert 0.04 <= obj.size <= 0.12, (obj.name, obj.size)
        assert np.linalg.norm(_centroid(obj)) < 1e-6, obj.name
        assert obj.family == obj.name  # each default object is its own family
        _check_parts(obj)


def test_default_set_deterministic(default):
    objects.default_object_set.cache_clear()
    again = objects.default_object_set()
    assert again is not default
    assert again.content_hash() == default.content_hash()
    assert load_object_set("default") is again  # cached
    # the set as datasets record it: this changes only when a default object does
    assert default.content_hash() == (
        "65f0956eb5d526279a54bd43d07a158f6acd89d42c7b1d36a373f1cd7acc126b")
    # of the content, vertices rounded to 1 um: a vertex moved 2 um changes it, 1 nm does not
    mug = default["mug"]

    def moved(dx: float) -> str:
        vertices = mug.parts[0].vertices.copy()
        vertices[0, 0] += dx
        part = dataclasses.replace(mug.parts[0], vertices=vertices)
        obj = dataclasses.replace(mug, parts=(part, *mug.parts[1:]))
        return objects.ObjectSet("one", (obj,)).content_hash()

    assert moved(1e-9) == moved(0.0) != moved(2e-6)


def test_default_objects_distinct(default):
    for a, b in itertools.combinations(default.objects, 2):
        same_extent = np.abs(np.sort(a.extent) - np.sort(b.extent)).max() < 0.005
        assert not (same_extent and len(a.parts) == len(b.parts)), (a.name, b.name)


def test_default_objects_compile_in_mujoco(default):
    model = _compile(default.objects)
    assert model.ngeom == sum(len(o.parts) for o in default.objects)
    assert model.nmesh == model.ngeom


def test_set_api(default):
    mug = default["mug"]
    assert mug.split == "train" and mug.family == "mug"
    assert mug.extent.shape == (3,) and mug.size == pytest.approx(mug.extent.max())
    with pytest.raises(KeyError, match="available: mug"):
        default["spoon"]
    with pytest.raises(ValueError, match="'train', 'novel' or 'all'"):
        default.split("test")
    rows = default.describe()
    assert rows[0].keys() == {"name", "split", "family", "size_m", "extent_m", "parts"}
    assert rows[0]["parts"] == len(mug.parts) and len(rows[0]["extent_m"]) == 3
    assert default.split("train").content_hash() != default.content_hash()
    with pytest.raises(ValueError, match="folder:PATH"):
        load_object_set("shapenet")
    with pytest.raises(ValueError, match="on_error"):
        load_object_set("default", on_error="ignore")
    assert "default" in objects.OBJECT_SETS


# --- folders -----------------------------------------------------------------------------

def _two_part_obj(path):
    a = trimesh.creation.box((1.0, 1.0, 1.0))
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    b.apply_translation([2.0, 0, 0])
    trimesh.Scene({"body": a, "knob": b}).export(path)


@pytest.fixture
def mesh_folder(tmp_path):
    root = tmp_path / "meshes"
    root.mkdir()
    _two_part_obj(root / "twopart.obj")
    trimesh.creation.cylinder(radius=10.0, height=30.0).export(root / "post_01.stl")  # mm-ish
    sub = root / "widget"
    (sub / "models").mkdir(parents=True)
    trimesh.creation.box((0.2, 0.1, 0.05)).export(sub / "models" / "a.stl")
    b = trimesh.creation.box((0.05, 0.05, 0.1))
    b.apply_translation([0.1, 0, 0.05])
    b.export(sub / "models" / "b.ply")
    (root / "notes.txt").write_text("not a mesh")
    return root


def test_load_folder(mesh_folder, tmp_path):
    cache = tmp_path / "cache"
    s = load_object_set(f"folder:{mesh_folder}", cache_dir=cache)
    assert s.name == f"folder:{mesh_folder}"
    assert s.names == ["post_01", "twopart", "widget"]
    assert [len(o.parts) for o in s.objects] == [1, 2, 2]
    assert {o.split for o in s.objects} == {"novel"}
    assert s["post_01"].family == "post"
    for obj in s.objects:
        assert obj.size == pytest.approx(objects.TARGET_SIZE, rel=1e-6)
        assert np.linalg.norm(_centroid(obj)) < 1e-6
        _check_parts(obj)
    _compile(s.objects)
    assert len(list(cache.glob("*.npz"))) == 4  # one per mesh file
    assert not list(cache.glob("*.tmp"))
    # the entry's name, as every release since v3 has written it: caches made before stay valid
    key = hashlib.sha256((mesh_folder / "post_01.stl").read_bytes() + (
        f"|auto-coacd{importlib.util.find_spec('coacd') is not None}|{objects.MAX_PART_VERTS}"
        f"|v{meshes.CACHE_VERSION}").encode())
    assert (cache / f"{key.hexdigest()}.npz").is_file()

    small = load_object_set(f"folder:{mesh_folder}", cache_dir=cache, target_size=0.05,
                            split="train")
    assert small["twopart"].size == pytest.approx(0.05)
    assert small.split("train").names == s.names


def test_folder_cache_hit(mesh_folder, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    first = load_object_set(f"folder:{mesh_folder}", cache_dir=cache)
    stamps = {p: p.stat().st_mtime_ns for p in cache.glob("*.npz")}

    def fail(*args, **kwargs):
        raise AssertionError("mesh was processed again instead of read from the cache")

    monkeypatch.setattr(meshes, "load_mesh_file", fail)
    second = load_object_set(f"folder:{mesh_folder}", cache_dir=cache)
    assert second.content_hash() == first.content_hash()
    assert {p: p.stat().st_mtime_ns for p in cache.glob("*.npz")} == stamps
    monkeypatch.setenv("DARKDRAWER_CACHE", str(tmp_path / "env"))
    with pytest.raises(AssertionError, match="processed again"):
        load_object_set(f"folder:{mesh_folder}")  # another cache: nothing cached there yet


def test_obj_keeps_its_parts(tmp_path):
    _two_part_obj(tmp_path / "m.obj")
    assert len(load_mesh_file(tmp_path / "m.obj")) == 2


def _concave_meshes(root, names=("frame", "triangle", "donut")):
    """Small concave meshes in root: coacd splits each into 3-4 parts in 0.4-0.5 s of CPU."""
    shapes = {"frame": trimesh.creation.annulus(r_min=0.75, r_max=1.0, height=0.3, sections=4),
              "triangle": trimesh.creation.annulus(r_min=0.8, r_max=1.0, height=0.3, sections=3),
              "donut": trimesh.creation.torus(1.0, 0.3, major_sections=4, minor_sections=3)}
    root.mkdir(exist_ok=True)
    for name in names:
        shapes[name].export(root / f"{name}.stl")
    return root


def _same_parts(a: objects.ObjectModel, b: objects.ObjectModel) -> None:
    assert len(a.parts) == len(b.parts), a.name
    for p, q in zip(a.parts, b.parts, strict=True):
        np.testing.assert_array_equal(p.vertices, q.vertices)
        np.testing.assert_array_equal(p.faces, q.faces)


@pytest.mark.heavy
def test_parallel_decomposition_equals_serial(tmp_path, capsys):
    pytest.importorskip("coacd")
    root = _concave_meshes(tmp_path / "m")
    trimesh.creation.box((1, 2, 3)).export(root / "box.stl")  # convex: no coacd
    serial = load_object_set(f"folder:{root}", cache_dir=tmp_path / "c1", workers=1)
    capsys.readouterr()
    parallel = load_object_set(f"folder:{root}", cache_dir=tmp_path / "c2", workers=2)
    log = capsys.readouterr().err
    assert parallel.names == serial.names == ["box", "donut", "frame", "triangle"]
    assert [len(o.parts) for o in serial.objects] == [1, 4, 4, 3]
    for a, b in zip(serial.objects, parallel.objects, strict=True):
        _same_parts(a, b)
    assert parallel.content_hash() == serial.content_hash()
    assert sorted(p.name for p in (tmp_path / "c1").iterdir()) == sorted(
        p.name for p in (tmp_path / "c2").iterdir())
    # a progress line per mesh split, naming it and coacd's parts (none dropped for these)
    for name in ("donut", "frame", "triangle"):
        assert f"{name}: {len(parallel[name].parts)} parts" in log
    assert "box" not in log and "3/3" in log


def test_decomposed_meshes_are_cached(tmp_path, monkeypatch):
    pytest.importorskip("coacd")
    root, cache = _concave_meshes(tmp_path / "m", ("frame", "triangle")), tmp_path / "c"
    first = load_object_set(f"folder:{root}", cache_dir=cache, workers=1)
    stamps = {p: p.stat().st_mtime_ns for p in cache.glob("*.npz")}
    sent = []  # the meshes handed to coacd's workers, counted in this process
    decompose = meshes.decompose_meshes

    def counted(named, workers=None):
        sent.extend(name for name, _ in named)
        return decompose(named, workers)

    monkeypatch.setattr(meshes, "decompose_meshes", counted)
    _concave_meshes(root, ("donut",))
    (root / "donut_2.stl").write_bytes((root / "donut.stl").read_bytes())  # the same bytes
    second = load_object_set(f"folder:{root}", cache_dir=cache, workers=2)
    assert sent == ["donut"]  # cached meshes are read back, a copy is split once
    assert {p: p.stat().st_mtime_ns for p in cache.glob("*.npz") if p in stamps} == stamps
    for name in ("frame", "triangle"):
        _same_parts(first[name], second[name])
    _same_parts(second["donut"], second["donut_2"])
    sent.clear()
    load_object_set(f"folder:{root}", cache_dir=cache, workers=2)
    assert sent == []


def test_workers_must_be_positive(tmp_path):
    trimesh.creation.box((1, 2, 3)).export(tmp_path / "b.stl")
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="workers must be"):
            load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c", workers=bad)


def test_concave_single_part_is_decomposed(tmp_path):
    pytest.importorskip("coacd")
    trimesh.creation.annulus(r_min=0.8, r_max=1.0, height=0.6, sections=16).export(
        tmp_path / "ring.stl")
    cache = tmp_path / "cache"
    auto = load_object_set(f"folder:{tmp_path}", cache_dir=cache)
    _check_parts(auto["ring"])
    hull = load_object_set(f"folder:{tmp_path}", cache_dir=cache, decompose="none")
    assert len(auto["ring"].parts) > 1 and len(hull["ring"].parts) == 1
    # the parts fill the ring, not its hole: 0.36 of the hull's volume, as the annulus (1 -
    # 0.8 ** 2); measured 0.36001 (16 parts)
    volume = [sum(trimesh.Trimesh(p.vertices, p.faces).volume for p in s["ring"].parts)
              for s in (auto, hull)]
    assert volume[0] / volume[1] == pytest.approx(0.36, rel=0.02)


def test_a_torus_that_is_not_watertight_keeps_its_hole(tmp_path):
    """Real meshes are seldom watertight: concavity is read from surfaces, not volumes."""
    pytest.importorskip("coacd")
    from darkdrawer.sim import scene, simulate

    torus = trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12)
    torus.update_faces(np.arange(len(torus.faces)) >= 6)  # six faces gone: a leaky mesh
    assert not torus.is_watertight
    torus.export(tmp_path / "leaky_torus.stl")
    cache = tmp_path / "cache"
    kept = load_object_set(f"folder:{tmp_path}", cache_dir=cache)["leaky_torus"]
    hull = load_object_set(f"folder:{tmp_path}", cache_dir=cache,
                           decompose="none")["leaky_torus"]
    assert len(kept.parts) > 1 and len(hull.parts) == 1
    poses = scene.random_poses(np.random.default_rng(0), 2)
    felt = [simulate.run_episodes(o, poses).touch.mean(axis=(0, 1)) for o in (kept, hull)]
    # the hole is felt: the averaged touch 0.58 of its norm apart (measured, these two poses)
    assert np.linalg.norm(felt[0] - felt[1]) > 0.4 * np.linalg.norm(felt[1])


def test_holes_are_closed_before_decomposing():
    full = trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12)
    leaky = full.copy()
    leaky.update_faces(np.arange(len(leaky.faces)) % 50 != 0)  # twelve holes
    closed = meshes.close_holes(leaky)
    assert not leaky.is_watertight and closed.is_watertight
    assert closed.volume == pytest.approx(full.volume, rel=1e-9)  # the very faces put back
    bowtie = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]],
                             [[0, 1, 2], [0, 3, 4]])  # two holes through one vertex
    assert meshes.close_holes(bowtie) is None


def test_a_convex_mesh_with_missing_faces_stays_one_part(tmp_path):
    ball = trimesh.creation.icosphere(3)
    ball.update_faces(np.arange(len(ball.faces)) >= 10)
    assert meshes.concavity(ball) < meshes.CONCAVE_DEPTH
    ball.export(tmp_path / "ball.stl")
    assert len(load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c")["ball"].parts) == 1


# --- bad meshes --------------------------------------------------------------------------

BAD_MESHES = {
    "missing.obj": (None, "not found"),
    "garbage.obj": ("this is not\na mesh at all\n", "cannot parse"),
    "garbage.stl": (b"\x00\xff" * 40, "cannot parse"),
    "empty.obj": ("", "no faces"),
    "nan.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 nan\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
                "non-finite"),
    "flat.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "coplanar"),
    "line.obj": ("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n", "collinear"),
    "three.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "fewer than 4"),
}


def _write_bad(folder, name):
    content = BAD_MESHES[name][0]
    if content is not None:
        path = folder / name
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    return folder / name


@pytest.mark.parametrize("name", list(BAD_MESHES))
def test_bad_mesh_file(tmp_path, name):
    path = _write_bad(tmp_path, name)
    with pytest.raises(MeshError, match=BAD_MESHES[name][1]) as err:
        load_mesh_file(path)
    assert str(err.value).startswith(str(path))


@pytest.mark.parametrize("name", [n for n in BAD_MESHES if n != "missing.obj"])
def test_bad_mesh_in_folder(tmp_path, name):
    folder = tmp_path / "objs"
    folder.mkdir()
    trimesh.creation.box((1, 1, 1)).export(folder / "good.stl")
    bad = _write_bad(folder, name)
    with pytest.raises(MeshError, match=BAD_MESHES[name][1]) as err:
        load_object_set(f"folder:{folder}", cache_dir=tmp_path / "c")
    assert str(bad) in str(err.value)
    with pytest.warns(UserWarning, match=BAD_MESHES[name][1]):
        s = load_object_set(f"folder:{folder}", cache_dir=tmp_path / "c", on_error="skip")
    assert s.names == ["good"]


def test_unusable_folders(tmp_path):
    with pytest.raises(MeshError, match="folder not found"):
        load_object_set(f"folder:{tmp_path / 'nope'}")
    with pytest.raises(MeshError, match="no mesh files"):
        load_object_set(f"folder:{tmp_path}")
    _write_bad(tmp_path, "empty.obj")
    with pytest.warns(UserWarning), pytest.raises(MeshError, match="no usable meshes"):
        load_object_set(f"folder:{tmp_path}", on_error="skip", cache_dir=tmp_path / "c")


# --- formats, layouts and options ----------------------------------------------------------

def test_y_up_files_are_turned_z_up(tmp_path):
    tall_in_y = trimesh.creation.box((0.02, 0.1, 0.04))
    trimesh.Scene({"post": tall_in_y}).export(tmp_path / "post.glb")  # glTF: y-up
    model = tmp_path / "shapenet" / "1a2b" / "models"
    model.mkdir(parents=True)
    tall_in_y.export(model / "model_normalized.obj")  # ShapeNet: y-up
    tall_in_y.export(tmp_path / "plain.stl")  # z-up
    cache = tmp_path / "cache"
    s = load_object_set(f"folder:{tmp_path}", cache_dir=cache)
    assert s.names == ["plain", "post", "shapenet"]
    assert s["plain"].extent == pytest.approx([0.016, 0.08, 0.032])
    assert s["post"].extent == pytest.approx([0.016, 0.032, 0.08])
    assert s["shapenet"].extent == pytest.approx([0.016, 0.032, 0.08])
    z_up = load_object_set(f"folder:{tmp_path}", cache_dir=cache, up="z")
    assert z_up["post"].extent == pytest.approx([0.016, 0.08, 0.032])


def test_many_parts_merged_and_flat_parts_kept(tmp_path):
    parts = {f"p{i}": trimesh.creation.box((0.01, 0.01, 0.01)) for i in range(24)}
    for i, m in enumerate(parts.values()):
        m.apply_translation([0.02 * (i % 6), 0.02 * (i // 6), 0])
    trimesh.Scene(parts).export(tmp_path / "many.obj")
    sheet = trimesh.Trimesh([[0, 0, 0.1], [0.1, 0, 0.1], [0, 0.1, 0.1], [0.1, 0.1, 0.1]],
                            [[0, 1, 2], [1, 3, 2]])
    trimesh.Scene({"leg": trimesh.creation.box((0.01, 0.01, 0.1)), "top": sheet}).export(
        tmp_path / "table.obj")
    s = load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c")
    assert len(s["many"].parts) == 14  # 24 boxes merged to the nearest groups (MAX_PARTS 16)
    assert len(s["table"].parts) == 2
    for obj in s.objects:
        _check_parts(obj)
    _compile(s.objects)


def test_same_stem_names_and_family(tmp_path):
    box = trimesh.creation.box((1, 2, 3))
    box.export(tmp_path / "mug_2.obj")
    box.export(tmp_path / "mug_2.stl")
    box.export(tmp_path / "mug-10.ply")
    s = load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c")
    assert s.names == ["mug-10", "mug_2.obj", "mug_2.stl"]
    assert {o.family for o in s.objects} == {"mug", "mug_2.obj", "mug_2.stl"}


def test_damaged_cache_entry_is_rebuilt(tmp_path):
    trimesh.creation.box((1, 2, 3)).export(tmp_path / "b.stl")
    cache = tmp_path / "cache"
    first = load_object_set(f"folder:{tmp_path}", cache_dir=cache)
    (entry,) = cache.glob("*.npz")
    entry.write_bytes(b"not an npz")
    again = load_object_set(f"folder:{tmp_path}", cache_dir=cache)
    assert again.content_hash() == first.content_hash()
    np.load(entry, allow_pickle=False).close()  # rewritten as a valid file


def test_coacd_missing_gives_install_hint(tmp_path, monkeypatch):
    import sys

    trimesh.creation.box((1, 2, 3)).export(tmp_path / "b.stl")
    monkeypatch.setitem(sys.modules, "coacd", None)  # import coacd now raises ImportError
    with pytest.raises(ImportError, match=r"pip install darkdrawer\[coacd\]"):
        load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c", decompose="coacd")


def test_coacd_failure(tmp_path, monkeypatch):
    pytest.importorskip("coacd")
    trimesh.creation.annulus(r_min=0.8, r_max=1.0, height=0.6, sections=16).export(
        tmp_path / "ring.stl")

    def broken(mesh):
        raise RuntimeError("boom")

    monkeypatch.setattr(meshes, "_coacd_parts", broken)
    with pytest.raises(MeshError, match="ring.stl: coacd failed"):
        load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c", decompose="coacd")
    with pytest.warns(UserWarning, match="coacd failed"):
        s = load_object_set(f"folder:{tmp_path}", cache_dir=tmp_path / "c")
    assert len(s["ring"].parts) == 1  # fell back to the hull


def test_the_same_size_variant_scales_every_default_object_to_one_extent(default):
    same = load_object_set("default:same-size")
    assert same.name == "default:same-size" and same.names == default.names
    assert [o.split for o in same.objects] == [o.split for o in default.objects]
    assert np.allclose([o.size for o in same.objects], meshes.TARGET_SIZE)
    for a, b in zip(default.objects, same.objects, strict=True):  # shape kept, centre at 0
        np.testing.assert_allclose(b.extent / b.size, a.extent / a.size, rtol=1e-9)
        np.testing.assert_allclose(_centroid(b), 0, atol=1e-9)
    assert same.content_hash() != default.content_hash()


def test_a_mesh_far_from_a_drawer_objects_size_is_rescaled_with_a_warning(tmp_path):
    """A box 80 mm across written in millimetres: rescaled to TARGET_SIZE, and a warning says
    by how much; one already about the right size is rescaled quietly."""
    import warnings

    import trimesh

    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((80.0, 50.0, 30.0)).export(folder / "box_mm.stl")
    with pytest.warns(UserWarning, match=r"box_mm.stl: 80 across .* rescaled by 0.001 "):
        s = load_object_set(f"folder:{folder}", cache_dir=tmp_path / "cache")
    assert s["box_mm"].size == pytest.approx(objects.TARGET_SIZE)
    (folder / "box_mm.stl").unlink()
    trimesh.creation.box((0.1, 0.05, 0.03)).export(folder / "box_m.stl")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_object_set(f"folder:{folder}", cache_dir=tmp_path / "cache")
