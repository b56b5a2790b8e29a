"""The implicit chain step's linear system solved by parallel cyclic reduction (for GPUs).

The linearly implicit θ-step (``kernels/chain_implicit.py`` ``implicit_chains``) solves, per chain, the
block-pentadiagonal system (I + θh κ_d L + θ²h² K) Δ = rhs with 3×3 blocks. ``implicit_chains``
does it in one serial sweep per chain (one thread a chain: optimal on a CPU, but on a GPU 64
chains of 333 beads are 64 threads, each ~2 ms a step). Here bead pairs (2k, 2k+1) form 6×6
superblocks, so the system is block-tridiagonal, S_k Δ_k + L_k Δ_{k−1} + U_k Δ_{k+1} = b_k, and
parallel cyclic reduction (Hockney & Jesshope) eliminates the couplings in ⌈log₂ M⌉ levels with
one thread per superblock (M superblocks per chain): at stride s,
α = −L_k S_{k−s}⁻¹, γ = −U_k S_{k+s}⁻¹, S_k ← S_k + α U_{k−s} + γ L_{k+s}, L_k ← α L_{k−s},
U_k ← γ U_{k+s}, b_k ← b_k + α b_{k−s} + γ b_{k+s}; then Δ_k = S_k⁻¹ b_k. The reduced diagonal
blocks are Schur complements of the SPD matrix, hence SPD: each 6×6 inverse goes through its
3×3 blocks (Schur complement again). Same system as the sweep (its test oracle), O(m log m) work.

Superblock arrays (G = Σ_c ⌈m_c / 2⌉): ``sb_bead`` (first bead, global), ``sb_end`` (one past the
chain's last bead), ``sb_k`` (index within the chain), ``sb_m`` (superblocks of the chain),
``sb_chain`` (chain index). A chain of odd length gets a dummy second bead (identity row, no
couplings).
"""

import warp as wp

from .chain_implicit import bond_block
from .laws import kelvin_voigt_accel

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})


@wp.struct
class Blk:
    """A 6×6 block as four 3×3 blocks [[aa, ab], [ba, bb]] (dimensionless)."""

    aa: wp.mat33d
    ab: wp.mat33d
    ba: wp.mat33d
    bb: wp.mat33d


@wp.struct
class V6:
    """A 6-vector as two 3-vectors (m/s: velocity increments and their right-hand sides)."""

    a: wp.vec3d
    b: wp.vec3d


@wp.func
def blk(aa: wp.mat33d, ab: wp.mat33d, ba: wp.mat33d, bb: wp.mat33d):
    r = Blk()
    r.aa = aa
    r.ab = ab
    r.ba = ba
    r.bb = bb
    return r


@wp.func
def blk_mul(x: Blk, y: Blk):
    return blk(x.aa * y.aa + x.ab * y.ba, x.aa * y.ab + x.ab * y.bb,
               x.ba * y.aa + x.bb * y.ba, x.ba * y.ab + x.bb * y.bb)


@wp.func
def blk_add(x: Blk, y: Blk):
    return blk(x.aa + y.aa, x.ab + y.ab, x.ba + y.ba, x.bb + y.bb)


@wp.func
def blk_neg(x: Blk):
    return blk(-x.aa, -x.ab, -x.ba, -x.bb)


@wp.func
def blk_inv(x: Blk):
    """Inverse of an SPD 6×6 block through its 3×3 blocks: P = aa⁻¹, Z = bb − ba P ab."""
    p = wp.inverse(x.aa)
    pab = p * x.ab
    zi = wp.inverse(x.bb - x.ba * pab)
    bap = x.ba * p
    return blk(p + pab * zi * bap, -(pab * zi), -(zi * bap), zi)


@wp.func
def blk_vec(x: Blk, u: V6):
    r = V6()
    r.a = x.aa * u.a + x.ab * u.b
    r.b = x.ba * u.a + x.bb * u.b
    return r


@wp.func
def v6_add(u: V6, w: V6):
    r = V6()
    r.a = u.a + w.a
    r.b = u.b + w.b
    return r


@wp.func
def bond(g: int, o: int, s0: int, end: int, x: wp.array(dtype=wp.vec3d), rest: wp.array(dtype=wp.float64),
         ks: wp.float64, kd: wp.float64, ht: wp.float64):
    """Block of bond (g, g+o) (rest length ``rest[g]``), zero where either bead is outside [s0, end)."""
    r = wp.mat33d()
    if g >= s0 and g + o < end:
        r = bond_block(x[g], x[g + o], rest[g], ks, kd, ht)
    return r


