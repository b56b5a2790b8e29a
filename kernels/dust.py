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

from .errors import ERR_NAN, ERR_PENETRATION
from .laws import kelvin_voigt_accel
from .periodic import min_image, neighbour_loops, wrap_xy

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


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


@wp.struct
class ColumnQuery:
    """A falling sphere's offset below its body centre (m), the sphere diameter (m), the frozen centres."""

    oz: wp.float64
    d: wp.float64
    fz_x: wp.array(dtype=wp.vec3d)


@wp.func(inline=True)
def column_neighbour(best: wp.float64, c: ColumnQuery, j: int, qs: wp.vec3d, dw: wp.vec3d):
    """The body centre's rest height on frozen sphere j (at in-plane offset dw from qs), if higher."""
    return wp.max(best, rest_height(qs[0], qs[1], c.oz, qs[0] + dw[0], qs[1] + dw[1], c.fz_x[j][2], c.d))


column_grid, column_brute = neighbour_loops(column_neighbour)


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
    cq = ColumnQuery()
    cq.oz = o[2]
    cq.d = d
    cq.fz_x = fz_x
    start = int(0)
    if use_grid == 1:
        start = n_grid
        best = column_grid(best, cq, grid, col_w, p, d, lx, ly)
    best = column_brute(best, cq, start, n_all, fz_x, p, lx, ly)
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


@wp.struct
class PairQuery:
    """Sphere k, the sphere diameter (m) and the body of every sphere."""

    k: int
    d: wp.float64
    body: wp.array(dtype=wp.int32)


@wp.func(inline=True)
def pair_neighbour(worst: wp.float64, c: PairQuery, j: int, qs: wp.vec3d, dw: wp.vec3d):
    """The overlap of spheres k and j of different bodies, as a fraction of d, if the largest yet."""
    if c.body[j] != c.body[c.k]:
        worst = wp.max(worst, (c.d - wp.length(dw)) / c.d)
    return worst


pair_grid, _pair_brute = neighbour_loops(pair_neighbour)


@wp.kernel
def sphere_pair_overlap(x: wp.array(dtype=wp.vec3d), body: wp.array(dtype=wp.int32), grid: wp.uint64,
                        d: wp.float64, lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.float32)):
    """out[0] = largest overlap (fraction of d) between spheres of different bodies (3-D grid over
    the wrapped centres ``x``, periodic images queried near the edges)."""
    k = wp.tid()
    c = PairQuery()
    c.k = k
    c.d = d
    c.body = body
    worst = pair_grid(wp.float64(0.0), c, grid, x, x[k], d, lx, ly)
    wp.atomic_max(out, 0, wp.float32(worst))


# ---------------------------------------------------------------- dynamic mode (time-stepped reference)
# Bodies in flight occupy slots of k spheres: sphere i belongs to slot i // k. ``state`` per slot:
# 0 empty, 1 flying, 2 landed this frame (the host moves landed bodies into the frozen deposit at
# the end of the frame). The step is RK4 (the dissertation's integrator) on every sphere with
# Kelvin–Voigt bonds between all sphere pairs of a body, then the non-penetration correction.

@wp.kernel
def rk4_stage(x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), kx_in: wp.array(dtype=wp.vec3d),
              kv_in: wp.array(dtype=wp.vec3d), c: wp.float64, dt: wp.array(dtype=wp.float64),
              off: wp.array(dtype=wp.vec3d), state: wp.array(dtype=wp.int32), k: int,
              ks: wp.float64, kd: wp.float64, g: wp.vec3d,
              kx_out: wp.array(dtype=wp.vec3d), kv_out: wp.array(dtype=wp.vec3d)):
    """One RK4 stage: derivatives at (x + c·dt·kx_in, v + c·dt·kv_in). ``off`` are the spheres'
    rest offsets in their body (their differences are the bond rest lengths); ``g`` the body force
    per mass (m/s²); κ_s ``ks`` (s⁻²), κ_d ``kd`` (s⁻¹)."""
    i = wp.tid()
    b = i / k
    if state[b] != 1:
        kx_out[i] = wp.vec3d()
        kv_out[i] = wp.vec3d()
        return
    h = c * dt[0]
    xi = x[i] + h * kx_in[i]
    vi = v[i] + h * kv_in[i]
    a = g
    for jj in range(k):
        j = b * k + jj
        if j != i:
            a = a + kelvin_voigt_accel(xi, x[j] + h * kx_in[j], vi, v[j] + h * kv_in[j],
                                       wp.length(off[i] - off[j]), ks, kd)
    kx_out[i] = vi
    kv_out[i] = a


