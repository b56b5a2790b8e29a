"""Top-surface height maps of the deposit (m, float32 cells of side ``cell``, periodic in x, y) and
the column tests that place the next body above what is there."""

import warp as wp

from .periodic import min_image

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def raster_capsule(p0: wp.vec3d, p1: wp.vec3d, r: wp.float64, cell: wp.float64, nx: int, ny: int,
                   hmap: wp.array2d(dtype=wp.float32)):
    """Raise the height map to the top of capsule p0–p1 (radius r, m): its axis is sampled at
    ≤ cell/2; each sample's sphere raises the cells whose centres it covers to z + sqrt(r² − ρ²)."""
    seg = wp.length(p1 - p0)
    ns = int(wp.ceil(seg / (wp.float64(0.5) * cell))) + 1
    reach = int(wp.ceil(r / cell)) + 1
    for s in range(ns):
        t = wp.float64(0.0)
        if ns > 1:
            t = wp.float64(s) / wp.float64(ns - 1)
        p = p0 + t * (p1 - p0)
        cx = int(wp.floor(p[0] / cell))
        cy = int(wp.floor(p[1] / cell))
        for ix in range(cx - reach, cx + reach + 1):
            for iy in range(cy - reach, cy + reach + 1):
                dx = (wp.float64(ix) + wp.float64(0.5)) * cell - p[0]
                dy = (wp.float64(iy) + wp.float64(0.5)) * cell - p[1]
                rho2 = dx * dx + dy * dy
                if rho2 < r * r:
                    z = p[2] + wp.sqrt(r * r - rho2)
                    jx = ((ix % nx) + nx) % nx
                    jy = ((iy % ny) + ny) % ny
                    wp.atomic_max(hmap, jx, jy, wp.float32(z))


@wp.kernel
def raster_height(
    fz_x: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32), fz_r: wp.array(dtype=wp.float64),
    offset: int, cell: wp.float64, nx: int, ny: int, hmap: wp.array2d(dtype=wp.float32),
):
    """Top-surface height map: ``hmap[ix, iy]`` = max z (m) of the solid above cell centre
    ((ix + ½)·cell, (iy + ½)·cell), from frozen capsule ``offset + tid`` (periodic in x, y)."""
    k = offset + wp.tid()
    p0 = fz_x[k]
    p1 = p0
    kn = fz_next[k]
    if kn >= 0:
        p1 = fz_x[kn]
    raster_capsule(p0, p1, fz_r[k], cell, nx, ny, hmap)


@wp.kernel
def raster_spheres(sp_x: wp.array(dtype=wp.vec3d), sp_r: wp.array(dtype=wp.float64), offset: int,
                   cell: wp.float64, nx: int, ny: int, hmap: wp.array2d(dtype=wp.float32)):
    """The height map raised over frozen sphere ``offset + tid``."""
    k = offset + wp.tid()
    raster_capsule(sp_x[k], sp_x[k], sp_r[k], cell, nx, ny, hmap)


@wp.kernel
def footprint_height(
    x: wp.array(dtype=wp.vec3d), radius: wp.array(dtype=wp.float64), cell: wp.float64, nx: int, ny: int,
    hmap: wp.array2d(dtype=wp.float32), out: wp.array(dtype=wp.float32),
):
    """out[0] = highest deposit surface (m) under the discs of the mobile beads (plus one cell)."""
    i = wp.tid()
    p = x[i]
    reach = int(wp.ceil(radius[i] / cell)) + 1
    cx = int(wp.floor(p[0] / cell))
    cy = int(wp.floor(p[1] / cell))
    h = wp.float32(0.0)
    for ix in range(cx - reach, cx + reach + 1):
        for iy in range(cy - reach, cy + reach + 1):
            jx = ((ix % nx) + nx) % nx
            jy = ((iy % ny) + ny) % ny
            h = wp.max(h, hmap[jx, jy])
    wp.atomic_max(out, 0, h)


@wp.kernel
def mobile_footprint_height(
    x: wp.array(dtype=wp.vec3d), radius: wp.array(dtype=wp.float64), chain: wp.array(dtype=wp.int32),
    chain_on: wp.array(dtype=wp.int32), a0: int, a1: int, n: int, lx: wp.float64, ly: wp.float64,
    out: wp.array(dtype=wp.float32),
):
    """out[0] = highest top (m) of the other fibres in flight under the discs of beads
    ``a0 + tid`` (< a1): every bead j outside [a0, a1) of an active chain whose disc overlaps
    (minimum image, in plane). Brute force over the ``n`` mobile beads: runs once per placement."""
    i = a0 + wp.tid()
    p = x[i]
    h = wp.float32(0.0)
    for j in range(n):
        if (j < a0 or j >= a1) and chain_on[chain[j]] != 0:
            d = min_image(x[j] - p, lx, ly)
            rc = radius[i] + radius[j]
            if d[0] * d[0] + d[1] * d[1] < rc * rc:
                h = wp.max(h, wp.float32(x[j][2] + radius[j]))
    wp.atomic_max(out, 0, h)


@wp.kernel
def column_blocked(
    x: wp.array(dtype=wp.vec3d), radius: wp.array(dtype=wp.float64), chain: wp.array(dtype=wp.int32),
    chain_on: wp.array(dtype=wp.int32), c: wp.vec3d, rs: wp.float64, lx: wp.float64, ly: wp.float64,
    out: wp.array(dtype=wp.int32),
):
    """out[0] = 1 if mobile bead ``tid`` (of an active chain) lies in the vertical column of a sphere
    of radius ``rs`` (m) at in-plane position ``c`` (m): a spacer released there now could meet it."""
    j = wp.tid()
    if chain_on[chain[j]] != 0:
        d = min_image(x[j] - c, lx, ly)
        rc = rs + radius[j]
        if d[0] * d[0] + d[1] * d[1] < rc * rc:
            out[0] = 1
