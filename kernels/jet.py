"""Kernels of the electrospinning jet (Reneker–Yarin bead model; PHYSICS.md §1), SI units, float64.

Layout: a batch of J independent jets, each a chain of up to C beads in row j of 2-D arrays
(J, C). Bead 0 is the leading (oldest) bead, bead n−1 the newest, next to the nozzle. Segment i
joins bead i to bead i+1 (to the fixed nozzle point for i = n−1), so bead i and "its" segment
share an index. Per segment: solution volume V (m³), its volume at insertion V0 (m³; sets the
charge and the polymer concentration c_p = c_p0 V0 / V), Maxwell stress σ (Pa), modulus G (Pa)
and relaxation time θ (s); the cross-section is π a² = V / l (volume conservation). Beads carry
half of each adjacent segment's mass and charge (``lump``); the nozzle carries half the top
segment's charge (Reneker's charged fixed bead). Landed beads are frozen, grounded (no charge
in the Coulomb sum) and keep anchoring the chain.
"""

import warp as wp

from .chain_pcr import V6, Blk, blk, blk_inv, blk_vec
from .errors import ERR_NAN

# forward-only: nothing here is differentiated, and the adjoint code would double the compile
wp.set_module_options({"enable_backward": False})

EPS0 = wp.constant(wp.float64(8.8541878128e-12))
PI = wp.constant(wp.float64(3.141592653589793))


@wp.struct
class JetParams:
    """Per-jet constants (SI). ``nozzle``: nozzle point (m), the collector is z = 0.
    ``field``: V₀/H (V/m); ``g``: gravity (m/s², 0 = off); ``alpha``: surface tension (N/m);
    ``rho``: solution density (kg/m³); ``rho_q``: charge density (C/m³); evaporation (``evap`` 1/0):
    ``diff`` vapour diffusivity D_a (m²/s), ``dc`` Δc (vapour excess over liquid density, 1),
    ``nu_air`` (m²/s), ``cp0`` initial polymer fraction, ``cp_solid`` fraction where it stops,
    ``mu0`` (Pa·s), ``theta0`` (s), ``vb``, ``vm``: μ/μ₀ = 10^{B (c_p^m − c_p0^m)}; air drag
    (``rho_air`` kg/m³, 0 = off); ``soft_scale``: Coulomb softening length over the bead's jet radius, entering as
    ``soft_form`` says (:func:`pair_field`; ``soft_noz``: the nozzle charge's radius there);
    ``feed``: the pump's flow into the top segment (m³/s; 0 = the dissertation's drawn feed, where the
    jet pulls fluid out only by inserting beads); ``solid_G``: modulus (Pa) of a segment once it has
    dried to ``cp_solid`` (it turns elastic, θ = ``SOLID_THETA``; 0 = it keeps the solution's law);
    ``insert_length``: distance (m) of the newest bead from the nozzle at which a bead is inserted
    (0 = no insertion), checked every step by :func:`hold_for_insertion`."""

    nozzle: wp.vec3d
    field: wp.float64
    g: wp.float64
    alpha: wp.float64
    rho: wp.float64
    rho_q: wp.float64
    evap: int
    diff: wp.float64
    dc: wp.float64
    nu_air: wp.float64
    cp0: wp.float64
    cp_solid: wp.float64
    mu0: wp.float64
    theta0: wp.float64
    vb: wp.float64
    vm: wp.float64
    rho_air: wp.float64
    soft_scale: wp.float64
    soft_form: int  # 0: R² + s²(a_i² + a_k²); 1: (R + s max(a_i, a_k))² (JETSPIN's regularisation)
    soft_noz: wp.float64  # m, the nozzle charge's own radius in the pair law: a₀ with soft_form 1, else 0
    feed: wp.float64
    needle: int
    focal: wp.float64
    eta0: wp.float64
    phi_scale: wp.float64
    solid_G: wp.float64
    insert_length: wp.float64
    closure: int  # 1: JETSPIN's top (held new bead, charge ramp, full-charge nozzle; Δ = insert_length); 0: free
    q_full: wp.float64  # C, a full bead of fresh fluid ρ_q π a₀² Δ (the closure's nozzle charge)
    rheo: int  # 0: μ/μ₀ = 10^{B (c_p^m − c_p0^m)} (Yarin); 1: μ/μ₀ = (c_p/c_p0)^vn (entangled)
    vn: wp.float64
    bend: int  # 1: the viscous bending moment 3 μ π a⁴ κ̇ / 4 (bending_assemble, bending_solve)
    bend_travel: wp.float64  # with bend: the largest h |Δv| / l a segment may take in a step (hold_for_bending; 0: unchecked)
    slender: int  # 1: the local slender-body field the bead sum misses (slender_field)
    capillary: int  # 0: Reneker's α π ā² k ĉ a bead; 1: −∇ of the surface energy, a tension α π a in each segment
    probe_z: wp.float64  # m, height of the probe plane (probe); only read when the batch probes


# ``frozen`` state of a new bead held on the nozzle line by JETSPIN's top closure: no forces, not moved,
# but charged (ramped in) and felt by the others; 1 = landed (grounded), 2 = landed and logged by the host
HELD = wp.constant(3)
FAR = wp.constant(wp.float64(1.0e3))  # m: where coulomb_sources puts a bead that is no source

# relaxation time (s) of a solidified segment: ≫ any flight (ms), so it is elastic, yet dt/θ stays
# resolvable in float64 (the exact Maxwell update needs 1 − e^{−dt/θ} ≠ 0)
SOLID_THETA = wp.constant(wp.float64(1.0))

# -- interaction laws ------------------------------------------------------------------------------
@wp.func
def maxwell_rate(sigma: wp.float64, ldot_over_l: wp.float64, G: wp.float64, theta: wp.float64):
    """dσ/dt (Pa/s) of a Maxwell element: G (dl/dt)/l − σ/θ (PHYSICS.md §1; the dissertation's
    Eq. 2.3 prints −θσ, a typo)."""
    return G * ldot_over_l - sigma / theta


@wp.func
def coulomb_field(xi: wp.vec3d, xk: wp.vec3d, qk: wp.float64, soft2: wp.float64):
    """Electric field (V/m) at xi of a point charge qk (C) at xk, softened: R² → R² + soft2 (m²)
    so that beads of a jet crossing itself stay finite (JETSPIN softens with the bead radius)."""
    d = xi - xk
    r2 = wp.dot(d, d) + soft2
    return qk / (wp.float64(4.0) * PI * EPS0 * r2 * wp.sqrt(r2)) * d


@wp.func
def coulomb_potential(xi: wp.vec3d, xk: wp.vec3d, qk: wp.float64, soft2: wp.float64):
    """Potential (V) at xi of the softened point charge qk (C) at xk whose field is :func:`coulomb_field`
    (R² → R² + soft2, m²): φ = qk / (4π ε₀ √(R² + soft2)), so that field = −∇φ."""
    d = xi - xk
    return qk / (wp.float64(4.0) * PI * EPS0 * wp.sqrt(wp.dot(d, d) + soft2))


@wp.func
def coulomb_field_linear(xi: wp.vec3d, xk: wp.vec3d, qk: wp.float64, s: wp.float64):
    """Electric field (V/m) at xi of a charge qk (C) at xk, regularised as JETSPIN does: magnitude
    qk / (4π ε₀ (R + s)²) along xi − xk, s (m) ≥ 0 a radius (zero at R = 0)."""
    d = xi - xk
    r = wp.length(d)
    if r == wp.float64(0.0):
        return wp.vec3d()
    return qk / (wp.float64(4.0) * PI * EPS0 * (r + s) * (r + s) * r) * d


@wp.func
def coulomb_potential_linear(xi: wp.vec3d, xk: wp.vec3d, qk: wp.float64, s: wp.float64):
    """Potential (V) at xi whose field is :func:`coulomb_field_linear`: qk / (4π ε₀ (R + s))."""
    return qk / (wp.float64(4.0) * PI * EPS0 * (wp.length(xi - xk) + s))


