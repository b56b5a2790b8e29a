"""Structure measurements of a deposit: thickness, SVF, porosity, SVF profile.

Definitions (documented in README "Measurements"):
- Top-surface height map h(x, y): the highest solid point above each cell centre of a square grid
  (cell ≈ d_f/2), 0 where the substrate is bare.
- Thickness t = mean of h over the domain (the contract's "mean top-surface height").
- Caliper thickness: mean over tiles of 10 d_f of the highest point per tile (the top envelope a
  micrometer or the dissertation's "representative top beads" see); reported beside t.
- SVF = V_solid / (A t) over the same control volume, porosity = 1 − SVF, so that the
  dimensionless thickness τ = t ρ / W satisfies τ × SVF = 1 for a single-material deposit
  (V_solid = W A / ρ).
- SVF profile through the thickness: solid volume in horizontal slices of height dz over A dz;
  each fibre segment counts as a horizontal cylinder at its mid-height (exact circle-segment areas),
  so the slices add up to the segments' volume exactly.
"""

from __future__ import annotations

import numpy as np


def _cyl_area_below(u, r):
    """Area of a circle of radius r below the chord at height u from its centre, up to a constant
    (r² asin(u/r) + u sqrt(r² − u²)); u is clipped to [−r, r]."""
    u = np.clip(u, -r, r)
    return r * r * np.arcsin(u / r) + u * np.sqrt(np.maximum(r * r - u * u, 0.0))


def _sphere_vol_below(u, r):
    """Volume of a sphere of radius r below the plane at height u from its centre, up to a constant
    (π (r² u − u³/3)); u is clipped to [−r, r]."""
    u = np.clip(u, -r, r)
    return np.pi * (r * r * u - u ** 3 / 3.0)


def svf_profile(p0, p1, radius, area, dz, z_top=None, spheres=None):
    """SVF in slices of height ``dz`` (m) from z = 0.

    Args:
        p0, p1: (S, 3) segment end points (m). radius: (S,) m. area: domain area (m²).
        spheres: optional (centre heights (P,) m, radii (P,) m) of whole spheres (exact slices).
    Returns (z_centres (B,) m, svf (B,)).
    """
    zc = 0.5 * (p0[:, 2] + p1[:, 2])
    length = np.linalg.norm(p1 - p0, axis=1)
    top = float(np.max(zc + radius)) if len(zc) else 0.0
    if spheres is not None and len(spheres[0]):
        top = max(top, float(np.max(spheres[0] + spheres[1])))
    top = max(top, z_top or 0.0)
    nb = max(1, int(np.ceil(top / dz)))
    vol = np.zeros(nb + 1)
    lo_bin = np.floor((zc - radius) / dz).astype(np.int64)
    span = int(np.ceil(2 * radius.max() / dz)) + 2 if len(zc) else 0
    for j in range(span):
        b = lo_bin + j
        lo = b * dz
        hi = lo + dz
        v = length * (_cyl_area_below(hi - zc, radius) - _cyl_area_below(lo - zc, radius))
        ok = (b >= 0) & (b <= nb) & (v > 0)
        np.add.at(vol, b[ok], v[ok])
    if spheres is not None and len(spheres[0]):
        sz, sr = np.asarray(spheres[0], float), np.asarray(spheres[1], float)
        lo_s = np.floor((sz - sr) / dz).astype(np.int64)
        for j in range(int(np.ceil(2 * sr.max() / dz)) + 2):
            b = lo_s + j
            v = _sphere_vol_below((b + 1) * dz - sz, sr) - _sphere_vol_below(b * dz - sz, sr)
            ok = (b >= 0) & (b <= nb) & (v > 0)
            np.add.at(vol, b[ok], v[ok])
    z = (np.arange(nb + 1) + 0.5) * dz
    return z[:nb], vol[:nb] / (area * dz)


def height_map_cells(lx: float, ly: float, hcell: float):
    """(nx, ny, cell): a square-celled height map of about ``hcell`` (m) that covers lx exactly and
    ly to within one cell (one cell width for both axes)."""
    nx = max(1, int(round(lx / hcell)))
    cell = lx / nx
    return nx, max(1, int(round(ly / cell))), cell


def thickness_from_heightmap(hmap) -> float:
    """Mean top-surface height (m) of a height map (m)."""
    return float(np.mean(hmap))


def caliper_thickness(hmap, cell: float, tile: float) -> float:
    """Mean over square tiles of side ≈ ``tile`` (m) of the highest point in each tile (m).

    Mimics a micrometer anvil or the dissertation's "z of representative beads near the top
    surface": the top envelope of the mat, not its mean surface height. ``cell`` is the height
    map's cell size (m); tiles that do not fit whole are dropped at the high-index edge.
    """
    n = max(1, int(round(tile / cell)))
    nx, ny = (hmap.shape[0] // n) * n, (hmap.shape[1] // n) * n
    if nx == 0 or ny == 0:
        return float(hmap.max())
    h = hmap[:nx, :ny].reshape(nx // n, n, ny // n, n)
    return float(h.max(axis=(1, 3)).mean())


def deposit_measures(solid_volume, area, thickness, mass):
    """SVF, porosity and dimensionless thickness over the area × thickness control volume.

    Args: solid_volume m³, area m², thickness m, mass kg (deposited). The dimensionless thickness
    is τ = t ρ / W with ρ = mass / solid volume (the mean density when spacers of another material
    are present), so τ × SVF = 1 always.
    """
    svf = solid_volume / (area * thickness) if thickness > 0 else float("nan")
    basis_weight = mass / area
    return {
        "svf": svf,
        "porosity": 1.0 - svf,
        "dimensionless_thickness": thickness * (mass / solid_volume) / basis_weight,
        "basis_weight_gsm": basis_weight * 1e3,
    }
