"""Pore structure of a voxel image: local-thickness pore sizes, the bubble-point pore, the porosity
profile (issue 29).

Definitions (docs/analysis.md):
- r(x): the Euclidean distance from a void voxel's centre to the nearest solid voxel's centre, less
  half a voxel (the solid surface lies between the two centres; without the half voxel a pore one
  voxel wide would read as two). Periodic in x and y (the tile's images count), optionally in z.
- Local thickness D(x) (Hildebrand & Rüegsegger 1997): the diameter of the largest sphere that fits in
  the void and covers x, D(x) = max{2 r(c) : |x − c| ≤ r(c)}. Its distribution over the void volume
  is the pore-size distribution (each voxel counts once; mean, median, d90 by volume).
- Bubble-point diameter: the largest sphere that can pass from the bottom face to the top face through
  the void (a capillary-flow porometer's first bubble): 2 r* where r* is the largest r whose set
  {r(c) ≥ r} connects the faces (6-connected, periodic in x and y).
Radii are resolved in steps of ``dr`` voxels (default max(0.25, r_max / 40)): D is within 2 dr of its
definition with spheres allowed to reach dr beyond their radius (tests/test_analysis.py: a brute-force
oracle), plus the voxel grid's own ~1 voxel against the continuum (closed forms for arrays).
"""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import BadInputError


def _scipy_ndimage():
    try:
        from scipy import ndimage
    except ImportError:
        raise BadInputError("pore analysis needs scipy: pip install 'warpfiber[analysis]'") from None
    return ndimage


def _pad(a: np.ndarray, p: int, periodic_z: bool, fill_z) -> np.ndarray:
    """Wrap-pad x and y by ``p`` voxels (periodic images); pad z by wrapping or with ``fill_z``."""
    a = np.pad(a, ((0, 0), (p, p), (p, p)), mode="wrap")
    if periodic_z:
        return np.pad(a, ((p, p), (0, 0), (0, 0)), mode="wrap")
    return a if fill_z is None else np.pad(a, ((p, p), (0, 0), (0, 0)), constant_values=fill_z)


def periodic_edt(feature_free: np.ndarray, periodic_z: bool = False, reach: float | None = None) -> np.ndarray:
    """Distance (voxels) from each True voxel of ``feature_free`` to the nearest False voxel, with x and
    y periodic (and z if ``periodic_z``; else the z faces are open: nothing beyond them). Distances
    beyond ``reach`` are only known to exceed it (faster). Returns float32, the input's shape; inf where
    no False voxel exists at all."""
    nd = _scipy_ndimage()
    if feature_free.all():
        return np.full(feature_free.shape, np.inf, dtype=np.float32)
    # With images p voxels deep on each periodic side, every distance below p is exact (its nearest
    # feature lies within the padding), so pad again deeper only when a distance that matters is not.
    p = 8 if reach is None else int(math.ceil(reach)) + 1
    while True:
        a = _pad(feature_free, p, periodic_z, None)
        d = nd.distance_transform_edt(a).astype(np.float32)
        d = d[p:-p] if periodic_z else d
        d = d[:, p:-p, p:-p]
        worst = float(d.max())
        if worst < p or (reach is not None and reach < p):
            return d
        p = int(math.ceil(worst)) + 2


def local_thickness(void: np.ndarray, periodic_z: bool = False, dr: float | None = None,
                    threads: int | None = None):
    """(D (voxels, float32, 0 in solid), r (voxels, float32), dr (voxels)) of a void mask (nz, ny, nx)
    bool. ``dr``: the radius step of the sweep over sphere sizes, default max(0.25, r_max / 40) (one
    distance transform per step)."""
    r = np.maximum(periodic_edt(void, periodic_z) - 0.5, 0.0).astype(np.float32)
    r[~void] = 0.0
    if not np.isfinite(r).all():
        raise BadInputError("the image holds no solid: pore sizes are undefined")
    D = np.zeros_like(r)
    rmax = float(r.max())
    dr = max(0.25, rmax / 40.0) if dr is None else float(dr)
    if rmax <= 0:
        return D, r, dr
    # D(x) = max over bins R of 2R · [x within R + dr of a seed {r ≥ R}]: a seed whose r lies in
    # [R, R + dr) covers out to R + dr (at most dr beyond its own sphere), so no voxel its own sphere
    # covers is lost to the binning; D is then within 2 dr of the definition's value (a voxel within dr of
    # a sphere counts as inside it). One distance transform per bin, each independent (scipy releases the
    # GIL), combined with max under a lock in whatever order they finish.
    radii = np.arange(math.floor(rmax / dr) * dr, 0.0, -dr)
    lock = threading.Lock()

    def paint(R):
        seeds = r >= R
        near = periodic_edt(~seeds, periodic_z, reach=R + dr + 1.0) <= R + dr
        with lock:
            np.maximum(D, np.where(near, np.float32(2.0 * R), np.float32(0.0)), out=D)

    workers = max(1, min(threads or os.cpu_count() or 1, 8))
    with ThreadPoolExecutor(workers) as ex:
        for f in [ex.submit(paint, R) for R in radii]:
            f.result()
    D[void & (D == 0)] = 2.0 * np.maximum(r[void & (D == 0)], 0.25)  # below the finest radius step
    D[~void] = 0.0
    return D, r, dr