@wp.func
def bond_rhs(g: int, o: int, s0: int, end: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
             rest: wp.array(dtype=wp.float64), ks: wp.float64, kd: wp.float64, h: wp.float64, theta: wp.float64):
    """Bond (g, g+o)'s share of bead g's right-hand side, h f_s − B (v_g − v_{g+o}) / θ (bead g+o
    gets minus it); zero outside the chain."""
    r = wp.vec3d()
    if g >= s0 and g + o < end:
        zero = wp.float64(0.0)
        b = bond_block(x[g], x[g + o], rest[g], ks, kd, theta * h)
        r = h * kelvin_voigt_accel(x[g], x[g + o], wp.vec3d(), wp.vec3d(), rest[g], ks, zero)
        r = r - (wp.float64(1.0) / theta) * (b * (v[g] - v[g + o]))
    return r


@wp.func
def bead_diag(g: int, s0: int, end: int, x: wp.array(dtype=wp.vec3d), rest1: wp.array(dtype=wp.float64),
              rest2: wp.array(dtype=wp.float64), ks: wp.float64, kd: wp.float64, ht: wp.float64):
    """Diagonal block of bead g: I + the blocks of its (up to four) bonds."""
    return (wp.identity(n=3, dtype=wp.float64) + bond(g - 1, 1, s0, end, x, rest1, ks, kd, ht)
            + bond(g - 2, 2, s0, end, x, rest2, ks, kd, ht) + bond(g, 1, s0, end, x, rest1, ks, kd, ht)
            + bond(g, 2, s0, end, x, rest2, ks, kd, ht))


@wp.func
def bead_rhs(g: int, s0: int, end: int, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
             rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64), ks: wp.float64,
             kd: wp.float64, accel_ext: wp.vec3d, h: wp.float64, theta: wp.float64):
    return (h * accel_ext + bond_rhs(g, 1, s0, end, x, v, rest1, ks, kd, h, theta)
            + bond_rhs(g, 2, s0, end, x, v, rest2, ks, kd, h, theta)
            - bond_rhs(g - 1, 1, s0, end, x, v, rest1, ks, kd, h, theta)
            - bond_rhs(g - 2, 2, s0, end, x, v, rest2, ks, kd, h, theta))


@wp.kernel
def pcr_assemble(
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d), sb_bead: wp.array(dtype=wp.int32),
    sb_start: wp.array(dtype=wp.int32), sb_end: wp.array(dtype=wp.int32), sb_chain: wp.array(dtype=wp.int32),
    rest1: wp.array(dtype=wp.float64), rest2: wp.array(dtype=wp.float64), ks_c: wp.array(dtype=wp.float64),
    kd: wp.float64, accel_ext: wp.vec3d, dt_s: wp.array(dtype=wp.float64), theta: wp.float64, chain_on: wp.array(dtype=wp.int32),
    s_out: wp.array(dtype=Blk), l_out: wp.array(dtype=Blk), u_out: wp.array(dtype=Blk), b_out: wp.array(dtype=V6),
):
    """Superblock ``tid`` of the θ-step's system (see module docstring), at its chain's κ_s
    ``ks_c[sb_chain[tid]]`` (s⁻²); an idle chain's rows are identity rows with a zero right-hand side."""
    k = wp.tid()
    i0 = sb_bead[k]
    s0 = sb_start[k]
    end = sb_end[k]
    eye = wp.identity(n=3, dtype=wp.float64)
    O = wp.mat33d()
    S = blk(eye, O, O, eye)
    L = blk(O, O, O, O)
    U = blk(O, O, O, O)
    b = V6()
    if chain_on[sb_chain[k]] != 0:
        ks = ks_c[sb_chain[k]]
        dt = dt_s[0]  # s, a device scalar (one captured graph for every step size)
        ht = theta * dt
        i1 = i0 + 1
        d0 = bead_diag(i0, s0, end, x, rest1, rest2, ks, kd, ht)
        b01 = bond(i0, 1, s0, end, x, rest1, ks, kd, ht)
        d1 = eye
        b.a = bead_rhs(i0, s0, end, x, v, rest1, rest2, ks, kd, accel_ext, dt, theta)
        if i1 < end:
            d1 = bead_diag(i1, s0, end, x, rest1, rest2, ks, kd, ht)
            b.b = bead_rhs(i1, s0, end, x, v, rest1, rest2, ks, kd, accel_ext, dt, theta)
        S = blk(d0, -b01, -b01, d1)
        U = blk(-bond(i0, 2, s0, end, x, rest2, ks, kd, ht), O,
                -bond(i1, 1, s0, end, x, rest1, ks, kd, ht), -bond(i1, 2, s0, end, x, rest2, ks, kd, ht))
        L = blk(-bond(i0 - 2, 2, s0, end, x, rest2, ks, kd, ht), -bond(i0 - 1, 1, s0, end, x, rest1, ks, kd, ht),
                O, -bond(i0 - 1, 2, s0, end, x, rest2, ks, kd, ht))
    s_out[k] = S
    l_out[k] = L
    u_out[k] = U
    b_out[k] = b