@wp.func
def pair_field(xi: wp.vec3d, xk: wp.vec3d, qk: wp.float64, ai: wp.float64, ak: wp.float64, p: JetParams):
    """Field (V/m) at bead i (radius ai, m) of charge qk (C) at xk (radius ak, m), softened by the jet's radii
    as ``p.soft_form`` says: 0, R² + s²(ai² + ak²) (:func:`coulomb_field`); 1, (R + s max(ai, ak))² (JETSPIN:
    the charge sits on a section of radius a, so two beads closer than their radii repel less than points;
    near a 50 µm nozzle this is the start-up's leading force, docs/jet.md). s = ``p.soft_scale``."""
    if p.soft_form == 1:
        return coulomb_field_linear(xi, xk, qk, p.soft_scale * wp.max(ai, ak))
    return coulomb_field(xi, xk, qk, p.soft_scale * p.soft_scale * (ai * ai + ak * ak))


@wp.func
def source_field(xi: wp.vec3d, src: wp.vec4d, ai: wp.float64, soft_k: wp.float64, p: JetParams):
    """:func:`pair_field` of a packed source (:func:`coulomb_sources`): src = (position m, charge C), soft_k its
    softening radius ak (m) squared for ``p.soft_form`` 0, ak itself for 1; the same arithmetic, bit for bit."""
    xk = wp.vec3d(src[0], src[1], src[2])
    if p.soft_form == 1:
        return coulomb_field_linear(xi, xk, src[3], p.soft_scale * wp.max(ai, soft_k))
    return coulomb_field(xi, xk, src[3], p.soft_scale * p.soft_scale * (ai * ai + soft_k))


@wp.func
def pair_potential(xi: wp.vec3d, xk: wp.vec3d, qk: wp.float64, ai: wp.float64, ak: wp.float64, p: JetParams):
    """Potential (V) at bead i whose field is :func:`pair_field` (same arguments)."""
    if p.soft_form == 1:
        return coulomb_potential_linear(xi, xk, qk, p.soft_scale * wp.max(ai, ak))
    return coulomb_potential(xi, xk, qk, p.soft_scale * p.soft_scale * (ai * ai + ak * ak))


@wp.func
def slender_field(xd: wp.vec3d, xi: wp.vec3d, xu: wp.vec3d, qd: wp.float64, qi: wp.float64, qu: wp.float64,
                  ai: wp.float64):
    """Field (V/m) at bead i that the bead-bead Coulomb sum misses, given beads i−1, i, i+1 at xd, xi, xu
    with charges qd, qi, qu (C) and the thread radius ai (m) at bead i.

    A line charge λ(s) on a thread of radius a has the local axial field −ln(1/a) λ′/(2π ε₀) (slender-body
    electrostatics: the potential's local part is λ ln(1/a)/(2π ε₀)); point charges Δ apart give
    −(λ′/(2π ε₀)) Σ_{k ≤ N} 1/k ≈ −ln(1/Δ) λ′/(2π ε₀), the same with the cut-off at Δ. The difference,
    −ln(Δ/a) λ′/(2π ε₀) along the thread, grows without bound as the jet thins and the beads stay Δ apart.
    λ on each segment is its two beads' half charges over its length; λ′ their difference over the mean
    of the two lengths Δ."""
    lu = wp.length(xu - xi)
    ld = wp.length(xi - xd)
    half = wp.float64(0.5)
    lam_u = half * (qi + qu) / lu
    lam_d = half * (qd + qi) / ld
    delta = half * (lu + ld)
    grad = (lam_u - lam_d) / delta
    t = (xu - xd) / wp.length(xu - xd)
    return -(wp.log(delta / ai) * grad / (wp.float64(2.0) * PI * EPS0)) * t


@wp.func
def needle_eta(x: wp.vec3d, p: JetParams):
    """(η (1), ∇η (1/m)) at x: the needle's prolate spheroidal coordinate of :func:`needle_field`, η = (r₋ − r₊)/(2a)
    with r± the distances to the foci (0, 0, ±a) on the nozzle axis; inside the needle, its surface value η₀."""
    axis = wp.vec3d(p.nozzle[0], p.nozzle[1], wp.float64(0.0))
    fm = axis - wp.vec3d(wp.float64(0.0), wp.float64(0.0), p.focal)
    fp = axis + wp.vec3d(wp.float64(0.0), wp.float64(0.0), p.focal)
    dm = x - fm
    dp = x - fp
    rm = wp.length(dm)
    rp = wp.length(dp)
    eta = wp.min((rm - rp) / (wp.float64(2.0) * p.focal), p.eta0)
    grad = (dm / rm - dp / rp) / (wp.float64(2.0) * p.focal)
    return eta, grad


@wp.func
def needle_field(x: wp.vec3d, p: JetParams):
    """Applied field (V/m) at x of a hyperboloidal needle at potential V₀ whose tip (radius of
    curvature R) is at the nozzle, over the grounded collector z = 0: the exact point–plane solution
    in prolate spheroidal coordinates (Eyring et al. 1928; Coelho & Debeau 1971). With foci at
    (0, 0, ±a) on the nozzle axis, a = √(H (H + R)), η = (r₋ − r₊)/(2a) (r± the distances to the foci)
    is 0 on the collector and η₀ = H/a on the needle, φ = V₀ artanh η / artanh η₀, and
    E = −∇φ = −V₀ ∇η / ((1 − η²) artanh η₀). ``phi_scale`` = V₀/artanh η₀ (V)."""
    eta, grad = needle_eta(x, p)
    return -p.phi_scale / (wp.float64(1.0) - eta * eta) * grad


@wp.func
def applied_potential(x: wp.vec3d, p: JetParams):
    """Potential (V) at x of the applied field over the grounded collector: the needle's
    V₀ artanh η / artanh η₀ (:func:`needle_field` is −∇ of it), or the uniform field's E z."""
    if p.needle == 1:
        eta, grad = needle_eta(x, p)
        return p.phi_scale * wp.float64(0.5) * wp.log((wp.float64(1.0) + eta) / (wp.float64(1.0) - eta))  # artanh
    return p.field * x[2]


@wp.func
def curvature_vector(a: wp.vec3d, b: wp.vec3d, c: wp.vec3d):
    """k·ĉ (1/m) at b of the circle through a, b, c: the curvature times the unit vector from b to
    the circle's centre; zero for collinear points."""
    u = a - b
    w = c - b
    n = wp.cross(u, w)
    n2 = wp.dot(n, n)
    uu = wp.dot(u, u)
    ww = wp.dot(w, w)
    out = wp.vec3d()
    if n2 > wp.float64(1e-30) * uu * ww:
        oc = wp.cross(uu * w - ww * u, n) / (wp.float64(2.0) * n2)  # centre − b
        out = oc / wp.dot(oc, oc)
    return out


@wp.func
def bending_jacobian(xa: wp.vec3d, xb: wp.vec3d, xc: wp.vec3d):
    """The viscous bending law at joint b between beads a (below) and c (above), positions in m: the
    matrices (1/m², 3×3 each) with K = Ja v_a + Jb v_b + Jc v_c (1/(m·s)), K the objective rate of the
    discrete curvature κ = (t₁ − t₀)/l̄, (ṫ₁ − ṫ₀)/l̄ less ω̄ × κ, the part a rotation of both segments at
    their mean angular velocity ω̄ = ½ (t₀ × ė₀/l₀ + t₁ × ė₁/l₁) gives (a bent thread turning as a whole
    is not bending), and l̄ (m). With ė = rate of e: ṫ = (I − t tᵀ) ė / l, (t × ė) × κ = ((t·κ) I − t κᵀ) ė."""
    e0 = xb - xa
    e1 = xc - xb
    l0 = wp.length(e0)
    l1 = wp.length(e1)
    t0 = e0 / l0
    t1 = e1 / l1
    lb = wp.float64(0.5) * (l0 + l1)
    kap = (t1 - t0) / lb
    eye = wp.identity(n=3, dtype=wp.float64)
    half = wp.float64(0.5)
    A = (eye - wp.outer(t1, t1)) * (wp.float64(1.0) / (l1 * lb)) - (wp.dot(t1, kap) * eye - wp.outer(t1, kap)) * (half / l1)
    C = (eye - wp.outer(t0, t0)) * (wp.float64(1.0) / (l0 * lb)) + (wp.dot(t0, kap) * eye - wp.outer(t0, kap)) * (half / l0)
    return C, -(A + C), A, lb  # K = A ė₁ − C ė₀ with ė₀ = v_b − v_a, ė₁ = v_c − v_b


