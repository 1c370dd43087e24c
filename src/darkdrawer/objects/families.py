"""The shape families of the procedural set: each draws a few convex parts from an RNG.

A family's ``build(rng, size)`` returns convex point sets in cm whose largest extent is about
``size``; ``resembles`` names the default set's novel objects it imitates (such families are
held out of procedural training sets by default: darkdrawer.objects.procedural). Each builder's
docstring gives its proportions, chosen to keep the training families clear of the novel ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from darkdrawer.objects.shapes import (
    arc,
    box,
    chain,
    egg,
    ellipsoid,
    nut,
    polar,
    prism,
    rev,
    ring,
    shell,
    stack,
    star,
)

Build = Callable[[np.random.Generator, float], list[np.ndarray]]


@dataclass(frozen=True)
class Family:
    """A shape family: build(rng, size cm) -> convex point sets (cm), and what it imitates."""

    name: str
    build: Build
    resembles: tuple[str, ...]


def _yaw(pts: np.ndarray, deg: float) -> np.ndarray:
    """Points (N, 3) rotated by deg about z."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.asarray(pts, float) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T


def _lay_y_up(pts: np.ndarray) -> np.ndarray:
    """Points (N, 3) turned so that their +y points up (+z)."""
    return np.asarray(pts, float)[:, [0, 2, 1]] * [1, -1, 1]


# --- training families: each keeps clear of the novel objects (see the docstrings) -----------

def _block(rng, s):
    """Box, sharp, chamfered or rounded; sides 1 : 0.35-0.85 : 0.25-0.7, so never a cube."""
    dims = rng.permutation([s, s * rng.uniform(0.35, 0.85), s * rng.uniform(0.25, 0.7)])
    style, m = rng.integers(3), dims.min()
    if style == 0:
        return [box(dims)]
    if style == 1:
        cut = rng.uniform(0.1, 0.3) * m
        corners = box(dims)
        return [np.vstack([c - cut * np.sign(c) * np.eye(3)[k] for c in corners for k in range(3)])]
    r = rng.uniform(0.1, 0.35) * m  # corner radius well below the slab's width: not a remote
    return [np.vstack([ellipsoid([r] * 3, c, 1) for c in box(dims - 2 * r)])]


def _ellipsoid_family(rng, s):
    """Ellipsoid with semi-axes 1 : 0.55-1 : 0.55-1 (shortest vertical), or an egg along x."""
    if rng.random() < 0.3:
        big = s * rng.uniform(0.53, 0.62)
        return [egg(big, s - big, (s - big) * rng.uniform(0.8, 1.0))]
    radii = sorted([s / 2, s / 2 * rng.uniform(0.55, 1), s / 2 * rng.uniform(0.55, 1)])[::-1]
    return [ellipsoid(radii)]


def _cone(rng, s):
    """Cone or frustum: height 0.55-1 s, base radius 0.25-0.5 s, top radius 0 or 0.15-0.45 base."""
    rb = s / 2 * rng.uniform(0.5, 1.0)
    rt = 0.0 if rng.random() < 0.5 else rb * rng.uniform(0.15, 0.45)
    return [rev([(0, rb), (s * rng.uniform(0.55, 1.0), rt)])]


def _cup(rng, s):
    """Open tapered cup: height 1.25-2.2 top radius (a bowl is flatter), top 1.15-1.6 x bottom."""
    q = rng.uniform(1.25, 2.2)
    rt = s / max(2.0, q)
    rb, t = rt / rng.uniform(1.15, 1.6), rng.uniform(0.3, 0.5)
    return [*shell((0, rb), (q * rt, rt), t, int(rng.integers(8, 13))),
            rev([(0, rb - t / 2), (rng.uniform(0.4, 0.7), rb - t / 2)])]


def _mug(rng, s):
    """Straight open mug, height 1.5-2.6 radius, with a round or oval side handle."""
    h = s * rng.uniform(0.7, 1.0)
    r, t, tube = h / rng.uniform(1.5, 2.6), rng.uniform(0.3, 0.5), rng.uniform(0.45, 0.75)
    zc = h * rng.uniform(0.45, 0.6)
    rz = min(h * rng.uniform(0.25, 0.38), zc - 0.6, h - zc - 0.5)
    rx = rz * rng.uniform(0.6, 1.1)
    a = np.radians([-90, -30, 30, 90])
    handle = np.column_stack([r - t / 2 + rx * np.cos(a), np.zeros(4), zc + rz * np.sin(a)])
    return [*shell((0, r), (h, r), t, int(rng.integers(8, 11))),
            rev([(0, r - 0.8 * t), (rng.uniform(0.4, 0.7), r - 0.8 * t)]), *chain(handle, tube)]


