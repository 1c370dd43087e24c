"""Object sets: objects as convex mesh parts (metres, centred, +z up), built in code or loaded."""

from __future__ import annotations

import functools
import hashlib
import os
import re
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import trimesh

MAX_PARTS = 16  # convex parts per object (one MuJoCo geom each)
MAX_PART_VERTS = 200  # vertices per convex part
MIN_PART_VOLUME = 1e-9  # m^3; smaller parts are dropped
TARGET_SIZE = 0.08  # m, largest extent of a user mesh after normalising
CONCAVE_RATIO = 1.5  # hull volume / mesh volume above which a single-part mesh is decomposed
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf")
CACHE_VERSION = 1
CM = 0.01  # m; the default set's builders below are written in cm

# Fixed split of the default set: 11 train objects, the other 14 are novel.
DEFAULT_TRAIN = ("mug", "bottle", "box", "ball", "cone", "torus", "hammer", "cup", "dumbbell",
                 "t_shape", "egg")


class MeshError(ValueError):
    """A mesh file that cannot be used; message names the file and the reason."""


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One convex part in the object's frame: vertices (V, 3) float64 m, faces (F, 3) int32."""

    vertices: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class ObjectModel:
    """One object: named convex parts, centred on its volume centroid, resting with +z up."""

    name: str
    split: str
    parts: tuple[MeshPart, ...]
    family: str

    @property
    def extent(self) -> np.ndarray:
        """Bounding-box size (3,), m."""
        v = np.vstack([p.vertices for p in self.parts])
        return v.max(axis=0) - v.min(axis=0)

    @property
    def size(self) -> float:
        """Largest bounding-box extent, m."""
        return float(self.extent.max())


@dataclass(frozen=True)
class ObjectSet:
    """A named, ordered collection of objects."""

    name: str
    objects: tuple[ObjectModel, ...]

    @property
    def names(self) -> list[str]:
        """Object names, in set order."""
        return [o.name for o in self.objects]

    def split(self, which: str) -> ObjectSet:
        """The objects of one split: "train", "novel" or "all"."""
        if which not in ("train", "novel", "all"):
            raise ValueError(f"split must be 'train', 'novel' or 'all', not {which!r}")
        return ObjectSet(self.name, tuple(o for o in self.objects if which in ("all", o.split)))

    def __getitem__(self, name: str) -> ObjectModel:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"no object {name!r} in {self.name!r}; available: {', '.join(self.names)}")

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self):
        return iter(self.objects)

    def content_hash(self) -> str:
        """sha256 hex over names, splits, families, vertices (rounded to 1 um) and faces."""
        h = hashlib.sha256()
        for o in self.objects:
            h.update(f"{o.name}\0{o.split}\0{o.family}\0{len(o.parts)}\0".encode())
            for p in o.parts:
                h.update(f"{p.vertices.shape}{p.faces.shape}".encode())
                h.update((np.round(p.vertices, 6) + 0.0).astype("<f8").tobytes())
                h.update(p.faces.astype("<i4").tobytes())
        return h.hexdigest()

    def describe(self) -> list[dict]:
        """One dict per object: name, split, family, size_m, extent_m [x, y, z], parts."""
        return [{"name": o.name, "split": o.split, "family": o.family,
                 "size_m": round(o.size, 4), "extent_m": [round(float(e), 4) for e in o.extent],
                 "parts": len(o.parts)} for o in self.objects]


# --- convex parts --------------------------------------------------------------------------

