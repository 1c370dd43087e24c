"""User meshes: mesh files loaded, checked, split into convex parts (coacd), cached; folder sets."""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
import warnings
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from darkdrawer import processes
from darkdrawer.objects.types import (
    MAX_PART_VERTS,
    MAX_PARTS,
    MIN_PART_VOLUME,
    MeshError,
    ObjectModel,
    ObjectSet,
    convex_hull,
    make_object,
)
from darkdrawer.progress import progress

TARGET_SIZE = 0.08  # m, largest extent of a user mesh after normalising
RESCALE_WARNING = 100.0  # a mesh rescaled by more than this factor (either way) is warned of:
# a mesh in millimetres (4 to 12 cm: 40 to 120 units, rescaled by 1/500 to 1/1500), not one
# drawn a few units across
# A single-part mesh is decomposed when its convex hull's surface lies this far (a fraction of
# its largest extent, 95th percentile over samples of the hull's surface) from the mesh's own
# surface: a cavity, a hole or a bend. Measured from surface samples, it needs no watertight
# mesh (real meshes seldom are): a torus or an open cup gives 0.2-0.25, a sphere or a cylinder
# with a few faces missing 0.02-0.03.
CONCAVE_DEPTH = 0.1
SURFACE_SAMPLES = 4000  # points sampled on the mesh (a quarter as many on its hull)
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf")
CACHE_VERSION = 3  # bump when cached hulls change; part of every cache key
FOLDER_OPTIONS = (("on_error", ("raise", "skip")), ("decompose", ("auto", "coacd", "none")),
                  ("split", ("train", "novel")), ("up", ("auto", "y", "z")))  # allowed values


def _principal_extents(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extents (3,) of (N, 3) points along their principal axes (rows of the (3, 3) result)."""
    c = pts - pts.mean(axis=0)
    axes = np.linalg.svd(c, full_matrices=False)[2]
    return np.ptp(c @ axes.T, axis=0), axes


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


def close_holes(mesh: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """``mesh`` made watertight by closing each hole (a loop of boundary edges) with a fan of
    triangles around the loop's centre; None when its boundary is not made of simple loops."""
    if mesh.is_watertight:
        return mesh
    boundary = mesh.edges[trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)]
    following: dict[int, int] = {}  # a -> b for each boundary edge a -> b of a face
    for a, b in boundary.tolist():
        if a in following:  # two holes touch at a vertex: not a simple loop
            return None
        following[a] = b
    vertices, faces, seen = list(mesh.vertices), [mesh.faces], set()
    for start in following:
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            if v not in following:
                return None
            seen.add(v)
            loop.append(v)
            v = following[v]
        if v != start:
            return None
        centre = len(vertices)
        vertices.append(mesh.vertices[loop].mean(axis=0))
        faces.append(np.array([(following[a], a, centre) for a in loop]))  # b -> a: outward
    closed = trimesh.Trimesh(np.array(vertices), np.vstack(faces), process=True)
    return closed if closed.is_watertight else None


def _coacd():
    """The coacd module, or ImportError saying how to install it."""
    try:
        import coacd
    except ImportError as e:
        raise ImportError('decompose="coacd" needs coacd: pip install darkdrawer[coacd]') from e
    return coacd


