"""Dust bodies built of equal spheres (dissertation ch. 5; PHYSICS.md §4), in units of the sphere
("mass") diameter d_p, centred on their centroid.

How the aspect ratio AR maps to spheres (neighbours one d_p apart):
- ``sphere``: 1 sphere (AR ignored).
- ``spherocylinder`` AR n: n spheres in a line.
- ``brick`` AR n: n square layers of 4 spheres (side d_p) stacked along the axis, plus one sphere at
  the centre of each cube between consecutive layers: 5n − 1 spheres (9, 14, 19 for AR 2, 3, 4).
  The centre sphere sits √3/2 d_p from its cube's 8 corners, so it overlaps them.
- ``dandelion`` with L legs (2 or 3, mutually perpendicular) and AR n: a centre sphere and n − 1
  spheres on each side along each leg: 1 + 2L(n − 1) spheres (AR 2 with 3 legs = a centre with six
  neighbours, as Fig. 5.3b draws it); AR = leg length from the centre / d_p counted in spheres.
Volume: the exact volume of the union of the spheres (inclusion–exclusion over overlapping pairs;
no three spheres of these bodies share a volume), not the envelope the printed Eqs. 5.1–5.2 use.
"""

from __future__ import annotations

import math

import numpy as np


def build_body(shape: str, aspect_ratio: float = 2.0, legs: int = 3) -> np.ndarray:
    """(k, 3) sphere centres (units of d_p) of one body, centroid at the origin, axis along z."""
    n = int(round(aspect_ratio))
    if shape == "sphere":
        pts = np.zeros((1, 3))
    elif shape == "spherocylinder":
        pts = np.c_[np.zeros(n), np.zeros(n), np.arange(n, dtype=float)]
    elif shape == "brick":
        if n < 2:
            raise ValueError("bricks need aspect_ratio >= 2")
        sq = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
        layers = [np.c_[sq, np.full(4, float(k))] for k in range(n)]
        centres = [np.array([[0.5, 0.5, k + 0.5]]) for k in range(n - 1)]
        pts = np.vstack(layers + centres)
    elif shape == "dandelion":
        if legs not in (2, 3):
            raise ValueError("dandelions have 2 or 3 legs")
        pts = [np.zeros(3)]
        for axis in range(legs):
            for k in range(1, n):
                for sgn in (1, -1):
                    p = np.zeros(3)
                    p[axis] = sgn * k
                    pts.append(p)
        pts = np.array(pts)
    else:
        raise ValueError(f"unknown body shape {shape!r}")
    return pts - pts.mean(axis=0)


def lens_volume(r: float, s: float) -> float:
    """Volume of the intersection of two spheres of radius r whose centres are s apart."""
    if s >= 2 * r:
        return 0.0
    return math.pi * (4 * r + s) * (2 * r - s) ** 2 / 12.0


def union_volume(pts: np.ndarray, diameter: float) -> float:
    """Exact volume of the union of spheres of ``diameter`` at ``pts`` (same length unit, cubed).

    Inclusion–exclusion to pairs; raises if three spheres overlap pairwise (then triples would be
    needed), which none of the bundled bodies does."""
    r = 0.5 * diameter
    k = len(pts)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    over = (d < 2 * r * (1 - 1e-12)) & ~np.eye(k, dtype=bool)
    for i in range(k):
        nb = np.nonzero(over[i])[0]
        if len(nb) > 1 and np.any(over[np.ix_(nb, nb)]):
            raise ValueError("three spheres overlap pairwise: pairwise inclusion–exclusion is not exact")
    iu = np.triu_indices(k, 1)
    lens = sum(lens_volume(r, s) for s in d[iu][over[iu]])
    return k * 4.0 / 3.0 * math.pi * r ** 3 - lens


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3, 3) rotation matrices uniform on SO(3) (normalized Gaussian quaternions), so a body's
    axis is uniform on the sphere."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)