def _bottle(rng, s):
    """Bottle: round, square or octagonal body, shoulder, round neck and cap; height s."""
    n = int(rng.choice([24, 24, 8, 4]))
    rb, zb = s * rng.uniform(0.16, 0.27), s * rng.uniform(0.45, 0.68)
    zs, rn = zb + s * rng.uniform(0.08, 0.18), rb * rng.uniform(0.3, 0.5)
    cap_h, rc = s * rng.uniform(0.06, 0.1), rn * rng.uniform(1.1, 1.35)
    return [rev([(0, rb), (zb, rb)], n), np.vstack([ring(rb, zb, n), ring(rn, zs)]),
            rev([(zs, rn), (s - cap_h, rn)]), rev([(s - cap_h, rc), (s, rc)])]


def _torus(rng, s):
    """Flat ring of 7-12 tube segments, tube 0.2-0.4 x ring radius; full or a 240-320 deg C."""
    k, ratio = int(rng.integers(7, 13)), rng.uniform(0.2, 0.4)
    span = 360.0 if rng.random() < 0.6 else rng.uniform(240, 320)  # a short arc is a banana
    ring_r = s / 2 / (1 + ratio)
    pts = arc((0, 0, 0), ring_r, rng.uniform(0, 360) + np.linspace(0, span, k + 1), plane="xy")
    return chain(pts, ratio * ring_r)


def _dumbbell(rng, s):
    """Bar along x (length s) with disc, ball or box ends of radius 0.14-0.28 s."""
    re_, w = s * rng.uniform(0.14, 0.28), s * rng.uniform(0.1, 0.22)
    style, half = rng.integers(3), s / 2
    if style == 0:
        ends = [rev([(half - w, re_), (half, re_)])[:, ::-1] * [sign, 1, 1] for sign in (1, -1)]
    elif style == 1:
        w = 2 * re_
        ends = [ellipsoid([re_] * 3, (sign * (half - re_), 0, 0)) for sign in (1, -1)]
    else:
        ends = [box((w, 2 * re_, 2 * re_), (sign * (half - w / 2), 0, 0)) for sign in (1, -1)]
    return [*ends, *chain([(-half + w / 2, 0, 0), (half - w / 2, 0, 0)],
                           re_ * rng.uniform(0.25, 0.5))]


def _hammer(rng, s):
    """Handle along x (length s) with a box or round (mallet) head at +x, both on the floor."""
    rh = max(0.4, s * rng.uniform(0.05, 0.08))
    hw, hd = s * rng.uniform(0.35, 0.65), s * rng.uniform(0.15, 0.28)
    x = s / 2 - hd / 2
    if rng.random() < 0.5:
        head = box((hd, hw, hd * rng.uniform(0.8, 1.3)), (x, 0, 0))
    else:
        head = rev([(-hw / 2, hd / 2), (hw / 2, hd / 2)])[:, [0, 2, 1]] + [x, 0, 0]
    head = head - [0, 0, head[:, 2].min()]
    return [*chain([(-s / 2 + rh, 0, rh), (x, 0, rh)], [rh, rh * rng.uniform(0.8, 1.0)]), head]


def _t_shape(rng, s):
    """T of two bars, stem at most 0.2 off centre (further off it is an L); flat or standing."""
    bar_w, stem_w = s * rng.uniform(0.18, 0.32), s * rng.uniform(0.15, 0.32)
    stem_len, thick = s * rng.uniform(0.4, 0.9) + bar_w / 2, s * rng.uniform(0.15, 0.4)
    off = (s / 2 - stem_w / 2) * rng.uniform(-0.2, 0.2)
    parts = [box((s, bar_w, thick)), box((stem_w, stem_len, thick), (off, -stem_len / 2, 0))]
    if thick > 0.3 * s and rng.random() < 0.5:  # an inverted T standing on its bar
        parts = [_lay_y_up(p * [1, -1, 1]) for p in parts]
    return parts


def _u_shape(rng, s):
    """U: a base bar and two arms of 0.35-0.9 s (the second 0.75-1 x the first); flat or up."""
    base_w, arm_w, thick = (s * rng.uniform(a, b) for a, b in ((0.12, 0.25), (0.12, 0.25),
                                                               (0.15, 0.4)))
    arms = s * rng.uniform(0.35, 0.9) * np.array([1.0, rng.uniform(0.75, 1.0)]) + base_w / 2
    parts = [box((s, base_w, thick))] + [
        box((arm_w, a, thick), (sign * (s / 2 - arm_w / 2), a / 2, 0))
        for a, sign in zip(arms, (1, -1), strict=True)]
    if thick > 0.25 * s and rng.random() < 0.5:  # standing on its base, arms up
        parts = [_lay_y_up(p) for p in parts]
    return parts


