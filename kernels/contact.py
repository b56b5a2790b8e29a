"""The non-penetration contact law of the mat (fibre capsules, spacer spheres, the substrate) and
the kernels that apply and measure it.

Frozen deposit: bead positions ``fz_x`` (M, vec3d, unwrapped per body), their wrapped copies ``fz_w``
(the hash-grid points, in [0, Lx) × [0, Ly)), ``fz_next`` (M, int32: the next bead of the same fibre,
−1 at a chain's end), ``fz_r`` (M, m), ``fz_body`` (M, int32). Frozen element k is the capsule from
bead k to bead ``fz_next[k]`` (a sphere when −1). Error bits: :mod:`.errors`.
"""

import warp as wp

from .errors import ERR_ESCAPED, ERR_NAN, ERR_PENETRATION
from .frozen_list import FrozenList, build_row, entry_element, frozen_axis, list_valid
from .laws import CAPS_ALL, bead_reach, closest_segment_segment, friction_fraction, in_reach
from .periodic import image_shift, min_image, neighbour_loops, wrap_xy

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.struct
class FrozenDeposit:
    """The frozen deposit as the contact kernels read it (layout above): bead positions ``x``
    (unwrapped per body), their wrapped copies ``w`` (the hash-grid points), ``next``, ``r`` (m),
    ``body``; the count ``n[0]`` (a device scalar, so a captured graph stays valid as the deposit
    grows); the hash ``grid`` over ``w`` and its ``query_radius`` (m); the domain ``lx``, ``ly`` (m)."""

    x: wp.array(dtype=wp.vec3d)
    w: wp.array(dtype=wp.vec3d)
    next: wp.array(dtype=wp.int32)
    r: wp.array(dtype=wp.float64)
    body: wp.array(dtype=wp.int32)
    n: wp.array(dtype=wp.int32)
    grid: wp.uint64
    query_radius: wp.float64
    lx: wp.float64
    ly: wp.float64


@wp.struct
class FrozenSpheres:
    """Frozen spheres larger than the contact reach (spacers): wrapped centres ``x``, radii ``r``
    (m), count ``n[0]``, their own hash ``grid`` and its query radius ``query[0]`` (m; device scalars).
    ``grid_min``: the grid is queried only above this many spheres; up to it, a loop over all of them
    finds the same spheres faster (:attr:`~warpfiber.mat.deposit.Deposit.sphere_grid_min`)."""

    x: wp.array(dtype=wp.vec3d)
    r: wp.array(dtype=wp.float64)
    n: wp.array(dtype=wp.int32)
    grid: wp.uint64
    query: wp.array(dtype=wp.float64)
    grid_min: int


@wp.struct
class ContactSum:
    """Jacobi accumulators of one bead's contact corrections."""

    dx: wp.vec3d  # position correction, m
    dv: wp.vec3d  # velocity correction, m/s
    w: wp.float64  # summed constraint weights of this bead
    pen: wp.float64  # deepest penetration seen, as a fraction of the contact distance


