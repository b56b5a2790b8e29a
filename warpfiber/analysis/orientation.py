"""Fibre orientation of a mat, exact from its beads (issue 29, the orientation part).

The second-order orientation tensor (Advani & Tucker 1987) of the fibre segments, weighted by their
lengths: a_ij = Σ_s L_s t_i t_j / Σ_s L_s, t the unit tangent of segment s (x, y in plane, z through
the thickness). trace(a) = 1; a_xx = a_yy = 1/2, a_zz = 0 for isotropic in-plane fibres; 1/3 each for
a 3-D isotropic set. From it: the in-plane anisotropy (λ₁ − λ₂)/(λ₁ + λ₂) of the in-plane 2×2 block
(0 in-plane isotropic, 1 all parallel) with its principal direction, and the length-weighted
distribution of the out-of-plane angle asin|t_z|.
"""

from __future__ import annotations

import numpy as np


def segments(result) -> tuple[np.ndarray, np.ndarray]:
    """(tangent vectors (S, 3) m, lengths (S,) m) of every fibre segment of a mat result (spacers and
    dust bodies have none)."""
    x = np.asarray(result["beads/position_m"], dtype=np.float64)
    off = np.asarray(result["fibers/offsets"], dtype=np.int64)
    d = []
    for a, b in zip(off[:-1], off[1:]):
        if b - a >= 2:
            d.append(np.diff(x[a:b], axis=0))  # fibres are continuous across the periodic boundary
    d = np.concatenate(d) if d else np.zeros((0, 3))
    return d, np.linalg.norm(d, axis=1)


def orientation_tensor(d: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
    """a_ij (3×3) of segment vectors ``d`` (S, 3), weighted by ``lengths`` (default |d|)."""
    d = np.asarray(d, dtype=np.float64)
    L = np.linalg.norm(d, axis=1) if lengths is None else np.asarray(lengths, dtype=np.float64)
    keep = L > 0
    t = d[keep] / np.linalg.norm(d[keep], axis=1)[:, None]
    w = L[keep]
    if not len(w):
        raise ValueError("no segments of positive length")
    return np.einsum("s,si,sj->ij", w, t, t) / w.sum()


def fiber_orientation(result, bins: int = 18) -> dict:
    """Orientation of a mat result: ``orientation_tensor`` (3×3, rows x, y, z), ``in_plane_anisotropy``,
    ``in_plane_direction_deg`` (of the principal in-plane axis, from x), ``out_of_plane_angle_deg``
    (length-weighted mean) and ``out_of_plane_histogram`` (``bins`` edges over 0–90° and the length
    fraction in each)."""
    d, L = segments(result)
    a = orientation_tensor(d, L)
    ip = a[:2, :2]
    lam, vec = np.linalg.eigh(ip)
    aniso = float((lam[1] - lam[0]) / (lam[1] + lam[0])) if lam.sum() > 0 else 0.0
    direction = float(np.degrees(np.arctan2(vec[1, 1], vec[0, 1])) % 180.0)
    keep = L > 0
    ang = np.degrees(np.arcsin(np.clip(np.abs(d[keep, 2]) / L[keep], 0.0, 1.0)))
    hist, edges = np.histogram(ang, bins=bins, range=(0.0, 90.0), weights=L[keep])
    return {"orientation_tensor": a.tolist(), "in_plane_anisotropy": aniso, "in_plane_direction_deg": direction,
            "out_of_plane_angle_deg": float(np.average(ang, weights=L[keep])),
            "out_of_plane_histogram": {"edges_deg": edges.tolist(), "length_fraction": (hist / hist.sum()).tolist()}}