def _farthest_points(pts: np.ndarray, k: int) -> np.ndarray:
    """k of the (N, 3) points, spread out by farthest-point sampling (deterministic)."""
    idx = [int(np.argmax(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(pts - pts[idx[0]], axis=1)
    for _ in range(k - 1):
        idx.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(pts - pts[idx[-1]], axis=1))
    return pts[idx]


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of (N, 3) points with at most MAX_PART_VERTS vertices."""
    hull = trimesh.convex.convex_hull(np.unique(np.asarray(points, float), axis=0))
    if len(hull.vertices) > MAX_PART_VERTS:
        hull = trimesh.convex.convex_hull(_farthest_points(hull.vertices, MAX_PART_VERTS))
    return hull


def _principal_extents(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extents (3,) of (N, 3) points along their principal axes (rows of the (3, 3) result)."""
    c = pts - pts.mean(axis=0)
    axes = np.linalg.svd(c, full_matrices=False)[2]
    return np.ptp(c @ axes.T, axis=0), axes


def _make_object(name: str, split: str, family: str, hulls: list[trimesh.Trimesh]) -> ObjectModel:
    """ObjectModel from convex hulls (m), shifted so the volume-weighted centroid is at 0."""
    vols = np.array([h.volume for h in hulls])
    centre = vols @ np.array([h.center_mass for h in hulls]) / vols.sum()
    parts = []
    for h in hulls:
        v, f = np.array(h.vertices - centre, np.float64), np.array(h.faces, np.int32)
        v.setflags(write=False)
        f.setflags(write=False)
        parts.append(MeshPart(v, f))
    return ObjectModel(name, split, tuple(parts), family)


# --- the default set: builders return point clouds in cm, one per convex part -------------

def _ring(r: float, z: float, n: int = 24, a0: float = 0.0, a1: float | None = None) -> np.ndarray:
    """Points (n, 3) on a horizontal circle (or arc a0..a1, rad) of radius r at height z."""
    a = np.linspace(a0, a1, n) if a1 is not None else np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n, z)])


def _rev(profile, n: int = 24) -> np.ndarray:
    """Convex solid of revolution about z through the (z, r) profile points."""
    return np.vstack([_ring(r, z, n) for z, r in profile])


def _stack(profile, n: int = 24) -> list[np.ndarray]:
    """One frustum per consecutive pair of (z, r) profile points (a non-convex revolved body)."""
    return [_rev(profile[i:i + 2], n) for i in range(len(profile) - 1)]


def _shell(bottom, top, thick: float, n: int = 8) -> list[np.ndarray]:
    """Open-topped wall from (z, r_out) bottom to top, thickness thick, as n convex segments."""
    segs = []
    for i in range(n):
        a0, a1 = 2 * np.pi * i / n, 2 * np.pi * (i + 1) / n
        segs.append(np.vstack([np.vstack([_ring(r, z, 4, a0, a1), _ring(r - thick, z, 2, a0, a1)])
                               for z, r in (bottom, top)]))
    return segs


def _ellipsoid(radii, centre=(0, 0, 0), subdiv: int = 2) -> np.ndarray:
    """Points on an ellipsoid with semi-axes radii (3,) around centre (3,)."""
    return trimesh.creation.icosphere(subdiv).vertices * radii + centre


def _chain(points, radius) -> list[np.ndarray]:
    """Tube through points (N, 3): one hull of two spheres per segment; radius scalar or (N,)."""
    radii = np.broadcast_to(radius, (len(points),))
    balls = [_ellipsoid([r] * 3, p, 1) for p, r in zip(points, radii, strict=True)]
    return [np.vstack(balls[i:i + 2]) for i in range(len(balls) - 1)]


def _arc(centre, radius: float, degrees, plane: str = "xz") -> np.ndarray:
    """Points on a circle of radius around centre (3,), at angles (deg) in plane xz or xy."""
    a = np.radians(degrees)
    d = np.column_stack([np.cos(a), np.zeros_like(a), np.sin(a)])
    return np.asarray(centre, float) + radius * (d[:, [0, 2, 1]] if plane == "xy" else d)