@wp.func
def capsule_contact(acc: ContactSum, xa: wp.vec3d, xb: wp.vec3d, va: wp.vec3d, vb: wp.vec3d,
                    da: wp.vec3d, db: wp.vec3d, i_is_a: int, ri: wp.float64, p0: wp.vec3d, p1: wp.vec3d,
                    rk: wp.float64, mu: wp.float64, mu_x: wp.float64):
    """The non-penetration law: mobile capsule a–b (radius ri) against a frozen capsule p0–p1 (rk).

    If they overlap by δ at the closest points (parameter u on a–b), the mobile capsule is moved out
    by δ along the contact normal, shared between a and b with weights (1−u), u (the least-norm
    split, divided by (1−u)² + u²), and the approaching normal velocity of the contact point is
    removed (perfectly inelastic) together with up to ``mu`` times as much of its tangential velocity
    (Coulomb friction). ``da``, ``db`` (m): a's and b's displacements over this step relative to
    p0–p1; static friction at the position level (``mu_x`` > 0): the contact point's tangential
    displacement of the step is undone up to ``mu_x`` times the depth δ the contact removes — all of
    it while the contact sticks — so a stuck contact does not creep by what the integrated pull moved
    it before the projection (Macklin et al. 2014, "Unified particle physics", eq. 24) — and the same
    fraction r of its tangential velocity (at least; so a held contact keeps none, and r, continuous
    across stick and slip, does not turn rounding into a branch). ``mu_x`` 0: velocity-level friction
    only. Returns the accumulators with bead i's share.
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
        r = wp.float64(0.0)  # the fraction of the contact point's tangential step that friction takes back
        if mu_x > wp.float64(0.0):
            dc = (one - u) * da + u * db
            dct = dc - wp.dot(dc, n) * n
            r = friction_fraction(wp.length(dct), mu_x, delta)
            acc.dx = acc.dx - (wi * r / denom) * dct
        vc = (one - u) * va + u * vb
        vn = wp.dot(vc, n)
        if vn < wp.float64(0.0) or r > wp.float64(0.0):
            # Coulomb friction: the tangential velocity of the contact point loses up to mu times the
            # normal velocity the contact removed, and at least the fraction r the position level took
            # back of its displacement (all of it while the contact sticks: a held contact keeps no
            # tangential velocity; r is continuous across stick and slip, so rounding is not amplified)
            vt = vc - vn * n
            vt_len = wp.length(vt)
            dvt = wp.vec3d()
            if vt_len > wp.float64(0.0):
                remove = r * vt_len
                if vn < wp.float64(0.0):
                    remove = wp.max(remove, wp.min(vt_len, -mu * vn))
                dvt = -remove / vt_len * vt
            dvn = wp.vec3d()
            if vn < wp.float64(0.0):
                dvn = -vn * n
            acc.dv = acc.dv + (wi / denom) * (dvt + dvn)
        acc.w = acc.w + wi
        acc.pen = wp.max(acc.pen, delta / rc)
    return acc


@wp.func
def bead_vs_capsule(acc: ContactSum, i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                    x0: wp.array(dtype=wp.vec3d), f: int, l: int, ri: wp.float64, p0: wp.vec3d, p1: wp.vec3d,
                    rk: wp.float64, vk: wp.vec3d, dk: wp.vec3d, mu: wp.float64, mu_x: wp.float64, caps: int):
    """Bead i's capsules (its segments to i−1 and i+1, or itself if it is a sphere) against
    the capsule p0–p1 of radius rk (a sphere when p0 == p1), given in bead i's image and moving at
    ``vk`` (m/s; zero for the frozen deposit) and displaced by ``dk`` (m) over this step: velocities and
    the step's displacements (``x`` − ``x0``, the positions at the step's start) enter relative to
    them (:func:`capsule_contact`). ``caps`` picks them
    (bit 0: to i − 1 or the sphere, bit 1: to i + 1; CAPS_ALL = both; :mod:`.mobile_list`)."""
    xi = x[i]
    vi = v[i] - vk
    di = xi - x0[i] - dk
    lower = (caps & 1) != 0
    upper = (caps & 2) != 0
    if f == l:
        if lower:
            acc = capsule_contact(acc, xi, xi, vi, vi, di, di, 1, ri, p0, p1, rk, mu, mu_x)
    else:
        if i > f and lower:
            acc = capsule_contact(acc, x[i - 1], xi, v[i - 1] - vk, vi, x[i - 1] - x0[i - 1] - dk, di, 0,
                                  ri, p0, p1, rk, mu, mu_x)
        if i < l and upper:
            acc = capsule_contact(acc, xi, x[i + 1], vi, v[i + 1] - vk, di, x[i + 1] - x0[i + 1] - dk, 1,
                                  ri, p0, p1, rk, mu, mu_x)
    return acc


@wp.func
def bead_vs_frozen(acc: ContactSum, i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                   x0: wp.array(dtype=wp.vec3d), f: int, l: int, ri: wp.float64, dw: wp.vec3d, axis: wp.vec3d,
                   rk: wp.float64, mu: wp.float64, mu_x: wp.float64, caps: int):
    """Bead i's capsules ``caps`` (:func:`bead_vs_capsule`) against a frozen element of radius ``rk`` (m) whose
    first bead lies at displacement ``dw`` (minimum image) from bead i and whose axis is ``axis`` (m,
    :func:`~.frozen_list.frozen_axis`)."""
    p0 = x[i] + dw
    return bead_vs_capsule(acc, i, x, v, x0, f, l, ri, p0, p0 + axis, rk, wp.vec3d(), wp.vec3d(), mu, mu_x, caps)


@wp.func
def bead_vs_mobile_segment(acc: ContactSum, i: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
                           x0: wp.array(dtype=wp.vec3d), f: int, l: int, ri: wp.float64, j: int, caps: int,
                           radius: wp.array(dtype=wp.float64), lx: wp.float64, ly: wp.float64, mu: wp.float64,
                           mu_x: wp.float64, share: wp.float64):
    """Bead i's capsules ``caps`` (:func:`bead_vs_capsule`) against the mobile segment j–j+1 (minimum
    image), velocities and step displacements relative to the segment's mean ones; bead i takes ``share`` of the
    correction (:func:`mobile_share`)."""
    if share <= wp.float64(0.0):
        return acc
    xi = x[i]
    p0 = xi + min_image(x[j] - xi, lx, ly)
    p1 = p0 + (x[j + 1] - x[j])
    vs = wp.float64(0.5) * (v[j] + v[j + 1])
    ds = wp.float64(0.5) * (x[j] - x0[j] + x[j + 1] - x0[j + 1])
    one = ContactSum()
    one.dx = wp.vec3d()
    one.dv = wp.vec3d()
    one.w = wp.float64(0.0)
    one.pen = wp.float64(0.0)
    one = bead_vs_capsule(one, i, x, v, x0, f, l, ri, p0, p1, radius[j], vs, ds, mu, mu_x, caps)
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


@wp.func
def segment_in_reach(xi: wp.vec3d, reach: wp.float64, j: int, x: wp.array(dtype=wp.vec3d),
                     radius: wp.array(dtype=wp.float64), lx: wp.float64, ly: wp.float64):
    """:func:`in_reach` for mobile segment j–j+1 (minimum image, placed as :func:`bead_vs_mobile_segment`
    places it) and a bead at ``xi``."""
    s = x[j + 1] - x[j]
    return in_reach(min_image(x[j] - xi, lx, ly) + wp.float64(0.5) * s, reach, s, radius[j])


@wp.struct
class BeadQuery:
    """What a mobile bead's neighbour actions read: the bead (index i, chain range f..l, radius ri,
    position xi, ``reach``: its capsules lie within reach of xi, :func:`bead_reach` + ri, m), the friction
    coefficients (velocity, position level), the squared query radii (m²) of the frozen elements and the spacers,
    and the arrays they index."""

    i: int
    f: int
    l: int
    ri: wp.float64
    reach: wp.float64
    xi: wp.vec3d
    mu: wp.float64
    mu_x: wp.float64
    r2: wp.float64
    rs2: wp.float64
    x: wp.array(dtype=wp.vec3d)
    v: wp.array(dtype=wp.vec3d)
    x0: wp.array(dtype=wp.vec3d)
    dep: FrozenDeposit
    sp: FrozenSpheres


@wp.func(inline=True)
def frozen_element(acc: ContactSum, c: BeadQuery, k: int, dw: wp.vec3d, caps: int):
    """Frozen element k, whose first bead is at ``dw`` (m) from the bead, against the bead's capsules
    ``caps`` if that first bead is within the query radius."""
    if wp.dot(dw, dw) <= c.r2:
        axis = frozen_axis(k, c.dep.x, c.dep.next)
        rk = c.dep.r[k]
        if in_reach(dw + wp.float64(0.5) * axis, c.reach, axis, rk):
            acc = bead_vs_frozen(acc, c.i, c.x, c.v, c.x0, c.f, c.l, c.ri, dw, axis, rk, c.mu, c.mu_x, caps)
    return acc


@wp.func(inline=True)
def frozen_neighbour(acc: ContactSum, c: BeadQuery, k: int, qs: wp.vec3d, dw: wp.vec3d):
    """Frozen element k offered by the grid walk, against all of the bead's capsules."""
    return frozen_element(acc, c, k, dw, CAPS_ALL)