def _labels_periodic(mask: np.ndarray, periodic_z: bool = False) -> np.ndarray:
    """Connected components (6-connected) of ``mask`` with labels joined across the periodic x, y faces."""
    nd = _scipy_ndimage()
    lab, n = nd.label(mask)
    if n == 0:
        return lab
    parent = np.arange(n + 1)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    pairs = [(lab[:, :, 0], lab[:, :, -1]), (lab[:, 0, :], lab[:, -1, :])]
    if periodic_z:
        pairs.append((lab[0], lab[-1]))
    for a, b in pairs:
        both = (a > 0) & (b > 0)
        for u, v in set(zip(a[both].tolist(), b[both].tolist())):
            ru, rv = find(u), find(v)
            if ru != rv:
                parent[max(ru, rv)] = min(ru, rv)
    roots = np.array([find(i) for i in range(n + 1)])
    return roots[lab]


def percolates(mask: np.ndarray) -> bool:
    """True when ``mask`` (nz, ny, nx) connects layer 0 to layer nz−1 (periodic in x and y)."""
    if not mask[0].any() or not mask[-1].any():
        return False
    lab = _labels_periodic(mask)
    return bool(np.intersect1d(np.unique(lab[0][lab[0] > 0]), np.unique(lab[-1][lab[-1] > 0])).size)


def bubble_point_radius(r: np.ndarray, dr: float = 0.25) -> float:
    """Largest radius (voxels, resolved to ``dr``) whose centre set {r ≥ R} joins the bottom and top
    faces; 0 when even the thinnest void path does not (a closed medium)."""
    void = r > 0
    if not percolates(void):
        return 0.0
    lo, hi = 0.0, float(r.max())  # percolates at lo, does not (or is the max) at hi
    if percolates(r >= hi):
        return hi
    while hi - lo > dr:
        mid = 0.5 * (lo + hi)
        if percolates(r >= mid):
            lo = mid
        else:
            hi = mid
    return lo


#: peak host bytes per voxel of a pore analysis (measured: 2.4 GB for 16.6 M voxels on 2 threads,
#: the wrap-padded float64 distance transforms of the threads at work), plus per extra thread
BYTES_PER_VOXEL = 100
BYTES_PER_VOXEL_PER_THREAD = 25


def _check_memory(shape, h: float, source: str):
    from ..device import init_warp

    n = int(np.prod(shape))
    threads = max(1, min(os.cpu_count() or 1, 8))
    need = n * (BYTES_PER_VOXEL + BYTES_PER_VOXEL_PER_THREAD * threads)
    free = init_warp().get_device("cpu").free_memory
    if free and need > 0.9 * free:
        raise BadInputError(f"the pore analysis of {shape[2]}×{shape[1]}×{shape[0]} voxels of {h * 1e6:.4g} µm needs about "
                            f"{need / 2**30:.3g} GiB of memory but {free / 2**30:.3g} GiB are free (about "
                            f"{BYTES_PER_VOXEL + BYTES_PER_VOXEL_PER_THREAD * threads} B per voxel); use a larger "
                            "--voxel-um or a smaller sample", key="--voxel-um", file=source)


def volume_quantiles(D: np.ndarray, void: np.ndarray, q=(0.5, 0.9)) -> list[float]:
    """Quantiles of D over the void voxels (each voxel one unit of pore volume)."""
    v = np.sort(D[void].ravel())
    return [float(v[min(len(v) - 1, int(math.floor(p * len(v))))]) for p in q] if len(v) else [float("nan")] * len(q)


def pore_structure(img, periodic_z: bool = False, dr: float | None = None, bins: int = 30) -> dict:
    """Pore numbers of a :class:`~warpfiber.voxels.VoxelImage` (µm): ``porosity``,
    ``pore_diameter_mean_um`` / ``_median_um`` / ``_d90_um`` (by pore volume), ``pore_diameter_max_um``,
    ``bubble_point_diameter_um``, ``pore_size_distribution`` (bin edges µm, volume fraction per bin),
    ``porosity_profile`` (z µm of each layer's centre, void fraction)."""
    solid = img.solid
    _check_memory(solid.shape, img.voxel_m, img.source)
    void = ~solid
    h = img.voxel_m
    if not void.any():
        raise BadInputError("the image holds no void: the medium is closed", file=img.source)
    if not solid.any():
        raise BadInputError("the image holds no solid: pore sizes are undefined", file=img.source)
    D, r, dr = local_thickness(void, periodic_z, dr)
    d_um = D[void] * h * 1e6
    med, d90 = volume_quantiles(D, void)
    hist, edges = np.histogram(d_um, bins=bins, range=(0.0, float(d_um.max()) * 1.0001 or 1.0))
    rb = 0.0 if periodic_z else bubble_point_radius(r, dr)
    prof = void.mean(axis=(1, 2))
    return {
        "porosity": float(void.mean()),
        "pore_diameter_mean_um": float(d_um.mean()),
        "pore_diameter_median_um": med * h * 1e6,
        "pore_diameter_d90_um": d90 * h * 1e6,
        "pore_diameter_max_um": float(d_um.max()),
        "bubble_point_diameter_um": (2.0 * rb * h * 1e6) if not periodic_z else None,
        "pore_size_distribution": {"edges_um": edges.tolist(), "volume_fraction": (hist / hist.sum()).tolist()},
        "porosity_profile": {"z_um": ((np.arange(len(prof)) + 0.5) * h * 1e6 + img.origin_m[2] * 1e6).tolist(),
                             "porosity": prof.tolist()},
        "voxel_um": h * 1e6,
        "voxels": [int(v) for v in solid.shape[::-1]],
        "pore_radius_resolution_um": dr * h * 1e6,
    }
