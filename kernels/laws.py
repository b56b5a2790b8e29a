"""Interaction laws, each written once as a ``@wp.func`` (float64, SI units).

- :func:`kelvin_voigt_accel`: spring and parallel damper between two beads (dissertation Eq. 2.12–2.13).
- :func:`closest_segment_segment`: closest points of two segments (the capsule contact geometry);
  :func:`capsules_near`: which capsules of a bead come near a segment (the contact lists' filter);
  :func:`bead_reach`, :func:`in_reach`: the cheap bound that proves a pair out of contact (or out of a
  list's margin) before either is computed.
(The periodic minimum image is in :mod:`.periodic`.)
"""

import warp as wp

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.func
def kelvin_voigt_accel(xi: wp.vec3d, xj: wp.vec3d, vi: wp.vec3d, vj: wp.vec3d,
                       rest: wp.float64, ks: wp.float64, kd: wp.float64):
    """Acceleration (m/s²) on bead i from its spring-damper to bead j.

    The constants are normalized by the bead mass (dissertation): ``ks`` κ_s in N/(m·kg) = s⁻²,
    ``kd`` κ_d in N·s/(m·kg) = s⁻¹. Spring: -κ_s (|x_i − x_j| − l_r) (x_i − x_j)/|x_i − x_j|
    (Eq. 2.12); damper: −κ_d (v_i − v_j) on the full relative velocity, as Eq. 2.13 prints it (it
    damps relative transverse motion too, i.e. bending oscillations).
    """
    d = xi - xj
    l = wp.length(d)
    a = -kd * (vi - vj)
    if l > wp.float64(0.0):
        a = a - ks * (l - rest) / l * d
    return a


@wp.func
def closest_segment_segment(p1: wp.vec3d, q1: wp.vec3d, p2: wp.vec3d, q2: wp.vec3d):
    """Closest points of segments p1–q1 and p2–q2 (Ericson, Real-Time Collision Detection §5.1.9).

    Returns ``vec3d(s, t, dist)``: parameters s, t in [0, 1] of the closest points
    c1 = p1 + s (q1 − p1), c2 = p2 + t (q2 − p2), and their distance (m). Degenerate segments
    (a point, p == q) are handled, so a sphere is a capsule of zero length.
    """
    eps = wp.float64(1e-30)
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = zero
    t = zero
    if a <= eps and e <= eps:
        s = zero
        t = zero
    elif a <= eps:
        s = zero
        t = wp.clamp(f / e, zero, one)
    else:
        c = wp.dot(d1, r)
        if e <= eps:
            t = zero
            s = wp.clamp(-c / a, zero, one)
        else:
            b = wp.dot(d1, d2)
            denom = a * e - b * b
            if denom > eps * a * e:
                s = wp.clamp((b * f - c * e) / denom, zero, one)
            else:
                s = zero  # parallel: any s works, pick p1's end
            t = (b * s + f) / e
            if t < zero:
                t = zero
                s = wp.clamp(-c / a, zero, one)
            elif t > one:
                t = one
                s = wp.clamp((b - c) / a, zero, one)
    c1 = p1 + s * d1
    c2 = p2 + t * d2
    return wp.vec3d(s, t, wp.length(c1 - c2))


@wp.func
def friction_fraction(slip: wp.float64, mu: wp.float64, depth: wp.float64):
    """Coulomb friction at the position level: the fraction of a contact's tangential step ``slip`` (m)
    taken back when the contact removes an overlap ``depth`` (m) — all of it while the contact sticks
    (slip ≤ μ·depth), else μ·depth / slip (it slides by the rest; Macklin et al. 2014, eq. 24)."""
    r = wp.float64(1.0)
    if slip > mu * depth:
        r = mu * depth / slip
    return r


#: every capsule of a bead (the bits of :func:`capsules_near`): what a contact test without a list filter uses
CAPS_ALL = wp.constant(3)


@wp.func
def capsules_near(x: wp.array(dtype=wp.vec3d), i: int, f: int, l: int, p0: wp.vec3d, p1: wp.vec3d,
                  rc: wp.float64, margin: wp.float64):
    """Which capsules of bead i (positions ``x``, m; chain range f..l) have their axis closer than the
    contact distance ``rc`` plus ``margin`` (m) to segment p0–p1, as bits: 1 = the capsule to bead
    i − 1 (or the bead itself if it is a sphere, f == l), 2 = the capsule to bead i + 1."""
    # the slack covers rounding in the distances, ~1e-16 of the coordinates
    lim = rc + margin * wp.float64(1.000001)
    xi = x[i]
    caps = int(0)
    if f == l:
        if closest_segment_segment(xi, xi, p0, p1)[2] < lim:
            caps = 1
    else:
        if i > f:
            if closest_segment_segment(x[i - 1], xi, p0, p1)[2] < lim:
                caps = 1
        if i < l:
            if closest_segment_segment(xi, x[i + 1], p0, p1)[2] < lim:
                caps = caps + 2
    return caps


@wp.func
def bead_reach(i: int, f: int, l: int, x: wp.array(dtype=wp.vec3d)):
    """R (m): every point of bead i's capsules (positions ``x``, m; chain range f..l) lies within R of x_i
    (the longer of its two bonds; 0 for a sphere)."""
    xi = x[i]
    rr = wp.float64(0.0)
    if i > f:
        rr = wp.length(xi - x[i - 1])
    if i < l:
        rr = wp.max(rr, wp.length(x[i + 1] - xi))
    return rr


@wp.func
def in_reach(d: wp.vec3d, reach: wp.float64, axis: wp.vec3d, rk: wp.float64):
    """Whether a capsule of axis ``axis`` and radius ``rk`` whose midpoint lies at ``d`` from a bead (m) may touch
    the bead's capsules, which lie within ``reach`` of it (:func:`bead_reach` + r_i, m): |d| under reach + half
    the axis + rk. False proves that no capsule test of the pair can find a contact, so skipping it changes
    nothing; it is the cheap test most list entries fail (a list holds what may come within the frame's margin,
    ~3 d_f on a settling curl; there <1 % of the entries pass the capsule test's own broad phase)."""
    lim = (reach + wp.float64(0.5) * wp.length(axis) + rk) * wp.float64(1.000001)  # the slack covers rounding
    return wp.dot(d, d) < lim * lim