@wp.func(inline=True)
def spacer_neighbour(acc: ContactSum, c: BeadQuery, s: int, qs: wp.vec3d, dw: wp.vec3d):
    """Frozen spacer sphere s, whose centre is within the spacer query radius, against the bead."""
    if wp.dot(dw, dw) <= c.rs2:
        cs = c.xi + dw
        acc = bead_vs_capsule(acc, c.i, c.x, c.v, c.x0, c.f, c.l, c.ri, cs, cs, c.sp.r[s], wp.vec3d(), wp.vec3d(),
                              c.mu, c.mu_x, CAPS_ALL)
    return acc


frozen_grid, frozen_brute = neighbour_loops(frozen_neighbour)
spacer_grid, spacer_brute = neighbour_loops(spacer_neighbour)


@wp.func(inline=True)
def frozen_listed(acc: ContactSum, c: BeadQuery, fl: FrozenList, q: wp.vec3d):
    """The frozen elements of bead c.i's list (:mod:`.frozen_list`), each at the image it was found
    from, against the capsules the list names: the calls :func:`frozen_grid` makes for a bead that
    stayed within the list's margin, in the same order, with the same displacements, less the tests
    that cannot find a contact."""
    for e in range(fl.cnt[c.i]):
        kmc = entry_element(fl.nbr[c.i, e])
        k = kmc[0]
        qs = q + image_shift(kmc[1], c.dep.lx, c.dep.ly)
        acc = frozen_element(acc, c, k, c.dep.w[k] - qs, kmc[2])
    return acc


