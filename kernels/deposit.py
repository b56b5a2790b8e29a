"""Kernels of the deposition engine (fibres as bead chains; spheres are one-bead chains).

Conventions (all SI, float64 unless said):
- Mobile beads (the incoming bodies): positions ``x`` / velocities ``v`` (N, vec3d, m and m/s),
  stored *unwrapped* so a chain is continuous across the periodic boundary; ``first``/``last``
  (N, int32) are the index range of the bead's chain; ``radius`` (N, m).
- Frozen deposit: bead positions ``fz_x`` (M, vec3d, unwrapped per body), their wrapped copies
  ``fz_w`` (the hash-grid points, in [0, Lx) × [0, Ly)), ``fz_next`` (M, int32: the next bead of the
  same fibre, −1 at a chain's end), ``fz_r`` (M, m), ``fz_body`` (M, int32). Frozen element k is the
  capsule from bead k to bead ``fz_next[k]`` (a sphere when −1).
- Error word ``err`` (int32[1]) bits: see ``ERR_*``; set on the device, checked by the host.
"""

import warp as wp

from .laws import closest_segment_segment, kelvin_voigt_accel, min_image

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})

ERR_NAN = 1
ERR_PENETRATION = 2
ERR_ESCAPED = 4
ERR_CAPACITY = 8


@wp.func
def chain_accel(i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
                rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64),
                ks: wp.float64, kd: wp.float64):
    """Acceleration (m/s²) of bead i from its Kelvin–Voigt bonds to i±1 (rest length
    ``rest1[min]``) and i±2 (``rest2[min]``) within its chain."""
    f = first[i]
    l = last[i]
    xi = x[i]
    vi = v[i]
    a = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    if i - 1 >= f:
        a = a + kelvin_voigt_accel(xi, x[i - 1], vi, v[i - 1], rest1[i - 1], ks, kd)
    if i + 1 <= l:
        a = a + kelvin_voigt_accel(xi, x[i + 1], vi, v[i + 1], rest1[i], ks, kd)
    if i - 2 >= f:
        a = a + kelvin_voigt_accel(xi, x[i - 2], vi, v[i - 2], rest2[i - 2], ks, kd)
    if i + 2 <= l:
        a = a + kelvin_voigt_accel(xi, x[i + 2], vi, v[i + 2], rest2[i], ks, kd)
    return a


@wp.kernel
def integrate_chains(
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
    first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
    rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64),
    ks: wp.float64, kd: wp.float64, accel_ext: wp.vec3d, dt: wp.float64,
    chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
):
    """Symplectic (semi-implicit) Euler step of the Kelvin–Voigt chains (:func:`chain_accel`);
    ``accel_ext`` is the body force per mass (m/s²). Beads of chains with ``chain_on[chain[i]]``
    = 0 (idle slots) are copied unchanged. Reads x, v; writes x_out, v_out."""
    i = wp.tid()
    if chain_on[chain[i]] == 0:
        x_out[i] = x[i]
        v_out[i] = v[i]
        return
    a = accel_ext + chain_accel(i, x, v, first, last, rest1, rest2, ks, kd)
    vn = v[i] + a * dt
    v_out[i] = vn
    x_out[i] = x[i] + vn * dt


@wp.func
def wrap_xy(p: wp.vec3d, lx: wp.float64, ly: wp.float64):
    """Position folded into [0, lx) × [0, ly) (z unchanged)."""
    return wp.vec3d(p[0] - lx * wp.floor(p[0] / lx), p[1] - ly * wp.floor(p[1] / ly), p[2])


@wp.func
def image_needed(q: wp.float64, s: int, radius: wp.float64, size: wp.float64):
    """Whether the periodic image q + s·size of a query coordinate reaches into [0, size)."""
    ok = True
    if s == 1:
        ok = q < radius
    elif s == -1:
        ok = q >= size - radius
    return ok