def _box(size, centre=(0, 0, 0)) -> np.ndarray:
    """Corners (8, 3) of an axis-aligned box of size (3,) around centre (3,)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
    return corners * size + centre


def _prism(poly, z0: float, z1: float) -> np.ndarray:
    """Convex polygon poly (N, 2) extruded from z0 to z1."""
    poly = np.asarray(poly, float)
    return np.vstack([np.column_stack([poly, np.full(len(poly), z)]) for z in (z0, z1)])


def _polar(r: float, degrees) -> np.ndarray:
    """2-D points (N, 2) at radius r and angles (deg)."""
    a = np.radians(degrees)
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def _star(r_out: float, r_in: float, thick: float) -> list[np.ndarray]:
    """Five-pointed star prism: the inner pentagon plus five triangular prongs."""
    outer, inner = _polar(r_out, 90 + 72 * np.arange(5)), _polar(r_in, 126 + 72 * np.arange(5))
    return [_prism(inner, 0, thick)] + [_prism([inner[k - 1], outer[k], inner[k]], 0, thick)
                                        for k in range(5)]


def _nut(r_corner: float, r_hole: float, height: float) -> list[np.ndarray]:
    """Hexagonal prism with a round hole, as six convex segments."""
    return [_prism(np.vstack([_polar(r_corner, [60 * k, 60 * k + 60]),
                              _polar(r_hole, [60 * k, 60 * k + 60])]), 0, height) for k in range(6)]


def _egg(r_big: float, r_small: float, r_side: float) -> np.ndarray:
    """An egg lying along x: half-ellipsoids of semi-axes r_big (+x) and r_small (-x)."""
    v = trimesh.creation.icosphere(2).vertices.copy()
    v[:, 0] *= np.where(v[:, 0] > 0, r_big, r_small)
    v[:, 1:] *= r_side
    return v


_BANANA = _arc((0, -8.0, 0), 8.0, np.linspace(52, 128, 6), plane="xy")
_BANANA_R = np.array([0.7, 1.3, 1.7, 1.7, 1.3, 0.7])
_REMOTE_END = _rev([(0, 2.2), (1.2, 2.2), (1.8, 1.8)])  # the remote is the hull of two of these

# name -> builder of its convex parts (cm); each object is its own family.
# pts[:, ::-1] swaps x and z: a body of revolution built about z then lies along x.
_DEFAULT_BUILDERS: dict[str, Callable[[], list[np.ndarray]]] = {
    "mug": lambda: [*_shell((0, 4.0), (9.0, 4.0), 0.5), _rev([(0, 3.6), (0.6, 3.6)]),
                    *_chain(_arc((4.0, 0, 4.5), 2.8, [-90, -30, 30, 90]), 0.6)],
    "bottle": lambda: [*_stack([(0, 2.6), (7.5, 2.6), (9.5, 1.1), (11.2, 1.1)]),
                       _rev([(10.8, 1.3), (11.8, 1.3)])],
    "bowl": lambda: [*_shell((0, 3.0), (4.5, 5.5), 0.5), _rev([(0, 2.8), (0.6, 2.8)])],
    "can": lambda: [_rev([(0, 3.0), (0.4, 3.4), (7.6, 3.4), (8.0, 3.1)])],
    "box": lambda: [_box((11.5, 8.5, 3.0))],
    "cube": lambda: [_box((4.5, 4.5, 4.5))],
    "ball": lambda: [_ellipsoid([3.5] * 3)],
    "cone": lambda: [_rev([(0, 3.5), (9.0, 0)])],
    "torus": lambda: _chain(_arc((0, 0, 0), 3.2, np.arange(0, 361, 45), plane="xy"), 1.3),
    "banana": lambda: _chain(_BANANA + np.outer(_BANANA_R, [0, 0, 1]), _BANANA_R),
    "hammer": lambda: [*_chain([(-5.6, 0, 0.75), (2.8, 0, 0.75)], [0.75, 0.65]),
                       _box((2.2, 6.5, 2.2), (4.0, 0, 1.1))],
    "wine_glass": lambda: [_rev([(0, 3.0), (0.3, 3.0), (0.6, 0.6)]),
                           _rev([(0.5, 0.45), (5.2, 0.45)]),
                           _rev([(5.0, 0.6), (6.5, 3.0), (8.0, 3.8), (10.0, 3.6)])],
    "cup": lambda: [*_shell((0, 2.6), (8.0, 4.0), 0.4), _rev([(0, 2.4), (0.5, 2.4)])],
    "pyramid": lambda: [[(x, y, 0) for x in (-4, 4) for y in (-4, 4)] + [(0, 0, 6.0)]],
    "cylinder_lying": lambda: [_rev([(-5.5, 2.0), (5.5, 2.0)])[:, ::-1]],
    "teapot": lambda: [_ellipsoid([3.8, 3.8, 3.0], (0, 0, 3.0)), _rev([(5.8, 1.4), (6.4, 0.6)]),
                       _ellipsoid([0.6] * 3, (0, 0, 6.7), 1),
                       *_chain([(3.0, 0, 2.2), (5.4, 0, 4.8)], [1.0, 0.45]),
                       *_chain(_arc((-3.6, 0, 3.2), 1.7, [270, 210, 150, 90]), 0.5)],
    "bell": lambda: [*_stack([(0, 4.4), (0.8, 3.9), (2.5, 2.9), (5.0, 2.3), (6.3, 1.9)]),
                     _rev([(6.3, 1.9), (7.0, 1.3), (7.4, 0)]),
                     *_chain([(0, 0, 7.2), (0, 0, 9.0)], 0.45), _ellipsoid([0.9] * 3, (0, 0, 9.6))],
    "dumbbell": lambda: [_rev(p)[:, ::-1] for p in ([(3.0, 2.4), (4.8, 2.4)],
                                                       [(-4.8, 2.4), (-3.0, 2.4)])]
                        + _chain([(-3.2, 0, 0), (3.2, 0, 0)], 0.6),
    "l_bracket": lambda: [_box((8, 3, 1), (0, 0, 0.5)), _box((1, 3, 6), (-3.5, 0, 3))],
    "t_shape": lambda: [_box((9, 2.4, 3), (0, 3.3, 1.5)), _box((2.4, 6, 3), (0, -0.9, 1.5))],
    "star": lambda: _star(4.5, 1.9, 2.0),
    "hex_nut": lambda: _nut(3.3, 1.5, 2.8),
    "vase": lambda: [_rev([(0, 2.4), (1.5, 3.3), (4.0, 3.5), (6.5, 3.0), (8.5, 1.5)]),
                     _rev([(8.5, 1.5), (10.5, 1.2)]), _rev([(10.5, 1.2), (11.5, 2.0)])],
    "egg": lambda: [_egg(3.3, 2.3, 2.2)],
    "remote": lambda: [np.vstack([_REMOTE_END + [3.2, 0, 0], _REMOTE_END - [3.2, 0, 0]])],
}


@functools.lru_cache(maxsize=1)
def default_object_set() -> ObjectSet:
    """The built-in 25-object set (sizes 4-12 cm), deterministic, built in code and cached."""
    objects = tuple(
        _make_object(name, "train" if name in DEFAULT_TRAIN else "novel", name,
                     [_hull(np.asarray(p, float) * CM) for p in build()])
        for name, build in _DEFAULT_BUILDERS.items())
    return ObjectSet("default", objects)


def _procedural_set(name: str = "procedural") -> ObjectSet:
    """The set "procedural[:N][:all]"; imported late, as darkdrawer.procedural imports this."""
    from darkdrawer.procedural import load_procedural

    return load_procedural(name)


# Builtin sets by name; a factory takes no arguments. "folder:PATH" and "procedural:N[:all]"
# are handled separately.
OBJECT_SETS: dict[str, Callable[..., ObjectSet]] = {"default": default_object_set,
                                                    "procedural": _procedural_set}


# --- user meshes ---------------------------------------------------------------------------

def load_mesh_file(path: Path) -> list[trimesh.Trimesh]:
    """Validated parts of one mesh file, in the file's units (OBJ o/g parts apart); or MeshError."""
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: file not found")
    try:
        geoms = trimesh.load(path, force="scene", process=False, split_objects=True,
                             split_groups=True, skip_materials=True).dump(concatenate=False)
    except Exception as e:  # trimesh raises many kinds on bad input; report them all as one
        raise MeshError(f"{path}: cannot parse ({type(e).__name__}: {e})") from e
    if not geoms and path.stat().st_size:
        raise MeshError(f"{path}: cannot parse (no mesh data found)")
    meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if not meshes:
        raise MeshError(f"{path}: empty mesh (no faces)")
    parts = []
    for m in meshes:
        v, f = np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)
        if f.min() < 0 or f.max() >= len(v):
            raise MeshError(f"{path}: face refers to a missing vertex")
        if not np.isfinite(v[np.unique(f)]).all():
            raise MeshError(f"{path}: non-finite vertex coordinates (NaN or inf)")
        parts.append(trimesh.Trimesh(v, f, process=True))
    pts = np.unique(np.vstack([p.vertices for p in parts]), axis=0)
    if len(pts) < 4:
        raise MeshError(f"{path}: degenerate (fewer than 4 unique vertices)")
    ext = _principal_extents(pts)[0]
    if ext[1] <= 1e-6 * ext[0]:
        raise MeshError(f"{path}: degenerate (all vertices collinear)")
    if ext[2] <= 1e-6 * ext[0]:
        raise MeshError(f"{path}: degenerate (all vertices coplanar, zero volume)")
    return parts