@wp.func
def sherwood_rate(a: wp.float64, speed: wp.float64, l: wp.float64, p: JetParams):
    """dV/dt (m³/s, ≤ 0) of a jet segment of radius a and length l (m) moving at ``speed`` (m/s):
    −0.495 D_a Re^⅓ Sc^½ Δc π l with Re = 2 a |v| / ν_air, Sc = ν_air / D_a (Yarin 2001; the
    dissertation's Eq. 2.10)."""
    re = wp.float64(2.0) * a * speed / p.nu_air
    sc = p.nu_air / p.diff
    return -wp.float64(0.495) * p.diff * wp.pow(re, wp.float64(1.0) / wp.float64(3.0)) * wp.sqrt(sc) * p.dc * PI * l


@wp.func
def ziabicki_drag(vt: wp.float64, a: wp.float64, length: wp.float64, p: JetParams):
    """Axial air friction (N, opposing vt, the speed along the jet, m/s) on a jet piece of radius a
    and length ``length`` (m): 0.65 π ρ_air a v² (2 a |v| / ν_air)^−0.81 per length (Ziabicki's
    correlation, as in Reneker et al. 2000)."""
    s = wp.abs(vt)
    out = wp.float64(0.0)
    if s > wp.float64(0.0):
        re = wp.float64(2.0) * a * s / p.nu_air
        out = -wp.float64(0.65) * PI * p.rho_air * a * s * vt * wp.pow(re, wp.float64(-0.81)) * length
    return out


# -- state helpers ---------------------------------------------------------------------------------
@wp.func
def top(x: wp.array2d(dtype=wp.vec3d), j: int, i: int, n: int, nozzle: wp.vec3d):
    """Upper end of segment i of jet j: bead i+1, or the nozzle for the top segment."""
    out = nozzle
    if i + 1 < n:
        out = x[j, i + 1]
    return out


@wp.func
def jet_radius(vol: wp.float64, l: wp.float64):
    """Radius a (m) of a segment of volume ``vol`` (m³) and length l (m): π a² l = V."""
    return wp.sqrt(vol / (PI * l))


@wp.func
def polymer_fraction(cp0: wp.float64, vol0: wp.float64, vol: wp.float64):
    """Polymer weight fraction c_p (1) of a segment fed as ``vol0`` (m³) at c_p0 and now ``vol`` (m³):
    the polymer stays, the solvent evaporates, c_p = c_p0 V0/V."""
    return cp0 * vol0 / vol


@wp.func
def bead_section(x: wp.array2d(dtype=wp.vec3d), vol: wp.array2d(dtype=wp.float64),
                 vol0: wp.array2d(dtype=wp.float64), j: int, i: int, n: int, nozzle: wp.vec3d, cp0: wp.float64):
    """(ā (m), c̄_p (1)) at bead i of jet j: the jet radius and polymer fraction, the mean of the bead's two
    segments (the segment above alone for the leading bead); what ``land`` and ``probe`` record."""
    xi = x[j, i]
    a = jet_radius(vol[j, i], wp.length(top(x, j, i, n, nozzle) - xi))
    cp = polymer_fraction(cp0, vol0[j, i], vol[j, i])
    if i > 0:
        a = wp.float64(0.5) * (a + jet_radius(vol[j, i - 1], wp.length(xi - x[j, i - 1])))
        cp = wp.float64(0.5) * (cp + polymer_fraction(cp0, vol0[j, i - 1], vol[j, i - 1]))
    return a, cp


@wp.func
def above(x: wp.array2d(dtype=wp.vec3d), k: wp.array2d(dtype=wp.vec3d), h: wp.float64, j: int, i: int,
          n: int, nozzle: wp.vec3d):
    """Stage position of the upper end of segment i: bead i+1, or the nozzle for the top segment."""
    out = nozzle
    if i + 1 < n:
        out = x[j, i + 1] + h * k[j, i + 1]
    return out


@wp.func
def held_charge_ramp(x: wp.array2d(dtype=wp.vec3d), j: int, i: int, p: JetParams):
    """JETSPIN's closure: the fraction (0-1) of its charge a held new bead i carries, rising linearly
    as its leading neighbour i−1 moves from 1.5 Δ to 2 Δ from the nozzle (where the bead is released)."""
    if i == 0:
        return wp.float64(1.0)
    d = wp.length(x[j, i - 1] - p.nozzle)
    return wp.clamp((d - wp.float64(1.5) * p.insert_length) / (wp.float64(0.5) * p.insert_length), wp.float64(0.0),
                    wp.float64(1.0))


@wp.func
def moves(frozen: wp.array2d(dtype=wp.int32), j: int, k: int, n: int):
    """Whether bead k of jet j moves: not the nozzle (k = n), not frozen (landed) or held."""
    return k < n and frozen[j, k] == 0


@wp.func
def bead_position(x: wp.array2d(dtype=wp.vec3d), j: int, k: int, n: int, nozzle: wp.vec3d):
    """Position (m) of bead k of jet j; k = n is the nozzle."""
    if k >= n:
        return nozzle
    return x[j, k]


@wp.func
def bead_velocity(v: wp.array2d(dtype=wp.vec3d), frozen: wp.array2d(dtype=wp.int32), j: int, k: int, n: int):
    """Velocity (m/s) of bead k of jet j; zero for the nozzle (k = n) and a frozen or held bead."""
    if not moves(frozen, j, k, n):
        return wp.vec3d()
    return v[j, k]


@wp.func
def bending_viscosity(vol: wp.array2d(dtype=wp.float64), G: wp.array2d(dtype=wp.float64),
                      theta: wp.array2d(dtype=wp.float64), j: int, k: int, l: wp.float64):
    """B = 3 μ π a⁴/4 = 3 μ (π a²)²/(4π) (N·m²·s) of segment k (length l, m) with μ = G θ (Pa·s)."""
    area = vol[j, k] / l
    return wp.float64(3.0) * G[j, k] * theta[j, k] * area * area / (wp.float64(4.0) * PI)


@wp.func
def joint_weight(vol: wp.array2d(dtype=wp.float64), G: wp.array2d(dtype=wp.float64),
                 theta: wp.array2d(dtype=wp.float64), j: int, k: int, xa: wp.vec3d, xb: wp.vec3d, xc: wp.vec3d,
                 lb: wp.float64):
    """W = B l̄ (N·m³·s) of joint k: the dissipation there is R = ½ W |K|² (W), B the mean of its segments'."""
    B = wp.float64(0.5) * (bending_viscosity(vol, G, theta, j, k - 1, wp.length(xb - xa))
                           + bending_viscosity(vol, G, theta, j, k, wp.length(xc - xb)))
    return B * lb