@wp.func
def image_ok(q: wp.vec3d, m: int, radius: wp.float64, lx: wp.float64, ly: wp.float64):
    """Whether periodic image m (0..8: shifts (m // 3 − 1, m % 3 − 1) periods) of a query point
    ``q`` in the domain reaches into [0, lx) × [0, ly) within ``radius``."""
    return image_needed(q[0], m // 3 - 1, radius, lx) and image_needed(q[1], m % 3 - 1, radius, ly)


@wp.func
def image_shift(m: int, lx: wp.float64, ly: wp.float64):
    """The in-plane shift (m) of periodic image m (see :func:`image_ok`)."""
    return wp.vec3d(wp.float64(m // 3 - 1) * lx, wp.float64(m % 3 - 1) * ly, wp.float64(0.0))


@wp.struct
class ContactSum:
    """Jacobi accumulators of one bead's contact corrections."""

    dx: wp.vec3d  # position correction, m
    dv: wp.vec3d  # velocity correction, m/s
    w: wp.float64  # summed constraint weights of this bead
    pen: wp.float64  # deepest penetration seen, as a fraction of the contact distance


@wp.func
def capsule_contact(acc: ContactSum, xa: wp.vec3d, xb: wp.vec3d, va: wp.vec3d, vb: wp.vec3d,
                    i_is_a: int, ri: wp.float64, p0: wp.vec3d, p1: wp.vec3d, rk: wp.float64,
                    mu: wp.float64):
    """The non-penetration law: mobile capsule a–b (radius ri) against a frozen capsule p0–p1 (rk).

    If they overlap by δ at the closest points (parameter u on a–b), the mobile capsule is moved out
    by δ along the contact normal, shared between a and b with weights (1−u), u (the least-norm
    split, divided by (1−u)² + u²), and the approaching normal velocity of the contact point is
    removed (perfectly inelastic) together with up to ``mu`` times as much of its tangential velocity
    (Coulomb friction). Returns the accumulators with bead i's share.
    """
    rc = ri + rk
    # exact broad-phase: the capsules can only touch if their centres are within half-lengths + rc
    half = wp.float64(0.5)
    dm = half * (xa + xb) - half * (p0 + p1)
    reach = half * (wp.length(xb - xa) + wp.length(p1 - p0)) + rc
    if wp.dot(dm, dm) > reach * reach:
        return acc
    res = closest_segment_segment(xa, xb, p0, p1)
    u = res[0]
    dist = res[2]
    if dist < rc:
        one = wp.float64(1.0)
        c1 = xa + u * (xb - xa)
        c2 = p0 + res[1] * (p1 - p0)
        n = wp.vec3d(wp.float64(0.0), wp.float64(0.0), one)
        if dist > rc * wp.float64(1e-9):
            n = (c1 - c2) / dist
        wi = u
        if i_is_a == 1:
            wi = one - u
        denom = (one - u) * (one - u) + u * u
        delta = rc - dist
        acc.dx = acc.dx + (wi * delta / denom) * n
        vc = (one - u) * va + u * vb
        vn = wp.dot(vc, n)
        if vn < wp.float64(0.0):
            # Coulomb friction: the tangential velocity of the contact point loses up to mu times
            # the normal velocity the contact removed (sticks when that is enough)
            vt = vc - vn * n
            vt_len = wp.length(vt)
            dvt = wp.vec3d()
            if vt_len > wp.float64(0.0):
                dvt = -wp.min(vt_len, -mu * vn) / vt_len * vt
            acc.dv = acc.dv + (wi / denom) * (dvt - vn * n)
        acc.w = acc.w + wi
        acc.pen = wp.max(acc.pen, delta / rc)
    return acc


@wp.func
def bead_vs_capsule(acc: ContactSum, i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                    f: int, l: int, ri: wp.float64, p0: wp.vec3d, p1: wp.vec3d, rk: wp.float64,
                    vk: wp.vec3d, mu: wp.float64):
    """All of bead i's capsules (its segments to i−1 and i+1, or itself if it is a sphere) against
    the capsule p0–p1 of radius rk (a sphere when p0 == p1), given in bead i's image and moving at
    ``vk`` (m/s; zero for the frozen deposit): velocities enter relative to it."""
    xi = x[i]
    vi = v[i] - vk
    if f == l:
        acc = capsule_contact(acc, xi, xi, vi, vi, 1, ri, p0, p1, rk, mu)
    else:
        if i > f:
            acc = capsule_contact(acc, x[i - 1], xi, v[i - 1] - vk, vi, 0, ri, p0, p1, rk, mu)
        if i < l:
            acc = capsule_contact(acc, xi, x[i + 1], vi, v[i + 1] - vk, 1, ri, p0, p1, rk, mu)
    return acc


@wp.func
def bead_vs_frozen(acc: ContactSum, i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                   f: int, l: int, ri: wp.float64, dw: wp.vec3d, k: int,
                   fz_x: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
                   fz_r: wp.array(dtype=wp.float64), mu: wp.float64):
    """Bead i against frozen element k, whose first bead lies at displacement ``dw`` (minimum
    image) from bead i."""
    p0 = x[i] + dw
    p1 = p0
    kn = fz_next[k]
    if kn >= 0:
        p1 = p0 + (fz_x[kn] - fz_x[k])
    return bead_vs_capsule(acc, i, x, v, f, l, ri, p0, p1, fz_r[k], wp.vec3d(), mu)


@wp.func
def bead_vs_mobile_segment(acc: ContactSum, i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                           f: int, l: int, ri: wp.float64, j: int, radius: wp.array(dtype=wp.float64),
                           lx: wp.float64, ly: wp.float64, mu: wp.float64, share: wp.float64):
    """Bead i's capsules against the mobile segment j–j+1 (minimum image), velocities relative
    to the segment's mean velocity; bead i takes ``share`` of the correction (:func:`mobile_share`)."""
    if share <= wp.float64(0.0):
        return acc
    xi = x[i]
    p0 = xi + min_image(x[j] - xi, lx, ly)
    p1 = p0 + (x[j + 1] - x[j])
    vs = wp.float64(0.5) * (v[j] + v[j + 1])
    one = ContactSum()
    one.dx = wp.vec3d()
    one.dv = wp.vec3d()
    one.w = wp.float64(0.0)
    one.pen = wp.float64(0.0)
    one = bead_vs_capsule(one, i, x, v, f, l, ri, p0, p1, radius[j], vs, mu)
    acc.dx = acc.dx + share * one.dx
    acc.dv = acc.dv + share * one.dv
    acc.w = acc.w + share * one.w
    acc.pen = wp.max(acc.pen, one.pen)
    return acc


@wp.func
def mobile_share(i: int, j: int, x: wp.array(dtype=wp.vec3d), f: int, l: int, chain: wp.array(dtype=wp.int32),
                 chain_seq: wp.array(dtype=wp.int32)):
    """Bead i's share of the correction against mobile segment j–j+1. Its own chain (a curl
    meeting itself): ½, both sides move. Another fibre in flight: as in serial deposition, where a
    fibre never met the younger ones, a younger fibre lying on an older one takes all of it and
    the older one none — unless the older one is on top (it came down onto a younger fibre beside
    it, which then could be pinned against the deposit): then each takes ½. On top = bead i above
    the segment's midpoint."""
    share = wp.float64(0.5)
    if j < f or j > l:
        up = x[i][2] > wp.float64(0.5) * (x[j][2] + x[j + 1][2])
        if chain_seq[chain[i]] > chain_seq[chain[j]]:  # i is the younger
            if up:
                share = wp.float64(1.0)
        elif up:
            share = wp.float64(0.5)
        else:
            share = wp.float64(0.0)
    return share


@wp.kernel
def project_contacts(
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
    first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32), radius: wp.array(dtype=wp.float64),
    fz_x: wp.array(dtype=wp.vec3d), fz_w: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
    fz_r: wp.array(dtype=wp.float64), n_frozen: wp.array(dtype=wp.int32),
    grid: wp.uint64, use_grid: int, query_radius: wp.float64, lx: wp.float64, ly: wp.float64,
    z_max: wp.array(dtype=wp.float64), mu: wp.float64,
    sp_x: wp.array(dtype=wp.vec3d), sp_r: wp.array(dtype=wp.float64), n_sp: wp.array(dtype=wp.int32),
    sp_grid: wp.uint64, sp_query: wp.array(dtype=wp.float64),
    mob_nbr: wp.array2d(dtype=wp.int32), mob_cnt: wp.array(dtype=wp.int32),
    chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32), chain_seq: wp.array(dtype=wp.int32),
    x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
    max_pen: wp.array(dtype=wp.float32), err: wp.array(dtype=wp.int32),
):
    """Non-penetration correction of every mobile bead against the frozen deposit, the substrate
    and the mobile segments of its list.

    Candidates come from the hash grid over ``fz_w`` (``use_grid`` = 1), queried at the periodic
    images of the bead that reach into the domain, or from a loop over all ``n_frozen`` elements
    (``use_grid`` = 0, the brute-force oracle); both paths keep exactly the elements whose first
    bead lies within ``query_radius`` (minimum image), so they see the same contacts. ``n_frozen``
    and ``z_max`` (escape height, m) are device scalars so a captured graph stays valid as the
    deposit grows. Frozen spheres larger than the query reach (spacers: ``sp_x`` wrapped centres,
    ``sp_r``, count ``n_sp[0]``) come from their own hash grid ``sp_grid`` within ``sp_query[0]``
    (m) of the bead, or from a loop over all of them (``use_grid`` = 0). Mobile contacts
    (a curly fibre with itself, fibres in flight together): bead i against the mobile segments
    starting at ``mob_nbr[i, :mob_cnt[i]]`` (a Verlet list rebuilt every frame; ``mob_cnt`` is all
    zero without one). Beads of idle chains (``chain_on`` 0) are copied unchanged. Jacobi update:
    bead i moves by its summed shares divided by max(1, summed weights). Reads x, v; writes x_out,
    v_out.
    """
    i = wp.tid()
    if chain_on[chain[i]] == 0:
        x_out[i] = x[i]
        v_out[i] = v[i]
        return
    xi = x[i]
    ri = radius[i]
    f = first[i]
    l = last[i]
    acc = ContactSum()
    acc.dx = wp.vec3d()
    acc.dv = wp.vec3d()
    acc.w = wp.float64(0.0)
    acc.pen = wp.float64(0.0)
    q = wrap_xy(xi, lx, ly)
    r2 = query_radius * query_radius
    if use_grid == 1:
        for m in range(9):  # the periodic images that reach into the domain
            if image_ok(q, m, query_radius, lx, ly):
                qs = q + image_shift(m, lx, ly)
                query = wp.hash_grid_query(grid, qs, query_radius)
                k = int(0)
                while wp.hash_grid_query_next(query, k):
                    dw = fz_w[k] - qs
                    if wp.dot(dw, dw) <= r2:
                        acc = bead_vs_frozen(acc, i, x, v, f, l, ri, dw, k, fz_x, fz_next, fz_r, mu)
    else:
        for k in range(n_frozen[0]):
            dw = min_image(fz_w[k] - q, lx, ly)
            if wp.dot(dw, dw) <= r2:
                acc = bead_vs_frozen(acc, i, x, v, f, l, ri, dw, k, fz_x, fz_next, fz_r, mu)
    if use_grid == 1:
        if n_sp[0] > 0:
            rs = sp_query[0]
            for m in range(9):
                if image_ok(q, m, rs, lx, ly):
                    qs = q + image_shift(m, lx, ly)
                    query = wp.hash_grid_query(sp_grid, qs, rs)
                    s = int(0)
                    while wp.hash_grid_query_next(query, s):
                        dw = sp_x[s] - qs
                        if wp.dot(dw, dw) <= rs * rs:
                            c = xi + dw
                            acc = bead_vs_capsule(acc, i, x, v, f, l, ri, c, c, sp_r[s], wp.vec3d(), mu)
    else:
        for s in range(n_sp[0]):
            c = xi + min_image(sp_x[s] - q, lx, ly)
            acc = bead_vs_capsule(acc, i, x, v, f, l, ri, c, c, sp_r[s], wp.vec3d(), mu)
    for m in range(wp.min(mob_cnt[i], mob_nbr.shape[1])):
        j = mob_nbr[i, m]
        acc = bead_vs_mobile_segment(acc, i, x, v, f, l, ri, j, radius, lx, ly, mu,
                                     mobile_share(i, j, x, f, l, chain, chain_seq))
    scale = wp.float64(1.0) / wp.max(acc.w, wp.float64(1.0))
    xn = xi + acc.dx * scale
    vn = v[i] + acc.dv * scale
    # substrate z = 0: bead centres stay at least one radius above it
    if xn[2] < ri:
        acc.pen = wp.max(acc.pen, (ri - xn[2]) / ri)
        xn = wp.vec3d(xn[0], xn[1], ri)
        if vn[2] < wp.float64(0.0):
            vt = wp.sqrt(vn[0] * vn[0] + vn[1] * vn[1])
            keep = wp.float64(0.0)
            if vt > wp.float64(0.0):
                keep = wp.max(wp.float64(0.0), wp.float64(1.0) + mu * vn[2] / vt)
            vn = wp.vec3d(vn[0] * keep, vn[1] * keep, wp.float64(0.0))
    x_out[i] = xn
    v_out[i] = vn
    wp.atomic_max(max_pen, 0, wp.float32(acc.pen))
    if not (wp.isfinite(wp.dot(xn, xn)) and wp.isfinite(wp.dot(vn, vn))):
        wp.atomic_or(err, 0, ERR_NAN)
    if acc.pen > wp.float64(0.5):
        wp.atomic_or(err, 0, ERR_PENETRATION)
    if xn[2] > z_max[0]:
        wp.atomic_or(err, 0, ERR_ESCAPED)


@wp.kernel
def chain_max_speed(v: wp.array(dtype=wp.vec3d), chain: wp.array(dtype=wp.int32),
                    out: wp.array(dtype=wp.float32)):
    """out[c] = max over the beads of chain c of |v| (m/s); out (n_chains,) must be zeroed first."""
    i = wp.tid()
    wp.atomic_max(out, chain[i], wp.float32(wp.length(v[i])))


@wp.kernel
def chain_max_travel(x: wp.array(dtype=wp.vec3d), x0: wp.array(dtype=wp.vec3d), chain: wp.array(dtype=wp.int32),
                     inv_t: wp.float64, out: wp.array(dtype=wp.float32)):
    """out[c] = max over the beads of chain c of |x − x0| · inv_t: the mean speed over a frame
    (m/s) from its start positions x0 (m); out (n_chains,) must be zeroed first."""
    i = wp.tid()
    wp.atomic_max(out, chain[i], wp.float32(wp.length(x[i] - x0[i]) * inv_t))


@wp.kernel
def freeze_chain(
    x: wp.array(dtype=wp.vec3d), first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=wp.float64), body0: int, src: int, offset: int, lx: wp.float64, ly: wp.float64,
    fz_x: wp.array(dtype=wp.vec3d), fz_w: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
    fz_r: wp.array(dtype=wp.float64), fz_body: wp.array(dtype=wp.int32),
):
    """Append mobile bead i = ``src + tid`` (whole chains, laid out contiguously) to the frozen
    deposit at ``offset + tid``, as body ``body0``.

    Each chain is shifted by a whole number of periods so that its first bead lies in the domain
    (the chain itself stays continuous); ``fz_w`` gets the wrapped copy for the hash grid.
    """
    t = wp.tid()
    i = src + t
    x0 = x[first[i]]
    shift = wp.vec3d(lx * wp.floor(x0[0] / lx), ly * wp.floor(x0[1] / ly), wp.float64(0.0))
    k = offset + t
    fz_x[k] = x[i] - shift
    fz_w[k] = wrap_xy(x[i], lx, ly)
    fz_r[k] = radius[i]
    if i < last[i]:
        fz_next[k] = k + 1
    else:
        fz_next[k] = -1
    fz_body[k] = body0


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


