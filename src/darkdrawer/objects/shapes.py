"""Geometric primitives for objects built in code: each returns convex point sets (cm).

A builder returns one (N, 3) point cloud per convex part, or a list of them; the caller takes
the convex hull of each (see types.convex_hull) after scaling by CM to metres.
"""

from __future__ import annotations

import numpy as np
import trimesh

CM = 0.01  # m; the builders of the default and procedural sets are written in cm


def ring(r: float, z: float, n: int = 24, a0: float = 0.0, a1: float | None = None) -> np.ndarray:
    """Points (n, 3) on a horizontal circle (or arc a0..a1, rad) of radius r at height z."""
    a = np.linspace(a0, a1, n) if a1 is not None else np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n, z)])


def rev(profile, n: int = 24) -> np.ndarray:
    """Convex solid of revolution about z through the (z, r) profile points: (n * len, 3)."""
    return np.vstack([ring(r, z, n) for z, r in profile])


def stack(profile, n: int = 24) -> list[np.ndarray]:
    """One frustum per consecutive pair of (z, r) profile points (a non-convex revolved body)."""
    return [rev(profile[i:i + 2], n) for i in range(len(profile) - 1)]


def shell(bottom, top, thick: float, n: int = 8) -> list[np.ndarray]:
    """Open-topped wall from (z, r_out) bottom to top, thickness thick, as n convex segments."""
    segs = []
    for i in range(n):
        a0, a1 = 2 * np.pi * i / n, 2 * np.pi * (i + 1) / n
        segs.append(np.vstack([np.vstack([ring(r, z, 4, a0, a1), ring(r - thick, z, 2, a0, a1)])
                               for z, r in (bottom, top)]))
    return segs


def ellipsoid(radii, centre=(0, 0, 0), subdiv: int = 2) -> np.ndarray:
    """Points (N, 3) on an ellipsoid with semi-axes radii (3,) around centre (3,)."""
    return trimesh.creation.icosphere(subdiv).vertices * radii + centre


def chain(points, radius) -> list[np.ndarray]:
    """Tube through points (N, 3): one hull of two spheres per segment; radius scalar or (N,)."""
    radii = np.broadcast_to(radius, (len(points),))
    balls = [ellipsoid([r] * 3, p, 1) for p, r in zip(points, radii, strict=True)]
    return [np.vstack(balls[i:i + 2]) for i in range(len(balls) - 1)]


def arc(centre, radius: float, degrees, plane: str = "xz") -> np.ndarray:
    """Points (N, 3) on a circle of radius around centre (3,), at angles (deg) in plane xz or xy."""
    a = np.radians(degrees)
    d = np.column_stack([np.cos(a), np.zeros_like(a), np.sin(a)])
    return np.asarray(centre, float) + radius * (d[:, [0, 2, 1]] if plane == "xy" else d)


def box(size, centre=(0, 0, 0)) -> np.ndarray:
    """Corners (8, 3) of an axis-aligned box of size (3,) around centre (3,)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
    return corners * size + centre


def prism(poly, z0: float, z1: float) -> np.ndarray:
    """Convex polygon poly (N, 2) extruded from z0 to z1: (2N, 3)."""
    poly = np.asarray(poly, float)
    return np.vstack([np.column_stack([poly, np.full(len(poly), z)]) for z in (z0, z1)])


def polar(r: float, degrees) -> np.ndarray:
    """2-D points (N, 2) at radius r and angles (deg)."""
    a = np.radians(degrees)
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def star(r_out: float, r_in: float, thick: float) -> list[np.ndarray]:
    """Five-pointed star prism: the inner pentagon plus five triangular prongs (6 parts)."""
    outer, inner = polar(r_out, 90 + 72 * np.arange(5)), polar(r_in, 126 + 72 * np.arange(5))
    return [prism(inner, 0, thick)] + [prism([inner[k - 1], outer[k], inner[k]], 0, thick)
                                       for k in range(5)]


def nut(r_corner: float, r_hole: float, height: float, sides: int = 6) -> list[np.ndarray]:
    """A prism of ``sides`` sides (hexagonal) with a round hole, as one convex segment a side."""
    step = 360 / sides
    return [prism(np.vstack([polar(r_corner, [step * k, step * (k + 1)]),
                             polar(r_hole, [step * k, step * (k + 1)])]), 0, height)
            for k in range(sides)]


def egg(r_big: float, r_small: float, r_side: float) -> np.ndarray:
    """An egg lying along x: half-ellipsoids of semi-axes r_big (+x) and r_small (-x): (N, 3)."""
    v = trimesh.creation.icosphere(2).vertices.copy()
    v[:, 0] *= np.where(v[:, 0] > 0, r_big, r_small)
    v[:, 1:] *= r_side
    return v