@wp.func
def joint(x: wp.array2d(dtype=wp.vec3d), frozen: wp.array2d(dtype=wp.int32), vol: wp.array2d(dtype=wp.float64),
          G: wp.array2d(dtype=wp.float64), theta: wp.array2d(dtype=wp.float64), j: int, k: int, n: int, nozzle: wp.vec3d):
    """Joint k (bead k, between segments k−1 and k) of jet j: (Ja, Jb, Jc, W) of :func:`bending_jacobian` for its
    beads k−1, k, k+1, a bead that does not move (frozen, held, the nozzle) given a zero matrix, and its
    weight W = B l̄ (N·m³·s: the dissipation there is ½ W |K|²). All zero where k is no joint (k = 0, the
    free leading end, or k ≥ n: the nozzle is a hinge, or a segment of zero length)."""
    zero = wp.mat33d()
    if k < 1 or k >= n:
        return zero, zero, zero, wp.float64(0.0)
    xa = bead_position(x, j, k - 1, n, nozzle)
    xb = bead_position(x, j, k, n, nozzle)
    xc = bead_position(x, j, k + 1, n, nozzle)
    if wp.length(xb - xa) == wp.float64(0.0) or wp.length(xc - xb) == wp.float64(0.0):
        return zero, zero, zero, wp.float64(0.0)  # two beads landed on one spot: no tangent, no joint
    Ja, Jb, Jc, lb = bending_jacobian(xa, xb, xc)
    if not moves(frozen, j, k - 1, n):
        Ja = zero
    if not moves(frozen, j, k, n):
        Jb = zero
    if not moves(frozen, j, k + 1, n):
        Jc = zero
    return Ja, Jb, Jc, joint_weight(vol, G, theta, j, k, xa, xb, xc, lb)


@wp.func
def viscous_bending_force(x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d),
                          frozen: wp.array2d(dtype=wp.int32), vol: wp.array2d(dtype=wp.float64),
                          G: wp.array2d(dtype=wp.float64), theta: wp.array2d(dtype=wp.float64), j: int, i: int, n: int,
                          nozzle: wp.vec3d):
    """Force (N) on bead i of the viscous bending at joints i−1, i, i+1: f = −∂R/∂ẋ_i = −Σ W J_iᵀ K, R the
    Rayleigh dissipation Σ_k ½ W_k |K_k|² (a viscous thread's bending moment 3 μ π a⁴ κ̇/4: Trouton's
    bending viscosity 3 μ I). The explicit form of the law (the tests' check); the engine takes it
    implicitly (:func:`bending_assemble`, :func:`bending_solve`)."""
    f = wp.vec3d()
    for k in range(i - 1, i + 2):
        Ja, Jb, Jc, W = joint(x, frozen, vol, G, theta, j, k, n, nozzle)
        K = (Ja @ bead_velocity(v, frozen, j, k - 1, n) + Jb @ bead_velocity(v, frozen, j, k, n)
             + Jc @ bead_velocity(v, frozen, j, k + 1, n))
        Ji = Jc  # bead i is joint k's upper bead (k = i − 1) ...
        if k == i:
            Ji = Jb
        if k == i + 1:
            Ji = Ja
        f = f - W * (wp.transpose(Ji) @ K)
    return f


# -- kernels ---------------------------------------------------------------------------------------
@wp.kernel
def coulomb_sources(
    x: wp.array2d(dtype=wp.vec3d), kx_in: wp.array2d(dtype=wp.vec3d), c: wp.float64, dt: wp.array(dtype=wp.float64),
    n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams), q: wp.array2d(dtype=wp.float64),
    frozen: wp.array2d(dtype=wp.int32), soft: wp.array2d(dtype=wp.float64),
    src: wp.array2d(dtype=wp.vec4d), src_soft: wp.array2d(dtype=wp.float64),
):
    """The Coulomb sum's sources at the stage point x + c·dt·kx_in, one pass before :func:`rates`' O(n²) loop:
    src (J, C) = (position m, charge C), src_soft (J, C) = the bead's softening radius a (m) squared for
    ``soft_form`` 0, a itself for 1 (what :func:`pair_field` takes of it). A grounded bead is no source: charge 0,
    radius 0, placed 1 km off (its own radius may be undefined, e.g. a zero-length landed segment's, and a bead in
    the air may sit on its spot), so its term is an exact zero. The loop then reads one packed record a pair with
    no branch on the bead's state: 1.6× faster on a CPU core (ps-jet, 706 beads), the same field bit for bit."""
    j, k = wp.tid()
    if k >= n_b[j]:
        return
    if frozen[j, k] == 0 or frozen[j, k] == HELD:
        y = x[j, k] + c * dt[j] * kx_in[j, k]
        src[j, k] = wp.vec4d(y[0], y[1], y[2], q[j, k])
        a = soft[j, k]
        if params[j].soft_form == 0:
            a = a * a
        src_soft[j, k] = a
    else:
        src[j, k] = wp.vec4d(FAR, FAR, FAR, wp.float64(0.0))
        src_soft[j, k] = wp.float64(0.0)


@wp.kernel
def rates(
    x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), sig: wp.array2d(dtype=wp.float64),
    kx_in: wp.array2d(dtype=wp.vec3d), kv_in: wp.array2d(dtype=wp.vec3d), ks_in: wp.array2d(dtype=wp.float64),
    c: wp.float64, dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams),
    q_noz: wp.array(dtype=wp.float64), m: wp.array2d(dtype=wp.float64), q: wp.array2d(dtype=wp.float64),
    vol: wp.array2d(dtype=wp.float64), G: wp.array2d(dtype=wp.float64), theta: wp.array2d(dtype=wp.float64),
    frozen: wp.array2d(dtype=wp.int32), soft: wp.array2d(dtype=wp.float64),
    src: wp.array2d(dtype=wp.vec4d), src_soft: wp.array2d(dtype=wp.float64),
    kx: wp.array2d(dtype=wp.vec3d), kv: wp.array2d(dtype=wp.vec3d), ks: wp.array2d(dtype=wp.float64),
):
    """Time derivatives (dx/dt, dv/dt, dσ/dt) at the stage point (x, v, σ) + c·dt·(kx_in, kv_in, ks_in); src,
    src_soft: that stage's Coulomb sources (:func:`coulomb_sources`).

    Force on bead i (PHYSICS.md §1): the Maxwell tensions π a_i² σ_i t_i − π a_{i−1}² σ_{i−1} t_{i−1},
    surface tension α π ā_i² k_i ĉ_i (curvature of r_{i−1}, r_i, r_{i+1}; or, with ``capillary`` 1, the surface
    energy's tensions α π (a_i t_i − a_{i−1} t_{i−1})), the field −q_i E ẑ, the
    Coulomb sum over the jet's other ungrounded beads and the nozzle charge (softened by the beads'
    radii ``soft``, m), gravity and air drag where the jet's params ask. One thread per (jet, bead).
    """
    j, i = wp.tid()
    n = n_b[j]
    if i >= n:
        return
    p = params[j]
    h = c * dt[j]
    xi = x[j, i] + h * kx_in[j, i]
    vi = v[j, i] + h * kv_in[j, i]
    si = sig[j, i] + h * ks_in[j, i]
    xu = above(x, kx_in, h, j, i, n, p.nozzle)
    vu = wp.vec3d()
    if i + 1 < n:
        vu = v[j, i + 1] + h * kv_in[j, i + 1]
    d = xu - xi
    l = wp.length(d)
    t = wp.vec3d()
    strain_rate = wp.float64(0.0)
    if l > wp.float64(0.0):  # (two beads landed on one spot, a straight jet coiling in place: no segment left)
        t = d / l
        strain_rate = wp.dot(vu - vi, t) / l
    if i == n - 1:  # the pumped fluid fills part of the top segment's growth: only the rest stretches it
        strain_rate = strain_rate - p.feed / vol[j, i]
    ks[j, i] = maxwell_rate(si, strain_rate, G[j, i], theta[j, i])
    if frozen[j, i] != 0:
        kx[j, i] = wp.vec3d()
        kv[j, i] = wp.vec3d()
        return
    area = vol[j, i] / l
    f = area * si * t
    if p.capillary == 1:  # −∂/∂x_i of the surface energy 2 α √(π V l) of the segment above: α π a along it
        f = f + p.alpha * wp.sqrt(PI * area) * t
    if i > 0:
        xd = x[j, i - 1] + h * kx_in[j, i - 1]
        dd = xi - xd
        ld = wp.length(dd)
        sd = sig[j, i - 1] + h * ks_in[j, i - 1]
        area_d = vol[j, i - 1] / ld
        f = f - area_d * sd * (dd / ld)
        if p.capillary == 1:  # and of the segment below
            f = f - p.alpha * wp.sqrt(PI * area_d) * (dd / ld)
        else:  # Reneker's curvature force (not the gradient of an energy; per bead, whatever the spacing)
            abar = wp.float64(0.5) * (wp.sqrt(area / PI) + wp.sqrt(area_d / PI))
            f = f + p.alpha * PI * abar * abar * curvature_vector(xd, xi, xu)
        # between two free beads (not at the top or a landing): the near field the Coulomb sum below misses
        if p.slender == 1 and i + 1 < n and frozen[j, i - 1] == 0 and frozen[j, i + 1] == 0:
            f = f + q[j, i] * slender_field(xd, xi, xu, q[j, i - 1], q[j, i], q[j, i + 1],
                                            wp.sqrt(wp.float64(0.5) * (area + area_d) / PI))
    qi = q[j, i]
    if p.needle == 1:
        f = f + qi * needle_field(xi, p)
    else:
        f = f + wp.vec3d(wp.float64(0.0), wp.float64(0.0), -qi * p.field)
    e = pair_field(xi, p.nozzle, q_noz[j], soft[j, i], p.soft_noz, p)
    ai = soft[j, i]
    for k in range(n):  # the O(n²) sum over the packed sources
        if k != i:
            e = e + source_field(xi, src[j, k], ai, src_soft[j, k], p)
    f = f + qi * e
    if p.rho_air > wp.float64(0.0):  # axial air friction on the bead's share of its segments
        tt = t
        share = wp.float64(0.5) * l
        if i > 0:
            tt = t + (xi - (x[j, i - 1] + h * kx_in[j, i - 1]))
            tt = tt / wp.length(tt)
            share = share + wp.float64(0.5) * wp.length(xi - (x[j, i - 1] + h * kx_in[j, i - 1]))
        f = f + ziabicki_drag(wp.dot(vi, tt), wp.sqrt(area / PI), share, p) * tt
    a = f / m[j, i] - wp.vec3d(wp.float64(0.0), wp.float64(0.0), p.g)
    kx[j, i] = vi
    kv[j, i] = a