@wp.kernel
def wrap_points(x: wp.array(dtype=wp.vec3d), lx: wp.float64, ly: wp.float64, out: wp.array(dtype=wp.vec3d)):
    """out = x folded into the domain in plane (the hash grid's points)."""
    i = wp.tid()
    out[i] = wrap_xy(x[i], lx, ly)


@wp.func
def mobile_candidate(i: int, j: int, first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
                     chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32)):
    """Whether segment j–j+1 may be listed for bead i: j starts a segment of an active chain,
    and in bead i's own chain shares no segment with bead i nor borders one (j ∉ [i − 3, i + 2]).
    (Who yields to whom is decided per contact: :func:`mobile_share`.)"""
    ok = j < last[j] and chain_on[chain[j]] != 0
    if ok and first[j] == first[i]:
        ok = j < i - 3 or j > i + 2
    return ok


@wp.kernel
def build_mobile_list(
    x: wp.array(dtype=wp.vec3d), xw: wp.array(dtype=wp.vec3d), first: wp.array(dtype=wp.int32),
    last: wp.array(dtype=wp.int32), chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    grid: wp.uint64, use_grid: int, list_radius: wp.float64, n: int,
    lx: wp.float64, ly: wp.float64, nbr: wp.array2d(dtype=wp.int32), cnt: wp.array(dtype=wp.int32),
):
    """The mobile contact (Verlet) list: ``nbr[i, :cnt[i]]`` = the segments j–j+1 (see
    :func:`mobile_candidate`) whose first bead lies within ``list_radius`` (m, minimum image) of
    bead i. Candidates from the hash grid over the wrapped positions ``xw`` at the periodic
    images of bead i that reach into the domain (``use_grid`` = 1), or from a loop over all ``n``
    mobile beads (0, the test oracle): the same list, sorted by j. ``cnt[i]`` is the true
    count even where it exceeds the capacity ``nbr.shape[1]`` (the host then grows it and builds
    again: never a silent truncation). Idle chains get empty lists."""
    i = wp.tid()
    c = int(0)
    if chain_on[chain[i]] != 0:
        cap = nbr.shape[1]
        q = xw[i]
        r2 = list_radius * list_radius
        if use_grid == 1:
            for m in range(9):
                if image_ok(q, m, list_radius, lx, ly):
                    qs = q + image_shift(m, lx, ly)
                    query = wp.hash_grid_query(grid, qs, list_radius)
                    j = int(0)
                    while wp.hash_grid_query_next(query, j):
                        dw = xw[j] - qs
                        if wp.dot(dw, dw) <= r2 and mobile_candidate(i, j, first, last, chain, chain_on):
                            if c < cap:
                                nbr[i, c] = j
                            c += 1
        else:
            for j in range(n):
                dw = min_image(xw[j] - q, lx, ly)
                if wp.dot(dw, dw) <= r2 and mobile_candidate(i, j, first, last, chain, chain_on):
                    if c < cap:
                        nbr[i, c] = j
                    c += 1
        # ascending order (insertion sort): the contact sums then add up in the same order on
        # both search paths and on every device
        for a in range(1, wp.min(c, cap)):
            key = nbr[i, a]
            b = a - 1
            while b >= 0 and nbr[i, b] > key:
                nbr[i, b + 1] = nbr[i, b]
                b -= 1
            nbr[i, b + 1] = key
    cnt[i] = c