@wp.func
def band_clear(i: int, f: int, l: int, band: int, x: wp.array(dtype=wp.vec3d), radius: wp.array(dtype=wp.float64)):
    """Whether no capsule of bead i (positions ``x``, m; chain range f..l) can touch the own-chain segments
    j–j+1 the mobile list leaves out (``band`` of them beyond the bonded ones on either side,
    j ∈ [i − 3 − band, i − 4] ∪ [i + 3, i + 2 + band]): every point of bead i's capsules lies within R (the
    longer of its two bonds) of x_i, so a segment whose distance from x_i is at least R + r_i + r_j is out of
    contact reach. At band 2 these are the segments starting at beads i + 3, i + 4, i − 4 and i − 5, ~2 contact
    distances away on a curl unless the chain folds into a hairpin; then this is False and the frame is run
    again with them listed."""
    xi = x[i]
    rr = bead_reach(i, f, l, x)
    ok = int(1)
    for side in range(2):
        j0 = wp.max(f, i - 3 - band)
        j1 = i - 4
        if side == 1:
            j0 = i + 3
            j1 = wp.min(l - 1, i + 2 + band)
        for j in range(j0, j1 + 1):
            d = x[j + 1] - x[j]
            w = xi - x[j]
            t = wp.float64(0.0)
            dd = wp.dot(d, d)
            if dd > wp.float64(0.0):
                t = wp.clamp(wp.dot(w, d) / dd, wp.float64(0.0), wp.float64(1.0))
            e = w - t * d
            lim = (rr + radius[i] + radius[j]) * wp.float64(1.000001)  # the slack covers rounding
            if wp.dot(e, e) < lim * lim:
                ok = 0
    return ok != 0


