"""Kernels for rigid spheres that freeze at first contact (spacer particles, ch. 4).

A sphere released above the deposit falls straight down and freezes where it first touches a
solid, so its resting height is found exactly, without time stepping: the highest z at which the
sphere, centred on its vertical line, touches any frozen capsule, frozen sphere or the substrate.
"""

import warp as wp

from .laws import closest_segment_segment
from .periodic import min_image

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def touch_height(cx: wp.float64, cy: wp.float64, R: wp.float64, p0: wp.vec3d, p1: wp.vec3d):
    """Highest centre height (m) at which a point on the vertical line (cx, cy) is within R of the
    segment p0–p1, or −1 if the line never comes within R.

    Along the segment p(s), the touching height is f(s) = p_z(s) + sqrt(R² − h(s)²), h the
    horizontal distance from the line; f is concave where defined (a linear plus the square root of
    a concave quadratic), so a golden-section search on the interval where h ≤ R finds its maximum.
    """
    none = wp.float64(-1.0)
    ax = cx - p0[0]
    ay = cy - p0[1]
    bx = p1[0] - p0[0]
    by = p1[1] - p0[1]
    B = bx * bx + by * by
    c1 = ax * bx + ay * by
    a2 = ax * ax + ay * ay
    R2 = R * R
    lo = wp.float64(0.0)
    hi = wp.float64(1.0)
    if B <= wp.float64(1e-30):
        if a2 > R2:
            return none
        return wp.max(p0[2], p1[2]) + wp.sqrt(R2 - a2)
    disc = c1 * c1 - B * (a2 - R2)
    if disc < wp.float64(0.0):
        return none
    sq = wp.sqrt(disc)
    lo = wp.max(lo, (c1 - sq) / B)
    hi = wp.min(hi, (c1 + sq) / B)
    if lo > hi:
        return none
    g = wp.float64(0.6180339887498949)
    for _ in range(80):
        m1 = hi - g * (hi - lo)
        m2 = lo + g * (hi - lo)
        f1 = p0[2] + m1 * (p1[2] - p0[2]) + wp.sqrt(wp.max(R2 - (a2 - wp.float64(2.0) * m1 * c1 + m1 * m1 * B),
                                                             wp.float64(0.0)))
        f2 = p0[2] + m2 * (p1[2] - p0[2]) + wp.sqrt(wp.max(R2 - (a2 - wp.float64(2.0) * m2 * c1 + m2 * m2 * B),
                                                             wp.float64(0.0)))
        if f1 < f2:
            lo = m1
        else:
            hi = m2
    s = wp.float64(0.5) * (lo + hi)
    return p0[2] + s * (p1[2] - p0[2]) + wp.sqrt(wp.max(R2 - (a2 - wp.float64(2.0) * s * c1 + s * s * B),
                                                         wp.float64(0.0)))


@wp.kernel
def drop_on_capsules(c: wp.vec3d, rs: wp.float64, fz_x: wp.array(dtype=wp.vec3d), fz_w: wp.array(dtype=wp.vec3d),
                     fz_next: wp.array(dtype=wp.int32), fz_r: wp.array(dtype=wp.float64), lx: wp.float64,
                     ly: wp.float64, out: wp.array(dtype=wp.float64)):
    """out[0] = max(out[0], touching height of a sphere (radius rs, on the vertical through c's
    x, y) on frozen capsule tid), minimum image in x, y."""
    k = wp.tid()
    p0 = c + min_image(fz_w[k] - c, lx, ly)
    p1 = p0
    if fz_next[k] >= 0:
        p1 = p0 + (fz_x[fz_next[k]] - fz_x[k])
    R = rs + fz_r[k]
    # cheap reject: the capsule's first bead is farther than its length + R in plan
    dx = p0[0] - c[0]
    dy = p0[1] - c[1]
    reach = R + wp.length(p1 - p0)
    if dx * dx + dy * dy > reach * reach:
        return
    h = touch_height(c[0], c[1], R, p0, p1)
    if h > wp.float64(0.0):
        wp.atomic_max(out, 0, h)


@wp.kernel
def drop_on_spheres(c: wp.vec3d, rs: wp.float64, sp_x: wp.array(dtype=wp.vec3d), sp_r: wp.array(dtype=wp.float64),
                    lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.float64)):
    """As :func:`drop_on_capsules` for frozen sphere tid."""
    k = wp.tid()
    p = c + min_image(sp_x[k] - c, lx, ly)
    h = touch_height(c[0], c[1], rs + sp_r[k], p, p)
    if h > wp.float64(0.0):
        wp.atomic_max(out, 0, h)


@wp.kernel
def sphere_overlap(sp_x: wp.array(dtype=wp.vec3d), sp_r: wp.array(dtype=wp.float64), n_sp: int,
                   fz_x: wp.array(dtype=wp.vec3d), fz_w: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
                   fz_r: wp.array(dtype=wp.float64), n_fz: int, lx: wp.float64, ly: wp.float64,
                   out: wp.array(dtype=wp.float32)):
    """out[0] = largest overlap of frozen sphere tid with any frozen capsule or later sphere, as a
    fraction of the contact distance (brute force: spheres are few)."""
    s = wp.tid()
    c = sp_x[s]
    worst = wp.float64(0.0)
    for k in range(n_fz):
        p0 = c + min_image(fz_w[k] - c, lx, ly)
        p1 = p0
        if fz_next[k] >= 0:
            p1 = p0 + (fz_x[fz_next[k]] - fz_x[k])
        rc = sp_r[s] + fz_r[k]
        res = closest_segment_segment(c, c, p0, p1)
        worst = wp.max(worst, (rc - res[2]) / rc)
    for j in range(s + 1, n_sp):
        d = min_image(sp_x[j] - c, lx, ly)
        rc = sp_r[s] + sp_r[j]
        worst = wp.max(worst, (rc - wp.length(d)) / rc)
    wp.atomic_max(out, 0, wp.float32(worst))