def _prism_family(rng, s):
    """Prism, 3 or 5 sides (4: box, 6: nut, more: can), stretched 0.75-1.25, 0.6-1.6 x as long."""
    n = int(rng.choice([3, 5]))
    poly = polar(1.0, -90 + 180 / n + 360 / n * np.arange(n)) * [1, rng.uniform(0.75, 1.25)]
    pts = prism(poly, 0, 2 * rng.uniform(0.6, 1.6))
    return [pts if rng.random() < 0.5 else pts[:, [2, 0, 1]]]


def _stack_family(rng, s):
    """2-3 tiers of different kinds (box, disc, ball; no ball at the bottom), 0.35-0.9 s wide."""
    kinds = ["box", "disc", "ball"]
    rng.shuffle(kinds)
    kinds = kinds[:int(rng.integers(2, 4))]
    if kinds[0] == "ball":  # a ball at the bottom would roll: put it on top
        kinds = kinds[1:] + kinds[:1]
    parts, z, last_ball = [], 0.0, 0.0
    for kind in kinds:
        w, h = s * rng.uniform(0.35, 0.9), s * rng.uniform(0.15, 0.4)
        z -= 0.3 * last_ball  # sink into a ball below, so tiers touch over an area
        if kind == "ball":
            r = w / 2
            parts.append(ellipsoid([r] * 3, (0, 0, z + 0.7 * r)))
            z, last_ball = z + 1.7 * r, r
        else:
            tier = box((w, w * rng.uniform(0.6, 1.0), h), (0, 0, z + h / 2))
            parts.append(_yaw(tier, rng.uniform(0, 90)) if kind == "box"
                         else rev([(z, w / 2), (z + h, w / 2)]))
            z, last_ball = z + h, 0.0
    return parts


# --- families that imitate a novel object: only in "procedural:N:all" ------------------------

def _cylinder(rng, s):
    """Cylinder, edge chamfer 0-10 % of the radius; standing, or lying when long."""
    r, h = s / 2 * rng.uniform(0.3, 1.0), s * rng.uniform(0.3, 1.0)
    c = r * rng.uniform(0, 0.1)
    pts = rev([(0, r - c), (c, r), (h - c, r), (h, r - c)])
    return [pts[:, ::-1] if h > 2 * r and rng.random() < 0.5 else pts]


def _cube(rng, s):
    """Near-cube, sides 1 : 0.9-1 : 0.9-1."""
    return [box(s * np.array([1, rng.uniform(0.9, 1), rng.uniform(0.9, 1)]))]


def _bowl(rng, s):
    """Open bowl: height 0.5-0.9 top radius, top 1.5-2.1 x bottom."""
    rt = s / 2
    rb, t = rt / rng.uniform(1.5, 2.1), rng.uniform(0.3, 0.5)
    return [*shell((0, rb), (rt * rng.uniform(0.5, 0.9), rt), t, int(rng.integers(8, 13))),
            rev([(0, rb - t / 2), (0.5, rb - t / 2)])]


def _l_shape(rng, s):
    """L bracket: a base plate and an upright at one end, 0.3-1 s high."""
    w, t, t2 = s * rng.uniform(0.25, 0.6), s * rng.uniform(0.08, 0.2), s * rng.uniform(0.08, 0.2)
    h = s * rng.uniform(0.3, 1.0)
    return [box((s, w, t), (0, 0, t / 2)), box((t2, w, h), (-s / 2 + t2 / 2, 0, h / 2))]


def _pyramid(rng, s):
    """Pyramid with a 3-6 sided base, height 0.4-1 s."""
    n = int(rng.integers(3, 7))
    base = np.column_stack([polar(s / 2, 360 / n * np.arange(n)), np.zeros(n)])
    return [np.vstack([base, [(0, 0, s * rng.uniform(0.4, 1.0))]])]


def _star_family(rng, s):
    """Five-pointed star plate: inner radius 0.35-0.55 outer, 1.2-3 cm thick."""
    return star(s / 2, s / 2 * rng.uniform(0.35, 0.55), rng.uniform(1.2, 3.0))


def _nut_family(rng, s):
    """Hexagonal nut: hole 0.3-0.6 x corner radius, height 0.5-1.2 x corner radius."""
    return nut(s / 2, s / 2 * rng.uniform(0.3, 0.6), s / 2 * rng.uniform(0.5, 1.2))


def _vase(rng, s):
    """Vase: bulging body (widest 0.2-0.33 s), narrow neck, flared lip; height s."""
    rm, zm, zs = s * rng.uniform(0.2, 0.33), s * rng.uniform(0.25, 0.45), s * rng.uniform(0.65, 0.8)
    rb, rn, zl = rm * rng.uniform(0.6, 0.8), rm * rng.uniform(0.3, 0.5), s * rng.uniform(0.85, 0.93)
    return [rev([(0, rb), (0.4 * zm, 0.92 * rm), (zm, rm), ((zm + zs) / 2, 0.85 * rm), (zs, rn)]),
            rev([(zs, rn), (zl, 0.85 * rn)]), rev([(zl, 0.85 * rn), (s, 1.3 * rn)])]