@wp.kernel
def project_contacts(
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
    first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32), radius: wp.array(dtype=wp.float64),
    dep: FrozenDeposit, sp: FrozenSpheres, fl: FrozenList, use_grid: int, z_max: wp.array(dtype=wp.float64),
    mu: wp.float64, mob_nbr: wp.array2d(dtype=wp.int32), mob_cnt: wp.array(dtype=wp.int32),
    chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32), chain_seq: wp.array(dtype=wp.int32),
    x0: wp.array(dtype=wp.vec3d), mu_x: wp.float64, per_thread: int, n: int, band: int,
    x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
    max_pen: wp.array(dtype=wp.float32), err: wp.array(dtype=wp.int32), band_hit: wp.array(dtype=wp.int32),
):
    """Non-penetration correction of every mobile bead against the frozen deposit, the substrate
    and the mobile segments of its list.

    Candidates come from the hash grid over ``dep.w`` (``use_grid`` = 1), queried at the periodic
    images of the bead that reach into the domain, or from a loop over all ``dep.n[0]`` elements
    (``use_grid`` = 0, the brute-force oracle); both paths keep exactly the elements whose first
    bead lies within ``dep.query_radius`` (minimum image), so they see the same contacts
    (:func:`~.periodic.neighbour_loops`). With the grid, a bead that stayed within the margin of
    the frozen-neighbour list ``fl`` (:mod:`.frozen_list`) reads the
    same elements from it, less the capsule tests that cannot find a contact, instead of walking the
    cells; a bead that left it builds its row again first (``fl.relist``; else, or past the row's
    capacity, it walks the cells). ``z_max`` (escape height, m) is a device scalar. Frozen spheres larger than the query reach
    (spacers, ``sp``) come from their own hash grid within ``sp.query[0]`` (m) of the bead, or from a
    loop over all of them (``use_grid`` = 0, or at most ``sp.grid_min`` spheres). Mobile contacts (a
    curly fibre with itself, fibres in flight together): bead i against the mobile segments of the
    entries ``mob_nbr[i, :mob_cnt[i]]`` (``4 j + caps``, :mod:`.mobile_list`; a Verlet list rebuilt
    every frame; ``mob_cnt`` is all zero without one). Beads of idle chains (``chain_on`` 0) are copied
    unchanged. Jacobi update: bead i moves by its summed shares divided by max(1, summed weights).
    ``x0``: the positions at the step's start (a copy, not ``x_out``: neighbours read it) and ``mu_x``
    the position-level friction coefficient (:func:`capsule_contact`; 0: off, ``x0`` unread).
    Reads x, v, x0; writes x_out, v_out. Thread t takes beads t·``per_thread`` … t·``per_thread`` +
    ``per_thread`` − 1 (of ``n``): one on a GPU; on a CPU, which runs the threads one after another anyway,
    all of them, so a thread's entry (loading every argument, ~30 ns) is paid once a launch, not once a bead.
    ``band`` > 0: the mobile list left out that many own-chain segments beyond the bonded ones on either
    side; each bead checks they are out of reach (:func:`band_clear`) and sets ``band_hit[0]`` = 1 if not
    (the host then runs the frame again with them listed: the result is the full list's bit for bit).
    """
    t = wp.tid()
    for i in range(t * per_thread, wp.min(t * per_thread + per_thread, n)):
        if chain_on[chain[i]] == 0:
            x_out[i] = x[i]
            v_out[i] = v[i]
            continue
        xi = x[i]
        ri = radius[i]
        f = first[i]
        l = last[i]
        acc = ContactSum()
        acc.dx = wp.vec3d()
        acc.dv = wp.vec3d()
        acc.w = wp.float64(0.0)
        acc.pen = wp.float64(0.0)
        lx = dep.lx
        ly = dep.ly
        q = wrap_xy(xi, lx, ly)
        ctx = BeadQuery()
        ctx.i = i
        ctx.f = f
        ctx.l = l
        ctx.ri = ri
        ctx.reach = bead_reach(i, f, l, x) + ri
        ctx.xi = xi
        ctx.mu = mu
        ctx.mu_x = mu_x
        ctx.r2 = dep.query_radius * dep.query_radius
        ctx.x = x
        ctx.v = v
        ctx.x0 = x0
        ctx.dep = dep
        ctx.sp = sp
        listed = False
        if use_grid == 1:
            listed = list_valid(fl, i, x, f, l, lx, ly)
            if not listed and fl.on == 1 and fl.relist == 1:  # (nested: fl.cnt exists only where a list is on)
                if fl.cnt[i] <= fl.nbr.shape[1]:
                    # a row gone stale (not one that overflowed: that walks until a frame's build grows the
                    # list): build it again here, where bead i is (bead i writes only row i), and read it
                    fl.cnt[i] = build_row(i, f, l, ri, x, dep.grid, dep.w, dep.x, dep.next, dep.r, fl.radius,
                                          fl.margin, lx, ly, fl.nbr, fl.xb, fl.xb_lo, fl.xb_hi)
                    listed = fl.cnt[i] <= fl.nbr.shape[1]
        if listed:
            acc = frozen_listed(acc, ctx, fl, q)
        elif use_grid == 1:
            acc = frozen_grid(acc, ctx, dep.grid, dep.w, q, dep.query_radius, lx, ly)
        else:
            acc = frozen_brute(acc, ctx, 0, dep.n[0], dep.w, q, lx, ly)
        rs = sp.query[0]
        ctx.rs2 = rs * rs
        if use_grid == 1 and sp.n[0] > sp.grid_min:
            acc = spacer_grid(acc, ctx, sp.grid, sp.x, q, rs, lx, ly)
        else:
            acc = spacer_brute(acc, ctx, 0, sp.n[0], sp.x, q, lx, ly)
        if band > 0:
            if not band_clear(i, f, l, band, x, radius):
                band_hit[0] = 1
        for m in range(wp.min(mob_cnt[i], mob_nbr.shape[1])):
            ent = mob_nbr[i, m]
            j = ent // 4
            if segment_in_reach(xi, ctx.reach, j, x, radius, lx, ly):
                acc = bead_vs_mobile_segment(acc, i, x, v, x0, f, l, ri, j, ent - 4 * j, radius, lx, ly, mu, mu_x,
                                             mobile_share(i, j, x, f, l, chain, chain_seq))
        scale = wp.float64(1.0) / wp.max(acc.w, wp.float64(1.0))
        xn = xi + acc.dx * scale
        vn = v[i] + acc.dv * scale
        # substrate z = 0: bead centres stay at least one radius above it
        if xn[2] < ri:
            depth = ri - xn[2]
            acc.pen = wp.max(acc.pen, depth / ri)
            xn = wp.vec3d(xn[0], xn[1], ri)
            r = wp.float64(0.0)
            if mu_x > wp.float64(0.0):  # friction at the position level, as in capsule_contact
                dh = wp.vec3d(xn[0] - x0[i][0], xn[1] - x0[i][1], wp.float64(0.0))
                r = friction_fraction(wp.length(dh), mu_x, depth)
                xn = xn - r * dh
            if vn[2] < wp.float64(0.0):
                vt = wp.sqrt(vn[0] * vn[0] + vn[1] * vn[1])
                keep = wp.float64(0.0)
                if vt > wp.float64(0.0):
                    keep = wp.max(wp.float64(0.0), wp.float64(1.0) + mu * vn[2] / vt)
                keep = wp.min(keep, wp.float64(1.0) - r)
                vn = wp.vec3d(vn[0] * keep, vn[1] * keep, wp.float64(0.0))
            elif r > wp.float64(0.0):
                keep = wp.float64(1.0) - r
                vn = wp.vec3d(vn[0] * keep, vn[1] * keep, vn[2])
        x_out[i] = xn
        v_out[i] = vn
        wp.atomic_max(max_pen, 0, wp.float32(acc.pen))
        if not (wp.isfinite(wp.dot(xn, xn)) and wp.isfinite(wp.dot(vn, vn))):
            wp.atomic_or(err, 0, ERR_NAN)
        if acc.pen > wp.float64(0.5):
            wp.atomic_or(err, 0, ERR_PENETRATION)
        if xn[2] > z_max[0]:
            wp.atomic_or(err, 0, ERR_ESCAPED)


