"""The linearly implicit θ-method for the Kelvin–Voigt chains: one block-tridiagonal (LDLᵀ) sweep
per chain and step (``kernels/chain_pcr.py`` solves the same system by parallel cyclic reduction)."""

import warp as wp

from .laws import kelvin_voigt_accel

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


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
    ks_c: wp.array(dtype=wp.float64), kd: wp.float64, accel_ext: wp.vec3d, dt_s: wp.array(dtype=wp.float64),
    theta: wp.float64, fac_p: wp.array(dtype=wp.mat33d), fac_q: wp.array(dtype=wp.mat33d), fac_dinv: wp.array(dtype=wp.mat33d),
    fac_y: wp.array(dtype=wp.vec3d), chain_on: wp.array(dtype=wp.int32),
    x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
):
    """One linearly implicit θ-step of chain ``tid`` (beads starts[tid] .. starts[tid+1]−1, its κ_s
    ``ks_c[tid]`` (s⁻²); copied unchanged if ``chain_on[tid]`` is 0).

    The θ-method on (x, v), x' = x + h (v + θΔ), v' = v + Δ, with the acceleration at the new
    state linearized (K: the bonds' stiffness at x, κ_d L: the dampers, per unit mass):
    (I + θh κ_d L + θ²h² K) Δ = h a(x, v) − θh² K v. θ = 1 is backward Euler (L-stable, first
    order); θ → ½ is second order but leaves the stiffest modes ringing (|amplification| →
    (1 − θ)/θ); stable for θ ≥ ½ at any step, so the step is set by the contacts, not the
    stiffest bond. The matrix is block-pentadiagonal (3×3 blocks D_i, A_{i+1,i} = −B1_i,
    A_{i+2,i} = −B2_i, B = bond_block at θh): block LDLᵀ in one sweep down the chain, D̃_i = D_i −
    P_{i−1} D̃_{i−1} P_{i−1}ᵀ − Q_{i−2} D̃_{i−2} Q_{i−2}ᵀ, P_i = (−B1_i − Q_{i−1} D̃_{i−1} P_{i−1}ᵀ) D̃_i⁻¹,
    Q_i = −B2_i D̃_i⁻¹, with the forward substitution alongside, then one sweep back. Five 3×3 products
    a bead, not eight: with W_i = P_i D̃_i = −B1_i + B2_{i−1} P_{i−1}ᵀ (as Q_{i−1} D̃_{i−1} = −B2_{i−1}),
    P_{i−1} D̃_{i−1} P_{i−1}ᵀ = W_{i−1} P_{i−1}ᵀ and Q_{i−2} D̃_{i−2} Q_{i−2}ᵀ = −B2_{i−2} Q_{i−2}ᵀ. O(m),
    serial in one thread; the factors (per bead) live in ``fac_*`` (scratch of N)."""
    c = wp.tid()
    s0 = starts[c]
    m = starts[c + 1] - s0
    if chain_on[c] == 0:  # an idle slot: copied unchanged
        for i in range(m):
            x_out[s0 + i] = x[s0 + i]
            v_out[s0 + i] = v[s0 + i]
        return
    dt = dt_s[0]  # s, a device scalar (one captured graph for every step size)
    ks = ks_c[c]
    h = dt
    ht = theta * dt
    inv_t = wp.float64(1.0) / theta
    zero = wp.float64(0.0)
    eye = wp.identity(n=3, dtype=wp.float64)
    O = wp.mat33d()
    o = wp.vec3d()
    # values of the previous one or two beads, carried down the sweep
    p1 = O  # P_{i-1}
    w1 = O  # W_{i-1} = P_{i-1} D̃_{i-1}
    q1 = O  # Q_{i-1}
    q2 = O  # Q_{i-2}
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
        dti = eye + b1p + b2pp + bb1 + bb2 - w1 * wp.transpose(p1) + b2pp * wp.transpose(q2)
        dinv = wp.inverse(dti)
        b = h * accel_ext + r1 + r2 - r1p - r2pp
        yi = b - p1 * y1 - q2 * y2
        wi = b2p * wp.transpose(p1) - bb1
        pi = wi * dinv
        qi = -bb2 * dinv
        fac_p[s0 + i] = pi
        fac_q[s0 + i] = qi
        fac_dinv[s0 + i] = dinv
        fac_y[s0 + i] = yi
        q2 = q1
        q1 = qi
        p1 = pi
        w1 = wi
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