def _goblet(rng, s):
    """Wine glass: foot, stem 0.3-0.55 s long, open-looking solid bowl; height s."""
    rf, rs = s * rng.uniform(0.22, 0.35), s * rng.uniform(0.04, 0.07)
    zs, rc = s * rng.uniform(0.3, 0.55), s * rng.uniform(0.25, 0.4)
    return [rev([(0, rf), (0.3, rf), (0.6, 1.3 * rs)]), rev([(0.5, rs), (zs, rs)]),
            rev([(zs - 0.2, 1.3 * rs), (zs + 0.3 * (s - zs), 0.8 * rc), (s, rc)])]


def _bell(rng, s):
    """Bell: flared skirt narrowing upwards, a crown, a short handle and a knob; height s."""
    r0, taper = s * rng.uniform(0.3, 0.45), rng.uniform(0.35, 0.55)
    zs = s * np.array([0, 0.08, 0.25, 0.5, 0.62])
    rs = r0 * np.array([1, 0.88, 0.88 - 0.2 * taper, 1 - taper, 0.9 - taper])
    knob = s * 0.07
    return [*stack(list(zip(zs, rs, strict=True))), rev([(zs[-1], rs[-1]), (0.72 * s, 0)]),
            *chain([(0, 0, 0.7 * s), (0, 0, s - 2 * knob)], 0.045 * s),
            ellipsoid([knob] * 3, (0, 0, s - knob))]


def _curved_tube(rng, s):
    """Banana: tube tapered at both ends along a 50-110 deg arc, lying on its belly."""
    span, bend = rng.uniform(50, 110), s * rng.uniform(0.6, 1.0)
    pts = arc((0, -bend, 0), bend, 90 + np.linspace(-span / 2, span / 2, 6), plane="xy")
    radii = s * rng.uniform(0.12, 0.2) * np.array([0.4, 0.75, 1, 1, 0.75, 0.4])
    return chain(pts + np.outer(radii, [0, 0, 1]), radii)


def _kettle(rng, s):
    """Teapot: ellipsoid body, lid knob, tapered spout and a side handle."""
    rx, rz = s * rng.uniform(0.28, 0.35), s * rng.uniform(0.22, 0.3)
    top = 2 * rz
    return [ellipsoid([rx, rx, rz], (0, 0, rz)), ellipsoid([0.1 * rx] * 3, (0, 0, top), 1),
            *chain([(0.7 * rx, 0, 0.6 * rz), (1.45 * rx, 0, 1.3 * rz)], [0.25 * rx, 0.12 * rx]),
            *chain(arc((-0.9 * rx, 0, rz), 0.45 * rx, [270, 210, 150, 90]), 0.13 * rx)]


def _slab(rng, s):
    """Remote control: a flat stadium slab, width 0.3-0.5 s, 1.2-2.4 cm thick."""
    w, h = s * rng.uniform(0.3, 0.5), rng.uniform(1.2, 2.4)
    end = rev([(0, w / 2), (0.65 * h, w / 2), (h, 0.8 * w / 2)])
    return [np.vstack([end + [s / 2 - w / 2, 0, 0], end - [s / 2 - w / 2, 0, 0]])]


FAMILIES: tuple[Family, ...] = (
    Family("block", _block, ("box",)),
    Family("ellipsoid", _ellipsoid_family, ("ball", "egg")),
    Family("cone", _cone, ("cone",)),
    Family("cup", _cup, ("cup",)),
    Family("mug", _mug, ("mug",)),
    Family("bottle", _bottle, ("bottle",)),
    Family("torus", _torus, ("torus",)),
    Family("dumbbell", _dumbbell, ("dumbbell",)),
    Family("hammer", _hammer, ("hammer",)),
    Family("t_shape", _t_shape, ("t_shape",)),
    Family("u_shape", _u_shape, ()),
    Family("prism", _prism_family, ()),
    Family("stack", _stack_family, ()),
    Family("cylinder", _cylinder, ("can", "cylinder_lying")),
    Family("cube", _cube, ("cube",)),
    Family("bowl", _bowl, ("bowl",)),
    Family("l_shape", _l_shape, ("l_bracket",)),
    Family("pyramid", _pyramid, ("pyramid",)),
    Family("star", _star_family, ("star",)),
    Family("nut", _nut_family, ("hex_nut",)),
    Family("vase", _vase, ("vase",)),
    Family("goblet", _goblet, ("wine_glass",)),
    Family("bell", _bell, ("bell",)),
    Family("curved_tube", _curved_tube, ("banana",)),
    Family("kettle", _kettle, ("teapot",)),
    Family("slab", _slab, ("remote",)),
)