@wp.func
def pcr_eliminate(w: Blk, s_nb: Blk, back: Blk, far: Blk, b_nb: V6, s: Blk, b: V6):
    """Row k eliminates its coupling ``w`` to neighbour row n (diagonal ``s_nb``, right side ``b_nb``):
    with a = −w S_n⁻¹, S_k += a·``back`` (n's coupling towards k), b_k += a·b_n, and k's new coupling
    one stride further is a·``far`` (n's coupling away from k). Returns (S_k, new coupling, b_k)."""
    a = blk_neg(blk_mul(w, blk_inv(s_nb)))
    return blk_add(s, blk_mul(a, back)), blk_mul(a, far), v6_add(b, blk_vec(a, b_nb))


@wp.kernel
def pcr_level(
    s_in: wp.array(dtype=Blk), l_in: wp.array(dtype=Blk), u_in: wp.array(dtype=Blk), b_in: wp.array(dtype=V6),
    sb_k: wp.array(dtype=wp.int32), sb_m: wp.array(dtype=wp.int32), stride: int,
    s_out: wp.array(dtype=Blk), l_out: wp.array(dtype=Blk), u_out: wp.array(dtype=Blk), b_out: wp.array(dtype=V6),
):
    """One level of parallel cyclic reduction at ``stride``: row k takes in its neighbours k ± stride
    of the same chain (see module docstring). Reads *_in, writes *_out."""
    g = wp.tid()
    k = sb_k[g]
    m = sb_m[g]
    sn = s_in[g]
    bn = b_in[g]
    O = wp.mat33d()
    ln = blk(O, O, O, O)
    un = blk(O, O, O, O)
    if k - stride >= 0:
        gm = g - stride
        sn, ln, bn = pcr_eliminate(l_in[g], s_in[gm], u_in[gm], l_in[gm], b_in[gm], sn, bn)
    if k + stride < m:
        gp = g + stride
        sn, un, bn = pcr_eliminate(u_in[g], s_in[gp], l_in[gp], u_in[gp], b_in[gp], sn, bn)
    s_out[g] = sn
    l_out[g] = ln
    u_out[g] = un
    b_out[g] = bn


@wp.kernel
def pcr_finish(
    s_in: wp.array(dtype=Blk), b_in: wp.array(dtype=V6), sb_bead: wp.array(dtype=wp.int32),
    sb_end: wp.array(dtype=wp.int32), sb_chain: wp.array(dtype=wp.int32), chain_on: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
    theta: wp.float64, dt_s: wp.array(dtype=wp.float64), x_out: wp.array(dtype=wp.vec3d), v_out: wp.array(dtype=wp.vec3d),
):
    """Δ_k = S_k⁻¹ b_k of the fully reduced system, then v' = v + Δ, x' = x + (v + θΔ) h; an idle
    chain's beads are copied unchanged."""
    k = wp.tid()
    i0 = sb_bead[k]
    i1 = i0 + 1
    two = i1 < sb_end[k]
    if chain_on[sb_chain[k]] == 0:
        x_out[i0] = x[i0]
        v_out[i0] = v[i0]
        if two:
            x_out[i1] = x[i1]
            v_out[i1] = v[i1]
        return
    dt = dt_s[0]
    d = blk_vec(blk_inv(s_in[k]), b_in[k])
    v_out[i0] = v[i0] + d.a
    x_out[i0] = x[i0] + (v[i0] + theta * d.a) * dt
    if two:
        v_out[i1] = v[i1] + d.b
        x_out[i1] = x[i1] + (v[i1] + theta * d.b) * dt