@wp.kernel
def potentials(
    x: wp.array2d(dtype=wp.vec3d), n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams),
    q: wp.array2d(dtype=wp.float64), frozen: wp.array2d(dtype=wp.int32), soft: wp.array2d(dtype=wp.float64),
    q_noz: wp.array(dtype=wp.float64),
    phi_c: wp.array2d(dtype=wp.float64), phi_n: wp.array2d(dtype=wp.float64), phi_a: wp.array2d(dtype=wp.float64),
):
    """Per bead i of jet j (one thread each), the potentials (V) whose gradients ``rates`` takes as forces:
    ``phi_c`` of the jet's other charged beads (the same pairs and softening as the Coulomb sum there),
    ``phi_n`` of the nozzle charge, ``phi_a`` of the applied field. The electrostatic energy is then
    Σ q (½ phi_c + phi_n + phi_a) over the charged beads (warpfiber/jet/energy.py). ``n_b``: bead counts."""
    j, i = wp.tid()
    if i >= n_b[j]:
        return
    p = params[j]
    xi = x[j, i]
    acc = wp.float64(0.0)
    for k in range(n_b[j]):
        if k != i and (frozen[j, k] == 0 or frozen[j, k] == HELD):
            acc = acc + pair_potential(xi, x[j, k], q[j, k], soft[j, i], soft[j, k], p)
    phi_c[j, i] = acc
    phi_n[j, i] = pair_potential(xi, p.nozzle, q_noz[j], soft[j, i], p.soft_noz, p)
    phi_a[j, i] = applied_potential(xi, p)


@wp.kernel
def rk4_combine(
    dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32), frozen: wp.array2d(dtype=wp.int32),
    k1x: wp.array2d(dtype=wp.vec3d), k1v: wp.array2d(dtype=wp.vec3d), k1s: wp.array2d(dtype=wp.float64),
    k2x: wp.array2d(dtype=wp.vec3d), k2v: wp.array2d(dtype=wp.vec3d), k2s: wp.array2d(dtype=wp.float64),
    k3x: wp.array2d(dtype=wp.vec3d), k3v: wp.array2d(dtype=wp.vec3d), k3s: wp.array2d(dtype=wp.float64),
    k4x: wp.array2d(dtype=wp.vec3d), k4v: wp.array2d(dtype=wp.vec3d), k4s: wp.array2d(dtype=wp.float64),
    x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), sig: wp.array2d(dtype=wp.float64),
    err: wp.array(dtype=wp.int32),
):
    """Classical RK4 update of (x, v, σ) from the four stages' derivatives (in place)."""
    j, i = wp.tid()
    if i >= n_b[j]:
        return
    w = dt[j] / wp.float64(6.0)
    two = wp.float64(2.0)
    s = sig[j, i] + w * (k1s[j, i] + two * k2s[j, i] + two * k3s[j, i] + k4s[j, i])
    sig[j, i] = s
    if frozen[j, i] == 0:
        xn = x[j, i] + w * (k1x[j, i] + two * k2x[j, i] + two * k3x[j, i] + k4x[j, i])
        vn = v[j, i] + w * (k1v[j, i] + two * k2v[j, i] + two * k3v[j, i] + k4v[j, i])
        x[j, i] = xn
        v[j, i] = vn
        if not (wp.isfinite(wp.dot(xn, xn)) and wp.isfinite(wp.dot(vn, vn)) and wp.isfinite(s)):
            wp.atomic_or(err, j, ERR_NAN)


@wp.kernel
def symplectic_update(
    dt: wp.array(dtype=wp.float64), dt_kick: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32),
    frozen: wp.array2d(dtype=wp.int32),
    kv: wp.array2d(dtype=wp.vec3d), x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d),
    x_old: wp.array2d(dtype=wp.vec3d), err: wp.array(dtype=wp.int32),
):
    """Symplectic Euler: v += h·a, x += dt·v (new v); keeps the old positions for the stress. h = ``dt_kick`` (J,) s
    where > 0: the host's (dt_prev + dt)/2 at the first step of a frame whose step changed (the velocities live at
    the half steps); else dt (``clock`` clears it after each step)."""
    j, i = wp.tid()
    if i >= n_b[j]:
        return
    x_old[j, i] = x[j, i]
    if frozen[j, i] == 0:
        h = dt_kick[j]
        if h <= wp.float64(0.0):
            h = dt[j]
        vn = v[j, i] + h * kv[j, i]
        xn = x[j, i] + dt[j] * vn
        v[j, i] = vn
        x[j, i] = xn
        if not (wp.isfinite(wp.dot(xn, xn)) and wp.isfinite(wp.dot(vn, vn))):
            wp.atomic_or(err, j, ERR_NAN)


@wp.kernel
def maxwell_exact(
    dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams),
    x_old: wp.array2d(dtype=wp.vec3d), x: wp.array2d(dtype=wp.vec3d), G: wp.array2d(dtype=wp.float64),
    theta: wp.array2d(dtype=wp.float64), vol: wp.array2d(dtype=wp.float64), sig: wp.array2d(dtype=wp.float64),
):
    """Stress over a step with ln l linear in time: the Maxwell element's exact solution,
    σ ← σ e^{−h/θ} + G θ (ln(l₁/l₀)/h)(1 − e^{−h/θ}) (unconditionally stable in θ)."""
    j, i = wp.tid()
    n = n_b[j]
    if i >= n:
        return
    noz = params[j].nozzle
    l0 = wp.length(top(x_old, j, i, n, noz) - x_old[j, i])
    l1 = wp.length(top(x, j, i, n, noz) - x[j, i])
    h = dt[j]
    strain = wp.float64(0.0)
    if l0 > wp.float64(0.0) and l1 > wp.float64(0.0):  # (zero length: two beads landed on one spot)
        strain = wp.log(l1 / l0)
    if i == n - 1:  # the pumped fluid fills part of the top segment's growth (see ``rates``)
        strain = strain - params[j].feed * h / vol[j, i]
    th = theta[j, i]
    e = wp.exp(-h / th)
    sig[j, i] = sig[j, i] * e + G[j, i] * th * (strain / h) * (wp.float64(1.0) - e)