@wp.struct
class OverlapQuery:
    """Frozen element k (capsule pk0–pk1), the squared query radius (m²) and the deposit."""

    k: int
    pk0: wp.vec3d
    pk1: wp.vec3d
    r2: wp.float64
    dep: FrozenDeposit


@wp.func(inline=True)
def overlap_neighbour(worst: wp.float64, c: OverlapQuery, j: int, qs: wp.vec3d, dw: wp.vec3d):
    """The overlap of elements k and j (each pair once, bonded neighbours skipped), as a fraction of
    their contact distance, if it is the largest yet."""
    if j <= c.k:
        return worst
    if c.dep.body[j] == c.dep.body[c.k] and j - c.k < 3:
        return worst
    if wp.dot(dw, dw) > c.r2:
        return worst
    pj0 = c.pk0 + dw
    pj1 = pj0
    if c.dep.next[j] >= 0:
        pj1 = pj0 + (c.dep.x[c.dep.next[j]] - c.dep.x[j])
    res = closest_segment_segment(c.pk0, c.pk1, pj0, pj1)
    rc = c.dep.r[c.k] + c.dep.r[j]
    return wp.max(worst, (rc - res[2]) / rc)


overlap_grid, _overlap_brute = neighbour_loops(overlap_neighbour)


@wp.kernel
def measure_overlap(dep: FrozenDeposit, out: wp.array(dtype=wp.float32)):
    """out[0] = largest overlap between two non-bonded frozen elements, as a fraction of their
    contact distance r_a + r_b. Elements of the same chain less than 3 beads apart are bonded."""
    k = wp.tid()
    c = OverlapQuery()
    c.k = k
    c.pk0 = dep.x[k]
    c.pk1 = c.pk0
    if dep.next[k] >= 0:
        c.pk1 = dep.x[dep.next[k]]
    c.r2 = dep.query_radius * dep.query_radius
    c.dep = dep
    worst = overlap_grid(wp.float64(0.0), c, dep.grid, dep.w, dep.w[k], dep.query_radius, dep.lx, dep.ly)
    wp.atomic_max(out, 0, wp.float32(worst))