@wp.kernel
def rk4_combine(x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), dt: wp.array(dtype=wp.float64),
                state: wp.array(dtype=wp.int32), k: int,
                k1x: wp.array(dtype=wp.vec3d), k1v: wp.array(dtype=wp.vec3d), k2x: wp.array(dtype=wp.vec3d),
                k2v: wp.array(dtype=wp.vec3d), k3x: wp.array(dtype=wp.vec3d), k3v: wp.array(dtype=wp.vec3d),
                k4x: wp.array(dtype=wp.vec3d), k4v: wp.array(dtype=wp.vec3d), err: wp.array(dtype=wp.int32)):
    """x, v += dt/6 (k1 + 2 k2 + 2 k3 + k4) for flying spheres; NaN sets ERR_NAN."""
    i = wp.tid()
    if state[i / k] != 1:
        return
    s = dt[0] / wp.float64(6.0)
    two = wp.float64(2.0)
    xn = x[i] + s * (k1x[i] + two * k2x[i] + two * k3x[i] + k4x[i])
    vn = v[i] + s * (k1v[i] + two * k2v[i] + two * k3v[i] + k4v[i])
    if not (wp.isfinite(xn) and wp.isfinite(vn)):
        wp.atomic_or(err, 0, ERR_NAN)
    x[i] = xn
    v[i] = vn


@wp.func
def push_out(p: wp.vec3d, q: wp.vec3d, d: wp.float64, lx: wp.float64, ly: wp.float64):
    """(p moved along the line of centres to distance d from q if closer (minimum image), overlap / d)."""
    dv = min_image(p - q, lx, ly)
    dist = wp.length(dv)
    pen = wp.float64(0.0)
    if dist < d and dist > wp.float64(0.0):
        pen = (d - dist) / d
        p = p + dv * ((d - dist) / dist)
    return p, pen


@wp.struct
class PushOut:
    """A flying sphere's corrected centre (m) and its deepest overlap so far (fraction of d)."""

    p: wp.vec3d
    worst: wp.float64


@wp.struct
class PushQuery:
    """The sphere diameter, the domain (m) and the frozen centres."""

    d: wp.float64
    lx: wp.float64
    ly: wp.float64
    fz_x: wp.array(dtype=wp.vec3d)


@wp.func(inline=True)
def push_neighbour(acc: PushOut, c: PushQuery, j: int, qs: wp.vec3d, dw: wp.vec3d):
    """Push the sphere out of frozen sphere j (:func:`push_out`, from its current centre)."""
    p, pen = push_out(acc.p, c.fz_x[j], c.d, c.lx, c.ly)
    acc.p = p
    acc.worst = wp.max(acc.worst, pen)
    return acc


push_grid, push_brute = neighbour_loops(push_neighbour)


@wp.kernel
def dynamic_contacts(x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), state: wp.array(dtype=wp.int32),
                     k: int, d: wp.float64, fz_x: wp.array(dtype=wp.vec3d), grid: wp.uint64, use_grid: int,
                     n_grid: wp.array(dtype=wp.int32), n_all: wp.array(dtype=wp.int32), lx: wp.float64,
                     ly: wp.float64, pen_tol: wp.float64, err: wp.array(dtype=wp.int32)):
    """Non-penetration (dissertation ch. 5.3.2): a flying sphere closer than d to a frozen sphere is
    moved apart along their line of centres to exactly d, one below z = d/2 is lifted onto the
    substrate, and its body lands (state 2: it stops and the host freezes it). Frozen spheres come
    from the 3-D ``grid`` (first ``n_grid``; periodic images near the edges) and a loop over
    [n_grid, n_all); ``use_grid`` = 0 loops over all (the brute-force oracle). An overlap beyond
    ``pen_tol`` · d in one step sets ERR_PENETRATION (the step is too long for the speed)."""
    i = wp.tid()
    b = i / k
    if state[b] == 0:  # landed bodies are checked too: another sphere may have flagged the body first
        return
    p = x[i]
    worst = wp.float64(0.0)
    half = wp.float64(0.5) * d
    if p[2] < half:
        worst = (half - p[2]) / d
        p = wp.vec3d(p[0], p[1], half)
    pw = wrap_xy(p, lx, ly)
    acc = PushOut()
    acc.p = p
    acc.worst = worst
    c = PushQuery()
    c.d = d
    c.lx = lx
    c.ly = ly
    c.fz_x = fz_x
    start = int(0)
    if use_grid == 1:  # the grid holds exactly the first n_grid
        start = n_grid[0]
        acc = push_grid(acc, c, grid, fz_x, pw, d, lx, ly)
    acc = push_brute(acc, c, start, n_all[0], fz_x, pw, lx, ly)
    p = acc.p
    worst = acc.worst
    if worst > wp.float64(0.0):
        x[i] = p
        state[b] = 2
        if worst > pen_tol:
            wp.atomic_or(err, 0, ERR_PENETRATION)


@wp.kernel
def stop_landed(v: wp.array(dtype=wp.vec3d), state: wp.array(dtype=wp.int32), k: int,
                speed: wp.array(dtype=wp.float32)):
    """Landed bodies stop (v = 0); ``speed[0]`` = max speed of the flying ones (zeroed by the host)."""
    i = wp.tid()
    s = state[i / k]
    if s == 2:
        v[i] = wp.vec3d()
    elif s == 1:
        wp.atomic_max(speed, 0, wp.float32(wp.length(v[i])))
