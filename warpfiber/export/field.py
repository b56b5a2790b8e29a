"""The export grid and the signed-distance field, built slab by slab in bounded memory.

Nodes sit at voxel centres plus one layer of padding outside each box face: node (i, j, k),
i = 0 … nx+1, is at ``lo + (i − ½) h``, so voxel v = 0 … nx−1 of the box is node v + 1 and the box
faces lie halfway between the padding and the first interior node (the closing caps of a mesh land
exactly on them). Slabs are runs of whole z layers; consecutive slabs share one layer, so a mesh
built per slab joins without gaps (the shared layer's values, hence its vertices, are identical).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import BadInputError
from .solids import Solids
from ..kernels.export import close_field, splat_capsules

BAND = 1.5  # grid units: the field is exact within this distance of the surface
EPS = 1e-4  # grid units: nodes pushed off the iso-level (no zero-area triangles)


@dataclass(frozen=True)
class Grid:
    """Box ``lo`` … ``lo + n h`` (m), cubic voxels of side ``h`` (m), ``n`` = (nx, ny, nz) voxels."""

    lo: tuple
    h: float
    n: tuple

    @property
    def hi(self):
        return tuple(l + k * self.h for l, k in zip(self.lo, self.n))

    @property
    def nodes(self):
        """Node counts (ni, nj, nk) = n + 2 (one padding layer each side)."""
        return tuple(k + 2 for k in self.n)

    def to_grid(self, p):
        """Metres -> grid units (node i at coordinate i)."""
        return (np.asarray(p, dtype=np.float64) - np.asarray(self.lo)) / self.h + 0.5

    def to_metres(self, g):
        return np.asarray(self.lo) + (np.asarray(g, dtype=np.float64) - 0.5) * self.h

    @property
    def n_voxels(self) -> int:
        return int(np.prod(self.n))


def make_grid(solids: Solids, voxel: float, box=None, substrate: float = 0.0) -> Grid:
    """The export grid. Default box: the periodic tile [0, Lx] × [0, Ly] (the voxel size is adjusted
    by less than half a voxel so a whole number of voxels spans Lx, keeping the volume periodic; a
    non-square tile whose Ly is not then a whole number of voxels is spanned to the nearest one),
    from the substrate's underside (−``substrate``) to one voxel above the highest solid. A given
    ``box`` (x0, y0, z0, x1, y1, z1 in m) keeps ``voxel`` and rounds each extent to whole voxels."""
    if not voxel > 0:
        raise BadInputError(f"the voxel size must be positive (got {voxel})", key="voxel_um")
    lx, ly = solids.domain
    if box is None:
        nx = max(1, round(lx / voxel))
        h = lx / nx
        ny = max(1, round(ly / h))
        z0 = -substrate if substrate > 0 else 0.0
        nz = max(1, math.ceil((solids.top + voxel - z0) / h))
        return Grid((0.0, 0.0, z0), h, (nx, ny, nz))
    x0, y0, z0, x1, y1, z1 = box
    if not (x1 > x0 and y1 > y0 and z1 > z0):
        raise BadInputError(f"the box must have x1 > x0, y1 > y0, z1 > z0 (got {box})", key="box_um")
    n = tuple(max(1, round((b - a) / voxel)) for a, b in ((x0, x1), (y0, y1), (z0, z1)))
    return Grid((x0, y0, z0), voxel, n)


class SDFField:
    """Signed distance (grid units, negative inside) of the solids on ``grid``'s nodes, one slab of
    z layers at a time (:meth:`slab`), computed on ``device`` by ``kernels.export``.

    Args:
        solids: the capsules (m).
        grid: the export grid.
        device: Warp device.
        periodic: add the periodic images of the solids (the tile, or a box beyond the tile).
        substrate: True to add the substrate (solid below z = 0) to the field.
    """

    def __init__(self, solids: Solids, grid: Grid, device: str, periodic: bool = True, substrate: bool = False):
        from ..device import init_warp

        wp = init_warp()
        self.wp, self.grid, self.device = wp, grid, device
        margin = BAND * grid.h
        if periodic:
            solids = solids.periodic_images(grid.lo, grid.hi, margin)
        a, b = grid.to_grid(solids.a), grid.to_grid(solids.b)
        r = solids.r / grid.h
        lo = np.minimum(a, b) - (r + BAND)[:, None]
        hi = np.maximum(a, b) + (r + BAND)[:, None]
        ni, nj, nk = grid.nodes
        inside = np.all((hi >= 0) & (lo <= np.array([ni - 1, nj - 1, nk - 1])), axis=1)
        order = np.argsort(lo[inside, 2], kind="stable")
        sel = np.flatnonzero(inside)[order]
        self.zlo, self.zhi = lo[sel, 2], hi[sel, 2]
        self.label = solids.label[sel]
        self.n_primitives = len(sel)
        self._a = wp.array(a[sel].astype(np.float32), dtype=wp.vec3, device=device)
        self._b = wp.array(b[sel].astype(np.float32), dtype=wp.vec3, device=device)
        self._r = wp.array(r[sel].astype(np.float32), dtype=float, device=device)
        self.substrate_top = float(grid.to_grid([0.0, 0.0, 0.0])[2]) if substrate else -1.0e30

    def layers_per_slab(self, slab_bytes: int) -> int:
        """New z layers per slab so one slab's float32 field stays within ``slab_bytes``."""
        ni, nj, _ = self.grid.nodes
        return max(1, int(slab_bytes // (4 * ni * nj)) - 1)

    def slab(self, k0: int, nk: int, label: int | None = None, solids: bool = True,
             substrate: bool | None = None) -> np.ndarray:
        """Field on node layers k0 … k0+nk−1, shape (nk, nj, ni) float32 (z, y, x order).

        ``label`` keeps only that body type; ``solids=False`` leaves the capsules out (substrate
        alone); ``substrate`` overrides whether the substrate is in."""

        wp = self.wp
        ni, nj, _ = self.grid.nodes
        field = wp.full((nk, nj, ni), BAND, dtype=float, device=self.device)
        if solids:
            n_cand = int(np.searchsorted(self.zlo, k0 + nk - 1, side="right"))
            keep = self.zhi[:n_cand] >= k0
            if label is not None:
                keep &= self.label[:n_cand] == label
            ids = np.flatnonzero(keep).astype(np.int32)
            if len(ids):
                wp.launch(splat_capsules, dim=len(ids),
                          inputs=[self._a, self._b, self._r, wp.array(ids, dtype=wp.int32, device=self.device),
                                  k0, nk, nj, ni, BAND, field], device=self.device)
        g = self.grid
        box_lo = wp.vec3(0.5, 0.5, 0.5)
        box_hi = wp.vec3(g.n[0] + 0.5, g.n[1] + 0.5, g.n[2] + 0.5)
        sub = self.substrate_top if (substrate if substrate is not None else True) else -1.0e30
        wp.launch(close_field, dim=(nk, nj), inputs=[field, k0, box_lo, box_hi, sub, int(solids), EPS],
                  device=self.device)
        return field.numpy()


def slabs(n_layers: int, per_slab: int):
    """(k0, nk, last) for slabs of ``per_slab`` new layers over ``n_layers`` node layers; each slab
    repeats the previous slab's last layer (so marching cubes sees every cell exactly once)."""
    starts = list(range(0, n_layers - 1, per_slab))
    for s in starts:
        nk = min(per_slab + 1, n_layers - s)
        yield s, nk, s == starts[-1]


def voxel_layers(field: SDFField, slab_field, per_slab: int, groups):
    """The voxels of ``field``'s box as uint8 blocks of whole z layers, (layers, ny, nx), lowest first:
    0 void, else 1 (``groups`` [(None, ...)]) or the label of the first group whose solid covers it.
    ``slab_field(k0, nk, label)`` gives a slab of the field (node layers include the padding)."""
    grid = field.grid
    ni, nj, n_layers = grid.nodes
    for k0, nk, last in slabs(n_layers, per_slab):
        hi = k0 + nk if last else k0 + nk - 1
        lo, hi = max(k0, 1), min(hi, grid.n[2] + 1)
        vol = np.zeros((max(hi - lo, 0), nj - 2, ni - 2), dtype=np.uint8)
        for lab, _ in groups:
            f = slab_field(k0, nk, lab)[lo - k0:hi - k0, 1:nj - 1, 1:ni - 1]
            vol[(f < 0) & (vol == 0)] = 1 if lab is None else lab
        yield vol
