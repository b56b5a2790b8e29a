"""Fibre centrelines: straight lines and spirograph (epitrochoid) curls (dissertation ch. 2.3.3, 3.3).

Each function returns (n_beads, 3) bead centres (m) at the fibre's bead spacing, at z = 0 (the
engine lifts the fibre above the deposit).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SimulationError


def straight_fiber(cfg, rng: np.random.Generator) -> np.ndarray:
    """A straight horizontal fibre at a uniform random centre in the domain and a uniform random
    in-plane angle in [0, π)."""
    c = rng.uniform((0.0, 0.0), (cfg.lx, cfg.ly))
    theta = rng.uniform(0.0, math.pi)
    s = (np.arange(cfg.n_beads) * cfg.bead_spacing - 0.5 * cfg.fiber_length)
    pts = np.zeros((cfg.n_beads, 3))
    pts[:, 0] = c[0] + s * math.cos(theta)
    pts[:, 1] = c[1] + s * math.sin(theta)
    return pts


def epitrochoid(R: float, r: float, a: float, n: int = 20001):
    """Points (n, 2) (m) of one closed period of x = (R + r) cos s − a cos((R + r) s / r),
    y = (R + r) sin s − a sin((R + r) s / r) (PHYSICS.md §2; the printed Eqs. 3.2–3.3 are garbled),
    and their cumulative arc length (n,) (m). One period is s ∈ [0, 2π·r/gcd(R, r)]."""
    k = (R + r) / r
    # the curve closes after q turns of s, q = r / gcd(R, r) for commensurate radii
    q = r / math.gcd(round(R * 1e9), round(r * 1e9)) * 1e9 if R > 0 else 1.0
    q = max(1.0, min(q, 50.0))
    s = np.linspace(0.0, 2.0 * math.pi * q, n)
    xy = np.c_[(R + r) * np.cos(s) - a * np.cos(k * s), (R + r) * np.sin(s) - a * np.sin(k * s)]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    return xy, arc


def curve_length(R: float, r: float, a: float) -> float:
    """m: arc length of one closed period of the epitrochoid."""
    return float(epitrochoid(R, r, a)[1][-1])


def curly_fiber(cfg, rng: np.random.Generator) -> np.ndarray:
    """An arc of length ``cfg.fiber_length`` of the epitrochoid (``cfg.curl`` = (R, r, a), m),
    starting at a uniform random phase, rotated by a uniform random angle and centred at a uniform
    random point of the domain; beads at equal arc length. Where the curve crosses itself, the
    later strand is lifted over the earlier one (:func:`stack_crossings`) so the fibre starts
    without interpenetrating itself."""
    R, r, a = cfg.curl
    xy, arc = epitrochoid(R, r, a)
    total = arc[-1]
    start = rng.uniform(0.0, total)
    s = (start + np.arange(cfg.n_beads) * cfg.bead_spacing) % total
    pts2 = np.c_[np.interp(s, arc, xy[:, 0]), np.interp(s, arc, xy[:, 1])]
    th = rng.uniform(0.0, 2.0 * math.pi)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    pts2 = pts2 @ rot.T
    pts2 += rng.uniform((0.0, 0.0), (cfg.lx, cfg.ly)) - pts2.mean(axis=0)
    pts = np.c_[pts2, np.zeros(len(pts2))]
    pts[:, 2] = stack_crossings(pts, cfg.radius, cfg.bead_spacing, cfg.lx, cfg.ly)
    return pts


def _min_image(d, lx, ly):
    d = d.copy()
    d[..., 0] -= lx * np.round(d[..., 0] / lx)
    d[..., 1] -= ly * np.round(d[..., 1] / ly)
    return d


def stack_crossings(pts, radius, spacing, lx, ly, slope=0.25, exclude=3, max_iter=50):
    """Heights (n,) (m) for a planar chain so that where it crosses itself (or its periodic image)
    the later strand passes over the earlier one by a contact distance, with ramps of ``slope``.

    Constraint: beads i and j (|i − j| > ``exclude``) closer in plan than 2 r + spacing must differ
    in height by 2.1 r (the later one above). Ramps: |z_i − z_{i+1}| ≤ slope × spacing. Heights
    only grow, so the passes converge; raises SimulationError if they do not.
    """
    n = len(pts)
    reach = 2.0 * radius + spacing
    lift = 2.1 * radius
    d = _min_image(pts[None, :, :2] - pts[:, None, :2], lx, ly)
    near = (d[..., 0] ** 2 + d[..., 1] ** 2) < reach * reach
    idx = np.arange(n)
    near &= (idx[None, :] < idx[:, None] - exclude)  # j earlier than i, not bonded
    partners = [np.nonzero(near[i])[0] for i in range(n)]
    z = np.zeros(n)
    step = slope * spacing
    for _ in range(max_iter):
        old = z.copy()
        for i in range(n):
            if len(partners[i]):
                z[i] = max(z[i], z[partners[i]].max() + lift)
            if i:
                z[i] = max(z[i], z[i - 1] - step)
        for i in range(n - 2, -1, -1):
            z[i] = max(z[i], z[i + 1] - step)
        if np.array_equal(z, old):
            return z
    raise SimulationError("could not stack the crossings of a curly fibre (is the curl tighter than the fibre?)")