def _coacd_parts(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Convex decomposition of one mesh with coacd: a list of (N, 3) point sets. Holes are
    closed first when they can be (close_holes): coacd's own repair of a leaky mesh remeshes it
    on a voxel grid, 20 to 40 times slower for a small torus."""
    coacd = _coacd()
    coacd.set_log_level("error")
    mesh = close_holes(mesh) or mesh
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), max_convex_hull=MAX_PARTS,
                            seed=0)  # a fixed seed: the same parts in any process, every time
    return [np.asarray(v, float) for v, _ in parts]


def _coacd_job(mesh: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray] | str:
    """A worker's task: _coacd_parts of a mesh given as (V, 3) vertices and (F, 3) faces, or
    the line saying why coacd failed on it."""
    try:
        return _coacd_parts(trimesh.Trimesh(*mesh, process=False))
    except ImportError:
        raise
    except Exception as e:  # coacd's own failure on an odd mesh
        return f"{type(e).__name__}: {e}"


def decompose_meshes(named: list[tuple[str, trimesh.Trimesh]],
                     workers: int | None = None) -> list[list[np.ndarray] | str]:
    """coacd's parts ((N, 3) point sets) of each (name, mesh), or why it failed, in order; in
    ``workers`` worker processes (None: all cores; 1: this one), a progress step per mesh."""
    if not named:
        return []
    _coacd()  # the install hint now, not from a worker
    jobs = [(np.asarray(m.vertices), np.asarray(m.faces)) for _, m in named]
    results = []
    with (processes.pool(min(workers or processes.cores(), len(jobs))) as pool,
          progress(len(jobs), "coacd", unit="mesh", min_interval=0) as bar):
        for (name, _), parts in zip(named, pool.map(_coacd_job, jobs), strict=True):
            found = f"{len(parts)} parts" if isinstance(parts, list) else "failed"
            bar.set_postfix_str(f"{name}: {found}", refresh=False)
            bar.update()  # a line per mesh in a log, as each may take minutes
            results.append(parts)
    return results


def concavity(mesh: trimesh.Trimesh) -> float:
    """How far the convex hull's surface lies from the mesh's (95th percentile of sampled
    distances, over the largest extent): 0 for a convex shape; no watertightness needed."""
    on_mesh, _ = trimesh.sample.sample_surface(mesh, SURFACE_SAMPLES, seed=0)
    on_hull, _ = trimesh.sample.sample_surface(mesh.convex_hull, SURFACE_SAMPLES // 4, seed=1)
    dist, _ = cKDTree(on_mesh).query(on_hull)
    return float(np.quantile(dist, 0.95) / np.ptp(mesh.vertices, axis=0).max())


def _plan(path: Path, decompose: str) -> tuple[list[np.ndarray], trimesh.Trimesh | None]:
    """A file's parts as (N, 3) point sets (file units), and the mesh coacd is to split in
    their place (None: keep them)."""
    meshes = load_mesh_file(path)
    point_sets = [m.vertices[np.unique(m.faces)] for m in meshes]
    concave = decompose == "auto" and len(meshes) == 1 and concavity(meshes[0]) > CONCAVE_DEPTH
    if concave and not find_spec("coacd"):
        warnings.warn(f"{path}: concave, but coacd is not installed: its convex hull stands in "
                      "(pip install darkdrawer[coacd] keeps its shape)", stacklevel=5)
    split = decompose == "coacd" or (concave and find_spec("coacd"))
    return point_sets, trimesh.util.concatenate(meshes) if split else None


def _part_hulls(path: Path, point_sets: list[np.ndarray]) -> list[trimesh.Trimesh]:
    """Convex hulls of a file's (N, 3) point sets; flat parts thickened, lines dropped."""
    tol = 1e-3 * float(np.ptp(np.vstack(point_sets), axis=0).max())
    hulls = []
    for i, pts in enumerate(point_sets):
        ext, axes = _principal_extents(pts) if len(pts) >= 4 else (np.zeros(3), None)
        if ext[1] < tol:
            warnings.warn(f"{path}: part {i} dropped: a line or a speck, nothing to touch",
                          stacklevel=5)
            continue
        if ext[2] < tol:  # a flat sheet (say a table top in its own OBJ group): thicken it
            pts = np.vstack([pts + tol * axes[2], pts - tol * axes[2]])
        try:
            hulls.append(convex_hull(pts))
        except Exception as e:  # qhull on a near-degenerate part: leave the part out
            warnings.warn(f"{path}: part {i} dropped: no convex hull ({type(e).__name__}: {e})",
                          stacklevel=5)
    if not hulls:
        raise MeshError(f"{path}: degenerate (no part with volume)")
    return hulls


def _cache_entry(path: Path, decompose: str, cache_dir: Path) -> Path:
    """A file's cache entry: .npz named by sha256 of its bytes and the options."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise MeshError(f"{path}: cannot read ({e})") from e
    method = decompose if decompose != "auto" else f"auto-coacd{bool(find_spec('coacd'))}"
    key = hashlib.sha256(data + f"|{method}|{MAX_PART_VERTS}|v{CACHE_VERSION}".encode())
    return cache_dir / f"{key.hexdigest()}.npz"


def _read_cache(entry: Path) -> list[trimesh.Trimesh] | None:
    """The hulls stored in a cache entry; None when it is missing or damaged."""
    if not entry.is_file():
        return None
    try:
        with np.load(entry, allow_pickle=False) as z:
            v = np.split(z["v"], np.cumsum(z["nv"])[:-1])
            f = np.split(z["f"], np.cumsum(z["nf"])[:-1])
        return [trimesh.Trimesh(vi, fi, process=False) for vi, fi in zip(v, f, strict=True)]
    except Exception:
        return None  # a damaged cache entry: rebuild it


def _write_cache(entry: Path, hulls: list[trimesh.Trimesh]) -> None:
    """Store hulls in a cache entry, atomically: a temporary file beside it, then renamed."""
    tmp = None
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=entry.parent, suffix=".tmp", delete=False) as tmp:
            np.savez(tmp, v=np.vstack([h.vertices for h in hulls]),
                     f=np.vstack([h.faces for h in hulls]),
                     nv=[len(h.vertices) for h in hulls], nf=[len(h.faces) for h in hulls])
        os.replace(tmp.name, entry)
    except OSError as e:
        if tmp is not None:
            Path(tmp.name).unlink(missing_ok=True)
        warnings.warn(f"mesh cache not written in {entry.parent}: {e}", stacklevel=5)


def file_hulls(files: list[tuple[str, Path]], *, decompose: str, cache_dir: Path,
               workers: int | None = None,
               stop_at_error: bool = False) -> list[list[trimesh.Trimesh] | MeshError]:
    """Convex hulls (file units) of each (name, file)'s parts, or why it has none: read from
    cache_dir, else made (coacd in ``workers`` processes: decompose_meshes) and cached."""
    out: list = [None] * len(files)
    todo, first, twins = [], {}, []  # todo: (index, entry, point sets, mesh for coacd or None)
    for i, (_, path) in enumerate(files):
        try:
            entry = _cache_entry(path, decompose, cache_dir)
            if entry in first:  # the same bytes again: made once, as a cache hit would be
                twins.append((i, first[entry]))
            elif (hulls := _read_cache(entry)) is not None:
                out[i] = hulls
            else:
                todo.append((i, entry, *_plan(path, decompose)))
                first[entry] = i
        except MeshError as e:
            out[i] = e
            if stop_at_error:
                break
    parts = iter(decompose_meshes([(files[i][0], m) for i, _, _, m in todo if m is not None],
                                  workers))
    for i, entry, point_sets, mesh in todo:
        path = files[i][1]
        if mesh is not None and isinstance(split := next(parts), str):
            if decompose == "coacd":
                out[i] = MeshError(f"{path}: coacd failed ({split})")
                continue
            warnings.warn(f"{path}: coacd failed ({split}); using the convex hull", stacklevel=4)
        elif mesh is not None:
            point_sets = split
        try:
            out[i] = _part_hulls(path, point_sets)
        except MeshError as e:
            out[i] = e
            continue
        _write_cache(entry, out[i])
    for i, j in twins:
        out[i] = out[j]
    return out


def _merge_hulls(hulls: list[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """At most MAX_PARTS hulls: nearby parts merged by Ward clustering of their centroids."""
    if len(hulls) <= MAX_PARTS:
        return hulls
    from scipy.cluster.hierarchy import fcluster, linkage

    labels = fcluster(linkage(np.array([h.vertices.mean(axis=0) for h in hulls]), "ward"),
                      MAX_PARTS, "maxclust")
    return [convex_hull(np.vstack([h.vertices for h, lab in zip(hulls, labels, strict=True)
                                   if lab == k]))
            for k in np.unique(labels)]


_Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # +90 deg about x


def _folder_object(name: str, files: list[Path], file_hulls: list, *, split: str,
                   target_size: float, up: str) -> ObjectModel:
    """One object from its files' hulls (file_hulls): rotated +z up, scaled to target_size
    (m), centred; the first file's MeshError when one has no hulls."""
    hulls = []
    for f, fh in zip(files, file_hulls, strict=True):
        if isinstance(fh, MeshError):
            raise fh
        # up="auto": glTF and ShapeNet's model_normalized.* are y-up by convention, others z-up
        y_up = up == "y" or (up == "auto" and (f.suffix.lower() in (".glb", ".gltf")
                                               or f.stem == "model_normalized"))
        hulls += [trimesh.Trimesh(h.vertices @ _Y_UP_TO_Z_UP.T, h.faces, process=False)
                  if y_up else h for h in fh]
    hulls = _merge_hulls(hulls)
    extent = float(np.ptp(np.vstack([h.vertices for h in hulls]), axis=0).max())
    scale = target_size / extent
    if not 1 / RESCALE_WARNING <= scale <= RESCALE_WARNING:
        warnings.warn(f"{files[0]}: {extent:.4g} across in its own units, far from a "
                      f"drawer object's size: rescaled by {scale:.3g} to {target_size} m "
                      "(millimetres or another unit?)", stacklevel=4)
    hulls = [trimesh.Trimesh(h.vertices * scale, h.faces, process=False) for h in hulls]
    hulls = [h for h in hulls if h.volume > MIN_PART_VOLUME]
    if not hulls:
        raise MeshError(f"{files[0]}: degenerate (no part above {MIN_PART_VOLUME} m^3)")
    return make_object(name, split, re.sub(r"[_-]\d+$", "", name) or name, hulls)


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


def check_folder_options(**options: str) -> None:
    """ValueError unless each of on_error, decompose, split and up given is an allowed value."""
    for arg, allowed in FOLDER_OPTIONS:
        if arg in options and options[arg] not in allowed:
            raise ValueError(f"{arg} must be one of {allowed}, not {options[arg]!r}")


def default_cache_dir() -> Path:
    """Hull cache folder: $DARKDRAWER_CACHE/meshes, else ~/.cache/darkdrawer/meshes."""
    env = os.environ.get("DARKDRAWER_CACHE")
    return (Path(env) if env else Path.home() / ".cache" / "darkdrawer") / "meshes"


def load_folder_set(root: Path, *, name: str | None = None, on_error: str = "raise",
                    decompose: str = "auto", cache_dir: Path | None = None,
                    target_size: float = TARGET_SIZE, split: str = "novel",
                    up: str = "auto", workers: int | None = None) -> ObjectSet:
    """One object per mesh file or subfolder of root, scaled to target_size (m); set name name;
    meshes coacd splits are split in ``workers`` processes (None: all cores; 1: this one)."""
    check_folder_options(on_error=on_error, decompose=decompose, split=split, up=up)
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a whole number >= 1 (or None: all cores), "
                         f"not {workers!r}")
    root = Path(root).expanduser()
    if not root.is_dir():
        raise MeshError(f"{root}: folder not found")
    if cache_dir is None:
        cache_dir = default_cache_dir()
    entries, objects = _folder_entries(root), []
    if not entries:
        raise MeshError(f"{root}: no mesh files ({', '.join(MESH_SUFFIXES)})")
    files = [(n if len(fs) == 1 else f"{n}/{f.name}", f) for n, fs in entries for f in fs]
    hulls = iter(file_hulls(files, decompose=decompose, cache_dir=Path(cache_dir).expanduser(),
                            workers=workers, stop_at_error=on_error == "raise"))
    for obj_name, obj_files in entries:
        try:
            objects.append(_folder_object(obj_name, obj_files,
                                          [next(hulls) for _ in obj_files], split=split,
                                          target_size=target_size, up=up))
        except MeshError as e:
            if on_error == "raise":
                raise
            warnings.warn(str(e), stacklevel=3)
    if not objects:
        raise MeshError(f"{root}: no usable meshes ({len(entries)} skipped)")
    return ObjectSet(name if name is not None else f"folder:{root}", tuple(objects))