@wp.kernel
def measure_overlap(
    fz_x: wp.array(dtype=wp.vec3d), fz_w: wp.array(dtype=wp.vec3d), fz_next: wp.array(dtype=wp.int32),
    fz_r: wp.array(dtype=wp.float64), fz_body: wp.array(dtype=wp.int32),
    grid: wp.uint64, query_radius: wp.float64, lx: wp.float64, ly: wp.float64,
    out: wp.array(dtype=wp.float32),
):
    """out[0] = largest overlap between two non-bonded frozen elements, as a fraction of their
    contact distance r_a + r_b. Elements of the same chain less than 3 beads apart are bonded."""
    k = wp.tid()
    pk0 = fz_x[k]
    pk1 = pk0
    if fz_next[k] >= 0:
        pk1 = fz_x[fz_next[k]]
    q = fz_w[k]
    worst = wp.float64(0.0)
    for m in range(9):  # the periodic images that reach into the domain
        if image_ok(q, m, query_radius, lx, ly):
            qs = q + image_shift(m, lx, ly)
            query = wp.hash_grid_query(grid, qs, query_radius)
            j = int(0)
            while wp.hash_grid_query_next(query, j):
                if j <= k:
                    continue
                if fz_body[j] == fz_body[k] and j - k < 3:
                    continue
                dw = fz_w[j] - qs
                if wp.dot(dw, dw) > query_radius * query_radius:
                    continue
                pj0 = pk0 + dw
                pj1 = pj0
                if fz_next[j] >= 0:
                    pj1 = pj0 + (fz_x[fz_next[j]] - fz_x[j])
                res = closest_segment_segment(pk0, pk1, pj0, pj1)
                rc = fz_r[k] + fz_r[j]
                worst = wp.max(worst, (rc - res[2]) / rc)
    wp.atomic_max(out, 0, wp.float32(worst))