def _coacd_parts(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Convex decomposition of one mesh with coacd: a list of (N, 3) point sets."""
    try:
        import coacd
    except ImportError as e:
        raise ImportError('decompose="coacd" needs coacd: pip install darkdrawer[coacd]') from e
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), max_convex_hull=MAX_PARTS,
                            seed=0)
    return [np.asarray(v, float) for v, _ in parts]


def _is_concave(mesh: trimesh.Trimesh) -> bool:
    """True for a watertight mesh whose hull is more than CONCAVE_RATIO times its volume."""
    vol = abs(mesh.volume) if mesh.is_watertight else 0.0
    return vol > 0 and mesh.convex_hull.volume > CONCAVE_RATIO * vol


def _file_hulls(path: Path, decompose: str) -> list[trimesh.Trimesh]:
    """Convex hulls (file units) of one file's parts; flat parts thickened, lines dropped."""
    meshes = load_mesh_file(path)
    point_sets = [m.vertices[np.unique(m.faces)] for m in meshes]
    if decompose == "coacd" or (decompose == "auto" and len(meshes) == 1
                                and find_spec("coacd") and _is_concave(meshes[0])):
        try:
            point_sets = _coacd_parts(trimesh.util.concatenate(meshes))
        except ImportError:
            raise
        except Exception as e:  # coacd's own failure on an odd mesh
            if decompose == "coacd":
                raise MeshError(f"{path}: coacd failed ({type(e).__name__}: {e})") from e
            warnings.warn(f"{path}: coacd failed ({e}); using the convex hull", stacklevel=4)
    tol = 1e-3 * float(np.ptp(np.vstack(point_sets), axis=0).max())
    hulls = []
    for pts in point_sets:
        ext, axes = _principal_extents(pts) if len(pts) >= 4 else (np.zeros(3), None)
        if ext[1] < tol:
            continue  # a line or a speck: nothing to touch
        if ext[2] < tol:  # a flat sheet (say a table top in its own OBJ group): thicken it
            pts = np.vstack([pts + tol * axes[2], pts - tol * axes[2]])
        try:
            hulls.append(_hull(pts))
        except Exception:  # qhull on a near-degenerate part: leave the part out
            continue
    if not hulls:
        raise MeshError(f"{path}: degenerate (no part with volume)")
    return hulls


def _cached_hulls(path: Path, decompose: str, cache_dir: Path) -> list[trimesh.Trimesh]:
    """_file_hulls, cached in cache_dir as .npz keyed by sha256 of the file bytes and options."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise MeshError(f"{path}: cannot read ({e})") from e
    method = decompose if decompose != "auto" else f"auto-coacd{bool(find_spec('coacd'))}"
    key = hashlib.sha256(data + f"|{method}|{MAX_PART_VERTS}|v{CACHE_VERSION}".encode())
    file = cache_dir / f"{key.hexdigest()}.npz"
    if file.is_file():
        try:
            with np.load(file, allow_pickle=False) as z:
                v = np.split(z["v"], np.cumsum(z["nv"])[:-1])
                f = np.split(z["f"], np.cumsum(z["nf"])[:-1])
            return [trimesh.Trimesh(vi, fi, process=False) for vi, fi in zip(v, f, strict=True)]
        except Exception:
            pass  # a damaged cache entry: rebuild it
    hulls = _file_hulls(path, decompose)
    tmp = None
    try:  # atomic: write a temporary file beside the entry, then rename it
        cache_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=cache_dir, suffix=".tmp", delete=False) as tmp:
            np.savez(tmp, v=np.vstack([h.vertices for h in hulls]),
                     f=np.vstack([h.faces for h in hulls]),
                     nv=[len(h.vertices) for h in hulls], nf=[len(h.faces) for h in hulls])
        os.replace(tmp.name, file)
    except OSError as e:
        if tmp is not None:
            Path(tmp.name).unlink(missing_ok=True)
        warnings.warn(f"mesh cache not written in {cache_dir}: {e}", stacklevel=3)
    return hulls


def _merge_hulls(hulls: list[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """At most MAX_PARTS hulls: nearby parts merged by Ward clustering of their centroids."""
    if len(hulls) <= MAX_PARTS:
        return hulls
    from scipy.cluster.hierarchy import fcluster, linkage

    labels = fcluster(linkage(np.array([h.vertices.mean(axis=0) for h in hulls]), "ward"),
                      MAX_PARTS, "maxclust")
    return [_hull(np.vstack([h.vertices for h, lab in zip(hulls, labels, strict=True) if lab == k]))
            for k in np.unique(labels)]


_Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # +90 deg about x


def _folder_object(name: str, files: list[Path], *, split: str, decompose: str, cache_dir: Path,
                   target_size: float, up: str) -> ObjectModel:
    """One object from its mesh files: rotated +z up, scaled to target_size (m), centred."""
    hulls = []
    for f in files:
        # up="auto": glTF and ShapeNet's model_normalized.* are y-up by convention, others z-up
        y_up = up == "y" or (up == "auto" and (f.suffix.lower() in (".glb", ".gltf")
                                               or f.stem == "model_normalized"))
        hulls += [trimesh.Trimesh(h.vertices @ _Y_UP_TO_Z_UP.T, h.faces, process=False)
                  if y_up else h for h in _cached_hulls(f, decompose, cache_dir)]
    hulls = _merge_hulls(hulls)
    scale = target_size / float(np.ptp(np.vstack([h.vertices for h in hulls]), axis=0).max())
    hulls = [trimesh.Trimesh(h.vertices * scale, h.faces, process=False) for h in hulls]
    hulls = [h for h in hulls if h.volume > MIN_PART_VOLUME]
    if not hulls:
        raise MeshError(f"{files[0]}: degenerate (no part above {MIN_PART_VOLUME} m^3)")
    return _make_object(name, split, re.sub(r"[_-]\d+$", "", name) or name, hulls)


def _folder_entries(root: Path) -> list[tuple[str, list[Path]]]:
    """(object name, mesh files) for each mesh file and each subfolder holding mesh files."""
    def is_mesh(p: Path) -> bool:
        return p.is_file() and p.suffix.lower() in MESH_SUFFIXES and not p.name.startswith(".")

    entries = []
    for p in sorted(root.iterdir()):
        if is_mesh(p):
            entries.append((p.stem, [p]))
        elif p.is_dir() and not p.name.startswith(".") and (
                files := sorted(f for f in p.rglob("*") if is_mesh(f))):
            entries.append((p.name, files))
    names = [n for n, _ in entries]  # a.obj beside a.stl or a/: name the files a.obj, a.stl
    return sorted((fs[0].name if names.count(n) > 1 and fs[0].parent == root else n, fs)
                  for n, fs in entries)


def load_object_set(name: str = "default", *, on_error: str = "raise", decompose: str = "auto",
                    cache_dir: Path | None = None, target_size: float = TARGET_SIZE,
                    split: str = "novel", up: str = "auto") -> ObjectSet:
    """Object set by name: "default", "procedural[:N][:all]" or "folder:PATH" (target_size m)."""
    for arg, value, allowed in (("on_error", on_error, ("raise", "skip")),
                                ("decompose", decompose, ("auto", "coacd", "none")),
                                ("split", split, ("train", "novel")),
                                ("up", up, ("auto", "y", "z"))):
        if value not in allowed:
            raise ValueError(f"{arg} must be one of {allowed}, not {value!r}")
    if name in OBJECT_SETS:
        return OBJECT_SETS[name]()
    if name.startswith("procedural:"):
        return _procedural_set(name)
    if not name.startswith("folder:"):
        raise ValueError(f"unknown object set {name!r}; valid: "
                         f"{', '.join(map(repr, OBJECT_SETS))}, 'procedural:N[:all]', "
                         "'folder:PATH'")
    root = Path(name[len("folder:"):]).expanduser()
    if not root.is_dir():
        raise MeshError(f"{root}: folder not found")
    if cache_dir is None:
        env = os.environ.get("DARKDRAWER_CACHE")
        cache_dir = (Path(env) if env else Path.home() / ".cache" / "darkdrawer") / "meshes"
    entries, objects = _folder_entries(root), []
    if not entries:
        raise MeshError(f"{root}: no mesh files ({', '.join(MESH_SUFFIXES)})")
    for obj_name, files in entries:
        try:
            objects.append(_folder_object(obj_name, files, split=split, decompose=decompose,
                                          cache_dir=Path(cache_dir).expanduser(),
                                          target_size=target_size, up=up))
        except MeshError as e:
            if on_error == "raise":
                raise
            warnings.warn(str(e), stacklevel=2)
    if not objects:
        raise MeshError(f"{root}: no usable meshes ({len(entries)} skipped)")
    return ObjectSet(name, tuple(objects))