@wp.kernel
def land(
    t: wp.array(dtype=wp.float64), dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32),
    params: wp.array(dtype=JetParams), vol: wp.array2d(dtype=wp.float64), vol0: wp.array2d(dtype=wp.float64),
    x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), frozen: wp.array2d(dtype=wp.int32),
    land_t: wp.array2d(dtype=wp.float64), land_v: wp.array2d(dtype=wp.vec3d), land_a: wp.array2d(dtype=wp.float64),
    land_cp: wp.array2d(dtype=wp.float64), envelope: wp.array(dtype=wp.float64),
):
    """Beads that reached the collector (z ≤ 0) freeze (``frozen`` 1); their landing time (s), velocity
    (m/s), local jet radius ā (m) and polymer weight fraction c̄_p = c_p0 V0/V (1; both the mean of
    the bead's two segments) are recorded. ``envelope``: the largest distance (m) of any bead from
    the nozzle axis so far. Positions are only read here: :func:`ground` puts the new landings on the
    collector after (a bead's radius reads its neighbour, which may land in the same step: in place, the
    result would depend on the threads' order)."""
    j, i = wp.tid()
    n = n_b[j]
    if i >= n:
        return
    xi = x[j, i]
    noz = params[j].nozzle
    wp.atomic_max(envelope, j, wp.sqrt((xi[0] - noz[0]) * (xi[0] - noz[0]) + (xi[1] - noz[1]) * (xi[1] - noz[1])))
    if frozen[j, i] != 0 or xi[2] > wp.float64(0.0):
        return
    frozen[j, i] = 1
    land_t[j, i] = t[j] + dt[j]
    land_v[j, i] = v[j, i]
    a, cp = bead_section(x, vol, vol0, j, i, n, noz, params[j].cp0)
    land_a[j, i] = a
    land_cp[j, i] = cp


@wp.kernel
def ground(n_b: wp.array(dtype=wp.int32), frozen: wp.array2d(dtype=wp.int32), x: wp.array2d(dtype=wp.vec3d),
           v: wp.array2d(dtype=wp.vec3d)):
    """Beads landed and not yet logged (``frozen`` 1) rest on the collector: z = 0 (m), v = 0."""
    j, i = wp.tid()
    if i >= n_b[j] or frozen[j, i] != 1:
        return
    xi = x[j, i]
    x[j, i] = wp.vec3d(xi[0], xi[1], wp.float64(0.0))
    v[j, i] = wp.vec3d()


@wp.kernel
def probe(
    t: wp.array(dtype=wp.float64), dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32),
    params: wp.array(dtype=JetParams), vol: wp.array2d(dtype=wp.float64), vol0: wp.array2d(dtype=wp.float64),
    x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d),
    probe_t: wp.array2d(dtype=wp.float64), probe_v: wp.array2d(dtype=wp.vec3d), probe_a: wp.array2d(dtype=wp.float64),
    probe_cp: wp.array2d(dtype=wp.float64),
):
    """A bead's first step below the probe plane z = ``params.probe_z`` (m) records, as ``land`` does at the
    collector, the time (s), velocity (m/s), jet radius ā (m) and polymer fraction c̄_p (1) there; ``probe_t``
    0 = not crossed yet. The thread is still free there, so these sample the stream, not the coils the
    collector lays it in (docs/jet.md, "The stream above the collector")."""
    j, i = wp.tid()
    n = n_b[j]
    if i >= n or probe_t[j, i] > wp.float64(0.0):
        return
    xi = x[j, i]
    if xi[2] > params[j].probe_z:
        return
    probe_t[j, i] = t[j] + dt[j]
    probe_v[j, i] = v[j, i]
    a, cp = bead_section(x, vol, vol0, j, i, n, params[j].nozzle, params[j].cp0)
    probe_a[j, i] = a
    probe_cp[j, i] = cp


@wp.kernel
def pump(
    dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams),
    vol: wp.array2d(dtype=wp.float64), vol0: wp.array2d(dtype=wp.float64), sig: wp.array2d(dtype=wp.float64),
    work: wp.array(dtype=wp.float64),
):
    """The pump pushes Q·dt (m³) of fresh, stress-free solution into each running jet's top segment
    (one thread per jet); the segment's stress is the volume-weighted mean, σ ← σ V/(V + Q dt). ``work``
    (J, cumulative) gains the pump's work −σ Q dt: it pushes against the top segment's pressure −σ (a
    compressed top takes work, a stretched one draws the fluid out and gives it back; the energy audit's)."""
    j = wp.tid()
    n = n_b[j]
    dv = params[j].feed * dt[j]
    if n == 0 or dv == wp.float64(0.0):
        return
    i = n - 1
    work[j] = work[j] - sig[j, i] * dv
    v_old = vol[j, i]
    vol[j, i] = v_old + dv
    vol0[j, i] = vol0[j, i] + dv
    sig[j, i] = sig[j, i] * v_old / (v_old + dv)


@wp.kernel
def bending_assemble(
    dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams),
    x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), m: wp.array2d(dtype=wp.float64),
    frozen: wp.array2d(dtype=wp.int32), vol: wp.array2d(dtype=wp.float64), G: wp.array2d(dtype=wp.float64),
    theta: wp.array2d(dtype=wp.float64),
    Dg: wp.array2d(dtype=wp.mat33d), U1: wp.array2d(dtype=wp.mat33d), U2: wp.array2d(dtype=wp.mat33d),
    rhs: wp.array2d(dtype=wp.vec3d),
):
    """Row i of (M + h D) v⁺ = M v, the viscous bending's backward-Euler step: the diagonal block Dg
    (kg), the blocks to beads i+1 (U1) and i+2 (U2), and M v (kg·m/s). D is block-pentadiagonal (a joint
    couples its three beads). A bead that does not move gets the row v⁺ = 0 (it is not written back)."""
    j, i = wp.tid()
    n = n_b[j]
    p = params[j]
    if i >= n or p.bend == 0:
        return
    h = dt[j]
    noz = p.nozzle
    eye = wp.identity(n=3, dtype=wp.float64)
    if frozen[j, i] != 0:
        Dg[j, i] = eye
        U1[j, i] = wp.mat33d()
        U2[j, i] = wp.mat33d()
        rhs[j, i] = wp.vec3d()
        return
    # bead i is bead c of joint i−1, b of joint i, a of joint i+1; D's block (r, c) = Σ W J_rᵀ J_c
    Am, Bm, Cm, Wm = joint(x, frozen, vol, G, theta, j, i - 1, n, noz)
    A0, B0, C0, W0 = joint(x, frozen, vol, G, theta, j, i, n, noz)
    Ap, Bp, Cp, Wp = joint(x, frozen, vol, G, theta, j, i + 1, n, noz)
    Dg[j, i] = m[j, i] * eye + h * (Wm * (wp.transpose(Cm) @ Cm) + W0 * (wp.transpose(B0) @ B0)
                                    + Wp * (wp.transpose(Ap) @ Ap))
    U1[j, i] = h * (W0 * (wp.transpose(B0) @ C0) + Wp * (wp.transpose(Ap) @ Bp))
    U2[j, i] = h * (Wp * (wp.transpose(Ap) @ Cp))
    rhs[j, i] = m[j, i] * v[j, i]