# -- linearly implicit (backward) Euler for the Kelvin–Voigt chains ----------------------------


@wp.func
def bond_block(xi: wp.vec3d, xj: wp.vec3d, rest: wp.float64, ks: wp.float64, kd: wp.float64, h: wp.float64):
    """The 3×3 block h²·K + h·κ_d·I that bond i–j adds to the implicit system (dimensionless):
    K = κ_s [n nᵀ + max(0, 1 − l_r/l)(I − n nᵀ)] is the spring's stiffness (s⁻²) with the
    geometric part of a compressed bond dropped, so the matrix stays positive definite (Baraff &
    Witkin 1998)."""
    d = xi - xj
    l = wp.length(d)
    eye = wp.identity(n=3, dtype=wp.float64)
    if l <= wp.float64(0.0):
        return (h * h * ks + h * kd) * eye
    n = d / l
    nn = wp.outer(n, n)
    geo = wp.max(wp.float64(0.0), wp.float64(1.0) - rest / l)
    return h * h * ks * (nn + geo * (eye - nn)) + h * kd * eye


@wp.kernel
def implicit_chains(
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), starts: wp.array(dtype=wp.int32),
    rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64),
    ks: wp.float64, kd: wp.float64, accel_ext: wp.vec3d, dt: wp.float64, theta: wp.float64,
    fac_p: wp.array(dtype=wp.mat33d), fac_q: wp.array(dtype=wp.mat33d), fac_dinv: wp.array(dtype=wp.mat33d),
    fac_y: wp.array(dtype=wp.vec3d), chain_on: wp.array(dtype=wp.int32),
    x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
):
    """One linearly implicit θ-step of chain ``tid`` (beads starts[tid] .. starts[tid+1]−1;
    copied unchanged if ``chain_on[tid]`` is 0).

    The θ-method on (x, v), x' = x + h (v + θΔ), v' = v + Δ, with the acceleration at the new
    state linearized (K: the bonds' stiffness at x, κ_d L: the dampers, per unit mass):
    (I + θh κ_d L + θ²h² K) Δ = h a(x, v) − θh² K v. θ = 1 is backward Euler (L-stable, first
    order); θ → ½ is second order but leaves the stiffest modes ringing (|amplification| →
    (1 − θ)/θ); stable for θ ≥ ½ at any step, so the step is set by the contacts, not the
    stiffest bond. The matrix is block-pentadiagonal (3×3 blocks D_i, A_{i+1,i} = −B1_i,
    A_{i+2,i} = −B2_i, B = bond_block at θh): block LDLᵀ in one sweep down the chain, D̃_i = D_i −
    P_{i−1} D̃_{i−1} P_{i−1}ᵀ − Q_{i−2} D̃_{i−2} Q_{i−2}ᵀ, P_i = (−B1_i − Q_{i−1} D̃_{i−1} P_{i−1}ᵀ) D̃_i⁻¹,
    Q_i = −B2_i D̃_i⁻¹, with the forward substitution alongside, then one sweep back. O(m), serial
    in one thread; the factors (per bead) live in ``fac_*`` (scratch of N)."""
    c = wp.tid()
    s0 = starts[c]
    m = starts[c + 1] - s0
    if chain_on[c] == 0:  # an idle slot: copied unchanged
        for i in range(m):
            x_out[s0 + i] = x[s0 + i]
            v_out[s0 + i] = v[s0 + i]
        return
    h = dt
    ht = theta * dt
    inv_t = wp.float64(1.0) / theta
    zero = wp.float64(0.0)
    eye = wp.identity(n=3, dtype=wp.float64)
    O = wp.mat33d()
    o = wp.vec3d()
    # values of the previous one or two beads, carried down the sweep
    p1 = O  # P_{i-1}
    q1 = O  # Q_{i-1}
    q2 = O  # Q_{i-2}
    dt1 = O  # D̃_{i-1}
    dt2 = O  # D̃_{i-2}
    y1 = o
    y2 = o
    b1p = O  # B1_{i-1}: bond (i-1, i)
    b2p = O  # B2_{i-1}: bond (i-1, i+1)
    b2pp = O  # B2_{i-2}: bond (i-2, i)
    r1p = o  # right-hand side share of bead i-1 from bond (i-1, i) (bead i gets minus it)
    r2p = o  # of bead i-1 from bond (i-1, i+1)
    r2pp = o  # of bead i-2 from bond (i-2, i)
    for i in range(m):
        xi = x[s0 + i]
        vi = v[s0 + i]
        bb1 = O
        bb2 = O
        r1 = o
        r2 = o
        # a bond's share of the right-hand side: h (spring + damper) − θh² K Δv = h f_s − B Δv / θ
        if i + 1 < m:
            bb1 = bond_block(xi, x[s0 + i + 1], rest1[s0 + i], ks, kd, ht)
            r1 = h * kelvin_voigt_accel(xi, x[s0 + i + 1], o, o, rest1[s0 + i], ks, zero)
            r1 = r1 - inv_t * (bb1 * (vi - v[s0 + i + 1]))
        if i + 2 < m:
            bb2 = bond_block(xi, x[s0 + i + 2], rest2[s0 + i], ks, kd, ht)
            r2 = h * kelvin_voigt_accel(xi, x[s0 + i + 2], o, o, rest2[s0 + i], ks, zero)
            r2 = r2 - inv_t * (bb2 * (vi - v[s0 + i + 2]))
        dti = eye + b1p + b2pp + bb1 + bb2 - p1 * dt1 * wp.transpose(p1) - q2 * dt2 * wp.transpose(q2)
        dinv = wp.inverse(dti)
        b = h * accel_ext + r1 + r2 - r1p - r2pp
        yi = b - p1 * y1 - q2 * y2
        pi = (-bb1 - q1 * dt1 * wp.transpose(p1)) * dinv
        qi = -bb2 * dinv
        fac_p[s0 + i] = pi
        fac_q[s0 + i] = qi
        fac_dinv[s0 + i] = dinv
        fac_y[s0 + i] = yi
        q2 = q1
        q1 = qi
        p1 = pi
        dt2 = dt1
        dt1 = dti
        y2 = y1
        y1 = yi
        b1p = bb1
        b2pp = b2p
        b2p = bb2
        r2pp = r2p
        r2p = r2
        r1p = r1
    u1 = o  # Δ_{i+1}
    u2 = o  # Δ_{i+2}
    for k in range(m):
        j = s0 + m - 1 - k
        ui = fac_dinv[j] * fac_y[j] - wp.transpose(fac_p[j]) * u1 - wp.transpose(fac_q[j]) * u2
        v_out[j] = v[j] + ui
        x_out[j] = x[j] + (v[j] + theta * ui) * dt
        u2 = u1
        u1 = ui
