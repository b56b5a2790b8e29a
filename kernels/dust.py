"""Kernels of the ballistic dust engine: a rigid body of equal spheres falling straight down.

Every sphere of a falling body has the same acceleration (body force and deposition velocity are
vertical), so the body translates rigidly along −z and its first contact is exact: the body's
centre comes to rest at the highest z_c such that every sphere i (offset o_i from the centre) is
clear of every frozen sphere j: z_c = max over i, j of (z_j + sqrt((2r)² − h_ij²) − o_i,z) for
horizontal distance h_ij < 2r, and of the substrate r − o_i,z.

Frozen spheres are found through a hash grid over their centres projected to z = 0 (``col_w``:
wrapped (x, y, 0)), so one query of radius 2r at a sphere's (x, y) returns its whole column;
spheres frozen since the last grid build are checked in a loop (``recent`` range).
"""

import warp as wp

from .deposit import image_ok, image_shift, wrap_xy
from .laws import min_image


@wp.func
def rest_height(px: wp.float64, py: wp.float64, oz: wp.float64, qx: wp.float64, qy: wp.float64, qz: wp.float64,
                d: wp.float64):
    """Centre height at which a falling sphere (at x, y = px, py; offset oz from the body centre)
    touches a frozen sphere at q (both of diameter d), or −1e30 if their columns miss."""
    dx = px - qx
    dy = py - qy
    h2 = dx * dx + dy * dy
    out = wp.float64(-1e30)
    if h2 < d * d:
        out = qz + wp.sqrt(d * d - h2) - oz
    return out


@wp.kernel
def body_rest_height(
    c: wp.vec3d, offs: wp.array(dtype=wp.vec3d), d: wp.float64,
    fz_x: wp.array(dtype=wp.vec3d), col_w: wp.array(dtype=wp.vec3d), grid: wp.uint64, use_grid: int,
    n_grid: int, n_all: int, lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.float64),
):
    """out[0] = max(out[0], highest rest height of the body centre (x, y = c) over its sphere tid).

    ``use_grid`` = 1: grid for the first ``n_grid`` frozen spheres, a loop for [n_grid, n_all);
    ``use_grid`` = 0: a loop over all (the brute-force oracle). ``fz_x`` are frozen centres
    (wrapped into the domain), minimum image in x, y.
    """
    i = wp.tid()
    o = offs[i]
    p = wrap_xy(wp.vec3d(c[0] + o[0], c[1] + o[1], wp.float64(0.0)), lx, ly)
    best = wp.float64(0.5) * d - o[2]  # the substrate
    start = int(0)
    if use_grid == 1:
        start = n_grid
        for m in range(9):  # the periodic images that reach into the domain
            if image_ok(p, m, d, lx, ly):
                qs = p + image_shift(m, lx, ly)
                query = wp.hash_grid_query(grid, qs, d)
                j = int(0)
                while wp.hash_grid_query_next(query, j):
                    q = fz_x[j]
                    dw = col_w[j] - qs
                    best = wp.max(best, rest_height(qs[0], qs[1], o[2], qs[0] + dw[0], qs[1] + dw[1],
                                                    q[2], d))
    for j in range(start, n_all):
        q = fz_x[j]
        dw = min_image(q - p, lx, ly)
        best = wp.max(best, rest_height(p[0], p[1], o[2], p[0] + dw[0], p[1] + dw[1], q[2], d))
    wp.atomic_max(out, 0, best)


@wp.kernel
def place_body(c: wp.vec3d, offs: wp.array(dtype=wp.vec3d), body: int, offset: int, lx: wp.float64, ly: wp.float64,
               fz_x: wp.array(dtype=wp.vec3d), col_w: wp.array(dtype=wp.vec3d), fz_body: wp.array(dtype=wp.int32)):
    """Freeze the body's spheres at centre ``c`` (z = rest height) into slots ``offset + tid``."""
    i = wp.tid()
    p = wrap_xy(c + offs[i], lx, ly)
    fz_x[offset + i] = p
    col_w[offset + i] = wp.vec3d(p[0], p[1], wp.float64(0.0))
    fz_body[offset + i] = body


@wp.kernel
def sphere_pair_overlap(x: wp.array(dtype=wp.vec3d), body: wp.array(dtype=wp.int32), grid: wp.uint64,
                        d: wp.float64, lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.float32)):
    """out[0] = largest overlap (fraction of d) between spheres of different bodies (3-D grid over
    the wrapped centres ``x``, periodic images queried near the edges)."""
    k = wp.tid()
    q = x[k]
    worst = wp.float64(0.0)
    for m in range(9):  # the periodic images that reach into the domain
        if image_ok(q, m, d, lx, ly):
            qs = q + image_shift(m, lx, ly)
            query = wp.hash_grid_query(grid, qs, d)
            j = int(0)
            while wp.hash_grid_query_next(query, j):
                if body[j] != body[k]:
                    worst = wp.max(worst, (d - wp.length(x[j] - qs)) / d)
    wp.atomic_max(out, 0, wp.float32(worst))