@wp.kernel
def bending_solve(
    n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams), frozen: wp.array2d(dtype=wp.int32),
    Dg: wp.array2d(dtype=wp.mat33d), U1: wp.array2d(dtype=wp.mat33d), U2: wp.array2d(dtype=wp.mat33d),
    rhs: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d),
):
    """Solve the block-pentadiagonal SPD system of :func:`bending_assemble` for one jet per thread (block
    Gaussian elimination without pivoting, O(n), in place on Dg, U1, rhs), and write v⁺ of the moving
    beads. Backward Euler of the bending dissipation: stable at any step (it only takes kinetic energy
    away); explicit, its rate 16 B/(m l³) would hold ps-cone-jet's step 25× under the jet's own."""
    j = wp.tid()
    n = n_b[j]
    if n == 0 or params[j].bend == 0:
        return
    for i in range(n):
        inv = wp.inverse(Dg[j, i])
        if i + 1 < n:
            L = wp.transpose(U1[j, i]) @ inv
            Dg[j, i + 1] = Dg[j, i + 1] - L @ U1[j, i]
            U1[j, i + 1] = U1[j, i + 1] - L @ U2[j, i]
            rhs[j, i + 1] = rhs[j, i + 1] - L @ rhs[j, i]
        if i + 2 < n:
            L2 = wp.transpose(U2[j, i]) @ inv
            Dg[j, i + 2] = Dg[j, i + 2] - L2 @ U2[j, i]
            rhs[j, i + 2] = rhs[j, i + 2] - L2 @ rhs[j, i]
    up1 = wp.vec3d()
    up2 = wp.vec3d()
    for r in range(n):
        i = n - 1 - r
        vi = wp.inverse(Dg[j, i]) @ (rhs[j, i] - U1[j, i] @ up1 - U2[j, i] @ up2)
        if frozen[j, i] == 0:
            v[j, i] = vi
        up2 = up1
        up1 = vi


@wp.kernel
def bending_pack(
    n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams), Dg: wp.array2d(dtype=wp.mat33d),
    U1: wp.array2d(dtype=wp.mat33d), U2: wp.array2d(dtype=wp.mat33d), rhs: wp.array2d(dtype=wp.vec3d), cs: int,
    s_out: wp.array(dtype=Blk), l_out: wp.array(dtype=Blk), u_out: wp.array(dtype=Blk), b_out: wp.array(dtype=V6),
    sb_k: wp.array(dtype=wp.int32), sb_m: wp.array(dtype=wp.int32),
):
    """The system of :func:`bending_assemble` as block-tridiagonal rows of bead pairs (2k, 2k+1), for the
    parallel cyclic reduction of kernels/chain_pcr.py (``pcr_level``): superblock g = j·cs + k of jet j holds
    S_k (the pair's diagonal), U_k (to pair k+1: bead 2k couples to 2k+2, bead 2k+1 to 2k+2 and 2k+3),
    L_k = U_{k−1}ᵀ and the right side M v (kg·m/s). Pairs past the jet's ⌈n/2⌉ and the dummy second bead
    of an odd n are identity rows without couplings. One thread a pair: on a GPU the serial sweep
    (:func:`bending_solve`, one thread a jet) is ~1 µs a bead a step."""
    j, k = wp.tid()
    g = j * cs + k
    n = n_b[j]
    m = (n + 1) // 2
    if params[j].bend == 0:
        m = 0
    sb_k[g] = k
    sb_m[g] = m
    eye = wp.identity(n=3, dtype=wp.float64)
    O = wp.mat33d()
    none = blk(O, O, O, O)
    zero = V6()
    if k >= m:
        s_out[g] = blk(eye, O, O, eye)
        l_out[g] = none
        u_out[g] = none
        b_out[g] = zero
        return
    i0 = 2 * k
    i1 = i0 + 1
    two = i1 < n
    c01 = O
    d1 = eye
    r = V6()
    r.a = rhs[j, i0]
    if two:
        c01 = U1[j, i0]
        d1 = Dg[j, i1]
        r.b = rhs[j, i1]
    s_out[g] = blk(Dg[j, i0], c01, wp.transpose(c01), d1)
    b_out[g] = r
    u = none
    if k + 1 < m:  # then bead 2k+2 exists (and so does 2k+1)
        bb = O
        if i0 + 3 < n:
            bb = U2[j, i1]
        u = blk(U2[j, i0], O, U1[j, i1], bb)
    u_out[g] = u
    lo = none
    if k >= 1:  # U_{k−1} = [[U2[2k−2], 0], [U1[2k−1], U2[2k−1]]], transposed
        ubb = O
        if two:
            ubb = wp.transpose(U2[j, i0 - 1])
        lo = blk(wp.transpose(U2[j, i0 - 2]), wp.transpose(U1[j, i0 - 1]), O, ubb)
    l_out[g] = lo


@wp.kernel
def bending_pcr_finish(
    n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams), frozen: wp.array2d(dtype=wp.int32),
    s_in: wp.array(dtype=Blk), b_in: wp.array(dtype=V6), cs: int, v: wp.array2d(dtype=wp.vec3d),
):
    """v⁺ = S_k⁻¹ b_k of the fully reduced system (m/s), written for the beads that move (as
    :func:`bending_solve` does)."""
    j, k = wp.tid()
    n = n_b[j]
    i0 = 2 * k
    if params[j].bend == 0 or i0 >= n:
        return
    d = blk_vec(blk_inv(s_in[j * cs + k]), b_in[j * cs + k])
    if frozen[j, i0] == 0:
        v[j, i0] = d.a
    if i0 + 1 < n and frozen[j, i0 + 1] == 0:
        v[j, i0 + 1] = d.b


@wp.kernel
def clock(t: wp.array(dtype=wp.float64), dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32),
          dt_kick: wp.array(dtype=wp.float64)):
    """Advance each running jet's time by its step (a finished jet has n = 0); the next kick is a plain dt again
    (``dt_kick`` 0, see ``symplectic_update``)."""
    j = wp.tid()
    if n_b[j] > 0:
        t[j] = t[j] + dt[j]
        dt_kick[j] = wp.float64(0.0)


@wp.kernel
def evaporate(
    dt: wp.array(dtype=wp.float64), n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams),
    x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), vol0: wp.array2d(dtype=wp.float64),
    vol: wp.array2d(dtype=wp.float64), G: wp.array2d(dtype=wp.float64), theta: wp.array2d(dtype=wp.float64),
):
    """Solvent evaporation of each segment over one step (explicit: its time scale is ≫ dt), then the
    concentration-dependent rheology: c_p = c_p0 V0/V, μ = μ₀ 10^{B (c_p^m − c_p0^m)} (Yarin 2001) or, with
    ``rheo`` 1, μ = μ₀ (c_p/c_p0)^vn (an entangled solution),
    θ = θ₀ c_p / c_p0, G = μ/θ. Stops at c_p = ``cp_solid`` (the fibre has solidified); with
    ``solid_G`` > 0 the solid segment is then elastic (G = solid_G, θ = SOLID_THETA): a dry fibre
    does not flow."""
    j, i = wp.tid()
    n = n_b[j]
    p = params[j]
    if i >= n or p.evap == 0:
        return
    vmin = vol0[j, i] * p.cp0 / p.cp_solid
    if vol[j, i] <= vmin:
        return
    vu = wp.vec3d()
    if i + 1 < n:
        vu = v[j, i + 1]
    l = wp.length(top(x, j, i, n, p.nozzle) - x[j, i])
    a = jet_radius(vol[j, i], l)
    speed = wp.length(wp.float64(0.5) * (v[j, i] + vu))
    vn = wp.max(vmin, vol[j, i] + dt[j] * sherwood_rate(a, speed, l, p))
    vol[j, i] = vn
    cp = polymer_fraction(p.cp0, vol0[j, i], vn)
    mu = wp.float64(0.0)
    if p.rheo == 1:
        mu = p.mu0 * wp.pow(cp / p.cp0, p.vn)
    else:
        mu = p.mu0 * wp.pow(wp.float64(10.0), p.vb * (wp.pow(cp, p.vm) - wp.pow(p.cp0, p.vm)))
    th = p.theta0 * cp / p.cp0
    theta[j, i] = th
    G[j, i] = mu / th
    if vn <= vmin and p.solid_G > wp.float64(0.0):
        theta[j, i] = SOLID_THETA
        G[j, i] = p.solid_G


