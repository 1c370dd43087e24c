"""Object types: an object is a few convex mesh parts (metres, centred, +z up); sets of them."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import trimesh

MAX_PARTS = 16  # convex parts per object (one MuJoCo geom each)
MAX_PART_VERTS = 200  # vertices per convex part
MIN_PART_VOLUME = 1e-9  # m^3; smaller parts are dropped


class MeshError(ValueError):
    """A mesh file that cannot be used; message names the file and the reason."""


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One convex part in the object's frame: vertices (V, 3) float64 m, faces (F, 3) int32."""

    vertices: np.ndarray
    faces: np.ndarray


def _hash_parts(h, parts: tuple[MeshPart, ...]) -> None:
    """Feed the parts' shapes, vertices (rounded to 1 um) and faces into sha256 ``h``."""
    for p in parts:
        h.update(f"{p.vertices.shape}{p.faces.shape}".encode())
        h.update((np.round(p.vertices, 6) + 0.0).astype("<f8").tobytes())
        h.update(p.faces.astype("<i4").tobytes())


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

    def scaled(self, factor: float) -> ObjectModel:
        """The same object scaled by ``factor`` about its centroid (which stays at 0)."""
        parts = []
        for p in self.parts:
            v = np.array(p.vertices * factor, np.float64)
            v.setflags(write=False)
            parts.append(MeshPart(v, p.faces))
        return ObjectModel(self.name, self.split, tuple(parts), self.family)

    def content_hash(self) -> str:
        """sha256 hex (16) of the geometry alone (parts, vertices to 1 um, faces): the same
        object under any name, split or family has the same hash."""
        h = hashlib.sha256(f"{len(self.parts)}\0".encode())
        _hash_parts(h, self.parts)
        return h.hexdigest()[:16]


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
            _hash_parts(h, o.parts)
        return h.hexdigest()

    def same_size(self, size: float, name: str) -> ObjectSet:
        """The set ``name``: every object scaled to the largest extent ``size`` m."""
        return ObjectSet(name, tuple(o.scaled(size / o.size) for o in self.objects))

    def describe(self) -> list[dict]:
        """One dict per object: name, split, family, size_m, extent_m [x, y, z], parts."""
        return [{"name": o.name, "split": o.split, "family": o.family,
                 "size_m": round(o.size, 4), "extent_m": [round(float(e), 4) for e in o.extent],
                 "parts": len(o.parts)} for o in self.objects]


# --- from convex hulls to an ObjectModel -----------------------------------------------------

def _farthest_points(pts: np.ndarray, k: int) -> np.ndarray:
    """k of the (N, 3) points, spread out by farthest-point sampling (deterministic)."""
    idx = [int(np.argmax(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(pts - pts[idx[0]], axis=1)
    for _ in range(k - 1):
        idx.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(pts - pts[idx[-1]], axis=1))
    return pts[idx]


def convex_hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of (N, 3) points with at most MAX_PART_VERTS vertices."""
    hull = trimesh.convex.convex_hull(np.unique(np.asarray(points, float), axis=0))
    if len(hull.vertices) > MAX_PART_VERTS:
        hull = trimesh.convex.convex_hull(_farthest_points(hull.vertices, MAX_PART_VERTS))
    return hull


def make_object(name: str, split: str, family: str, hulls: list[trimesh.Trimesh]) -> ObjectModel:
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