@wp.kernel
def lump(
    n_b: wp.array(dtype=wp.int32), params: wp.array(dtype=JetParams), vol: wp.array2d(dtype=wp.float64),
    vol0: wp.array2d(dtype=wp.float64), frozen: wp.array2d(dtype=wp.int32), x: wp.array2d(dtype=wp.vec3d),
    m: wp.array2d(dtype=wp.float64), q: wp.array2d(dtype=wp.float64), soft: wp.array2d(dtype=wp.float64),
    q_noz: wp.array(dtype=wp.float64),
):
    """Bead masses (kg) and charges (C) from their two segments: m_i = ρ (V_i + V_{i−1})/2,
    q_i = ρ_q (V0_i + V0_{i−1})/2 (charge does not evaporate); landed beads are grounded (q = 0).
    ``soft``: the bead's jet radius (m, Coulomb softening); ``q_noz``: half the top segment's charge."""
    j, i = wp.tid()
    n = n_b[j]
    if i >= n:
        return
    p = params[j]
    half = wp.float64(0.5)
    sv = vol[j, i]
    sv0 = vol0[j, i]
    if i > 0:
        sv = sv + vol[j, i - 1]
        sv0 = sv0 + vol0[j, i - 1]
    m[j, i] = half * p.rho * sv
    q[j, i] = half * p.rho_q * sv0
    if frozen[j, i] == HELD:  # the closure ramps a held bead's charge in as its leading neighbour leaves
        q[j, i] = q[j, i] * held_charge_ramp(x, j, i, p)
    elif frozen[j, i] != 0:
        q[j, i] = wp.float64(0.0)
    soft[j, i] = jet_radius(vol[j, i], wp.length(top(x, j, i, n, p.nozzle) - x[j, i]))
    if i == n - 1:
        q_noz[j] = half * p.rho_q * vol0[j, i]
        if p.closure == 1:
            q_noz[j] = p.q_full


@wp.kernel
def hold_for_bending(x: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), n_b: wp.array(dtype=wp.int32),
                     params: wp.array(dtype=JetParams), frozen: wp.array2d(dtype=wp.int32),
                     dt: wp.array(dtype=wp.float64)):
    """The bending solve's geometric bound checked every step, not once a frame: a bending jet one of whose
    segments (bead i to i + 1, the newest to the nozzle) would turn or stretch by more than ``bend_travel``
    of its length l in the next step (h |v_{i+1} − v_i| > bend_travel · l, the nozzle and landed beads at
    rest) stops for the rest of the frame (``n_b`` = 0, as :func:`hold_for_insertion` does), and the host
    picks a shorter step from the new state (config.stable_dt). The frame's first step keeps the bound by
    construction; this catches a top that bunches within a frame (ps-jet: thrown back at 0.26–0.35 ms with
    frames of 8–256 steps, runs with one-step frames). One thread a bead; every writer writes 0."""
    j, i = wp.tid()
    n = n_b[j]
    p = params[j]
    if i >= n or p.bend == 0 or p.bend_travel <= wp.float64(0.0):
        return
    vi = bead_velocity(v, frozen, j, i, n)
    vu = bead_velocity(v, frozen, j, i + 1, n)
    l = wp.length(bead_position(x, j, i + 1, n, p.nozzle) - x[j, i])
    if dt[j] * wp.length(vu - vi) > p.bend_travel * l:
        n_b[j] = 0


@wp.kernel
def hold_for_stiffness(x: wp.array2d(dtype=wp.vec3d), vol: wp.array2d(dtype=wp.float64),
                       G: wp.array2d(dtype=wp.float64), q: wp.array2d(dtype=wp.float64),
                       m: wp.array2d(dtype=wp.float64), n_b: wp.array(dtype=wp.int32),
                       params: wp.array(dtype=JetParams), w2_lim: wp.array(dtype=wp.float64)):
    """The stiffness bound checked every step, not once a frame: a jet one of whose segments (bead i to i + 1,
    the newest to the nozzle) got stiffer than the frame's step allows, ω² > ``w2_lim`` (s⁻², set by the host from
    the frame's step: (STABILITY · dt_safety · slack / dt)²; 0: unchecked, a fixed step), stops for the rest of the
    frame (``n_b`` = 0, as :func:`hold_for_insertion` does) and the host picks the step again from the new state.
    ω² is config.stable_dt's, term for term: (4 k_el + 2 k_C + k_st) / m of the lighter end, with k_el = G π a²/l,
    k_C = 2 |q_i q_{i+1}| / (4π ε₀ l³) and the capillary mode. Why (2026-12-25): frames of up to 256 steps keep the
    step picked at their start while segments shorten and dry, and ps-jet's flight at dt_safety 0.5 came out
    4.6 % long against 0.125; re-picking the step every step removed it. One thread a bead; every writer writes 0."""
    j, i = wp.tid()
    n = n_b[j]
    if i >= n or w2_lim[j] <= wp.float64(0.0):
        return
    p = params[j]
    l = wp.length(top(x, j, i, n, p.nozzle) - x[j, i])
    if l <= wp.float64(0.0):  # (two beads landed on one spot: nothing there moves, as in stable_dt)
        return
    area = vol[j, i] / l
    q_up = q[j, i]
    m_seg = m[j, i]
    if i + 1 < n:
        q_up = q[j, i + 1]
        m_seg = wp.min(m_seg, m[j, i + 1])
    k_el = G[j, i] * area / l
    k_c = wp.float64(2.0) * wp.abs(q[j, i] * q_up) / (wp.float64(4.0) * PI * EPS0 * l * l * l)
    k_st = wp.float64(2.0) * p.alpha * area / (l * l)
    if p.capillary == 1:
        k_st = wp.float64(4.0) * p.alpha * wp.sqrt(PI * area) / l
    if (wp.float64(4.0) * k_el + wp.float64(2.0) * k_c + k_st) / m_seg > w2_lim[j]:
        n_b[j] = 0


@wp.kernel
def hold_for_insertion(x: wp.array2d(dtype=wp.vec3d), n_b: wp.array(dtype=wp.int32),
                       params: wp.array(dtype=JetParams), frozen: wp.array2d(dtype=wp.int32)):
    """Insertion checked every step, not once a frame: a jet whose newest bead is more than its
    insertion length (m) from the nozzle stops for the rest of the frame (``n_b`` = 0 on the device,
    so every kernel and its clock skip it); the host then inserts the bead and restores ``n_b``. The
    newest bead so overshoots the insertion point by at most one step's travel, whatever the frame's
    length (it used to run on for the whole frame, sized from the bead's speed at the frame's start:
    several insertion lengths for a bead that accelerates). With JETSPIN's closure the jet stops when
    its newest free bead passes 1.5 Δ (the host inserts a held bead at Δ) or, while a bead is held,
    when the held bead's leading neighbour passes 2 Δ (the host releases it)."""
    j = wp.tid()
    n = n_b[j]
    p = params[j]
    if n == 0 or p.insert_length <= wp.float64(0.0):
        return
    if p.closure == 1:
        if frozen[j, n - 1] == HELD:
            if n > 1 and wp.length(x[j, n - 2] - p.nozzle) >= wp.float64(2.0) * p.insert_length:
                n_b[j] = 0
        elif wp.length(x[j, n - 1] - p.nozzle) > wp.float64(1.5) * p.insert_length:
            n_b[j] = 0
    elif wp.length(x[j, n - 1] - p.nozzle) > p.insert_length:
        n_b[j] = 0
