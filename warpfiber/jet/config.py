"""A jet scene validated into frozen SI configuration, and the stable time step of a jet state."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

EPS0 = 8.8541878128e-12

# a jet's line charge at the nozzle over the bound 2π ε₀ V₀/ln(2H/a₀) beyond which a scene is refused
# (jet.charge_check = "error"): at 4× the jet's own potential at its start is 4× the needle's, so its
# self-repulsion, not the applied field, decides the flight (docs/jet.md, "The charge a jet can carry")
CHARGE_RATIO_LIMIT = 4.0


def line_charge_bound(voltage: float, distance: float, radius: float) -> float:
    """C/m: the most charge per length a column of ``radius`` (m) leaving a needle at ``voltage`` (V)
    ``distance`` (m) above a grounded plane can carry: a conducting cylinder at the needle's potential,
    λ = 2π ε₀ V₀ / ln(2H/a). More, and its own potential exceeds the needle's (the charge would flow
    back); the bead model does not know this and lets the jet's self-repulsion run away."""
    return 2.0 * math.pi * EPS0 * voltage / math.log(2.0 * distance / radius)


def max_start_radius(charge_density: float, voltage: float, distance: float) -> float:
    """m: the largest start radius a at which a column of ``charge_density`` (C/m³) stays within
    :func:`line_charge_bound` (ρ_q π a² ln(2H/a) = 2π ε₀ V₀, solved by fixed-point iteration: the
    logarithm varies slowly)."""
    a = 1e-5
    for _ in range(60):
        a = math.sqrt(2.0 * EPS0 * voltage / (charge_density * math.log(2.0 * distance / a)))
    return a


def energy_speed(charge_density: float, voltage: float, density: float, feed_speed: float = 0.0,
                 gravity: float = 0.0, distance: float = 0.0, mass_ratio: float = 1.0) -> float:
    """m/s: the landing speed if all the work of the field (ρ_q V₀ per volume, the fluid falling through
    the whole potential drop) and of gravity became kinetic energy of what arrives,
    v² = r (v_feed² + 2 ρ_q V₀/ρ) + 2 g H, with ``mass_ratio`` r the mass that left the nozzle over the mass
    that arrives (c_p/c_p0 for fluid dried to the polymer fraction c_p: the solvent leaves, its charge stays,
    so each kilogram that arrives has had the field's work on r kilograms' charge; 1 without evaporation).
    An upper bound on a jet whose start is within :func:`line_charge_bound` (viscous work and the solvent's
    own kinetic energy only take energy away; the energy audit, warpfiber/jet/energy.py, books both); a
    leading bead can beat it only by its own column's repulsion."""
    v2 = mass_ratio * (feed_speed**2 + 2.0 * charge_density * voltage / density) + 2.0 * gravity * distance
    return np.sqrt(v2) if isinstance(v2, np.ndarray) else math.sqrt(v2)  # (an array of mass ratios: one each)


def charge_problem(voltage: float, distance: float, radius: float, charge_density: float,
                   density: float) -> tuple[float, str]:
    """(λ₀ over :func:`line_charge_bound`, a message with the numbers and what to change; "" if
    the ratio is ≤ 1) for a jet starting at ``radius`` (m) with ``charge_density`` (C/m³)."""
    if radius >= distance:
        return 0.0, ""  # a start that does not fit the gap is reported by the jet itself
    lam, bound = charge_density * math.pi * radius**2, line_charge_bound(voltage, distance, radius)
    ratio = lam / bound
    if ratio <= 1.0:
        return ratio, ""
    a_max = max_start_radius(charge_density, voltage, distance)
    return ratio, (
        f"the jet starts with λ₀ = ρ_q π a₀² = {lam:.3g} C/m of charge per length, {ratio:.3g}× the {bound:.3g} "
        f"C/m that a column of {radius * 1e6:g} µm at the needle's {voltage / 1e3:g} kV can carry (2π ε₀ V₀/"
        f"ln(2H/a₀)): its own potential, ~{ratio * voltage / 1e3:.3g} kV, not the field, would drive the flight "
        f"(the field's work alone lands it at √(2 ρ_q V₀/ρ) = {energy_speed(charge_density, voltage, density):.3g}"
        f" m/s). Lower jet.charge_density_C_L to ≤ {bound / (math.pi * radius**2) * 1e-3:.3g} C/L, or start the "
        f"jet thinner, where it leaves the Taylor cone (jet.nozzle_radius_um ≤ {a_max * 1e6:.3g} µm); a landing "
        f"speed v needs ρ_q ≥ ρ v²/(2 V₀), e.g. {charge_for_speed(20.0, voltage, density) * 1e-3:.3g} C/L for "
        "20 m/s")


def charge_for_speed(speed: float, voltage: float, density: float) -> float:
    """C/m³: the smallest charge density whose field work 2 ρ_q V₀/ρ gives a landing ``speed`` (m/s):
    the inverse of :func:`energy_speed` without feed and gravity."""
    return density * speed**2 / (2.0 * voltage)


def viscosity_ratio(rheology: str, B: float, m: float, n: float, cp, cp_from: float):
    """μ(c_p)/μ(c_p from) (1): "yarin" 10^{B (c_p^m − c_from^m)}, "entangled" (c_p/c_from)^n (the host's
    copy of kernels/jet.py evaporate's law, for viscosity_reference_wt and the tests)."""
    if rheology == "entangled":
        return (np.asarray(cp) / cp_from) ** n
    return 10.0 ** (B * (np.asarray(cp) ** m - cp_from ** m))


@dataclass(frozen=True)
class JetConfig:
    """One electrospinning jet in SI units (from a scene's ``[jet]`` and ``[solver]`` tables).

    Geometry: nozzle at (0, 0, ``distance``) m, collector z = 0, field ``voltage / distance`` V/m.
    Material: solution ``density`` (kg/m³), ``charge_density`` (C/m³), ``viscosity`` μ₀ (Pa·s),
    ``relaxation_time`` θ₀ (s) (both at ``cp0``), G₀ = μ₀/θ₀ (Pa), ``surface_tension`` α (N/m),
    initial polymer weight fraction ``cp0``, dry ``polymer_density`` (kg/m³), ``solid_modulus`` (Pa)
    of a dried segment. Feed: ``nozzle_radius`` a₀ (m), new fluid leaves at ``feed_speed`` =
    Q/(π a₀²) (m/s). Resolution: ``insert_length`` (m), ``max_segment`` (m; ∞ = no refinement). Start: a straight
    jet of ``initial_length`` (m; 0 = one insertion length) cut into insertion-length segments.
    """

    voltage: float
    distance: float
    flow_rate: float
    nozzle_radius: float
    cp0: float
    density: float
    charge_density: float
    viscosity: float
    relaxation_time: float
    surface_tension: float
    perturbation_frequency: float
    perturbation_amplitude: float
    gravity: float
    evaporation: bool
    vapor_diffusivity: float
    vapor_excess: float
    air_nu: float
    air_density: float  # 0 = no air drag
    viscosity_B: float
    viscosity_m: float
    solid_fraction: float
    insert_length: float
    max_segment: float
    coulomb_softening: float
    collect_time: float
    max_time: float
    max_beads: int
    snapshot_interval: float  # 0 = automatic
    integrator: str = "rk4"
    dt_fixed: float = 0.0  # 0 = automatic from the state's stiffness
    dt_safety: float = 0.5
    seed: int = 0
    insertion: bool = True  # False: no new beads at the nozzle (closed-form tests)
    initial_length: float = 0.0  # m, straight jet at t = 0; 0 = one insertion length
    needle_radius: float = 0.0  # m, tip radius of the hyperboloidal needle; 0 = the uniform field V₀/H
    feed: str = "drawn"  # "pump": Q flows into the top segment; "drawn": beads inserted with new fluid
    insertion_check: str = "step"  # "step": the newest bead is checked every step; "frame": once a frame (old results)
    polymer_density: float = 0.0  # kg/m³ of the dry polymer (dry fibre diameter); 0 = the solution density
    solid_modulus: float = 0.0  # Pa, elastic modulus of a segment dried to solid_fraction; 0 = it still flows
    perturbation_phase: float = 0.0  # rad, the nozzle perturbation's phase at t = 0
    top_closure: str = "free"  # "jetspin": held new bead, charge ramp, full-charge nozzle (JETSPIN); "free"
    coulomb_softening_form: str = "quadratic"  # R² + s²(a_i² + a_k²); "linear": (R + s max(a_i, a_k))², JETSPIN's
    rheology: str = "yarin"  # "yarin": μ/μ₀ = 10^{B (c_p^m − c_p0^m)}; "entangled": (c_p/c_p0)^viscosity_exponent
    viscosity_exponent: float = 3.75
    viscous_bending: bool = False  # the viscous bending moment 3 μ π a⁴ κ̇ / 4 (kernels/jet.py: bending_solve)
    slender_coulomb: bool = False  # the local slender-body field the bead sum misses (kernels/jet.py: slender_field)
    capillary: str = "reneker"  # "reneker": α π ā² k ĉ a bead; "surface-energy": a tension α π a in each segment
    probe_height: float = 0.0  # m above the collector: the plane where beads' crossings are recorded; 0 = none
    stream_start: str = "landing"  # where the stream window starts: the first landing, or "steady": one flight later

    def stream_t0(self, first_landing_t: float) -> float:
        """s: the start of the stream window (collect_time long) for a leading bead landed at ``first_landing_t``
        (s after t = 0): that landing, or with ``stream_start = "steady"`` one flight time later, when the fluid
        that left the nozzle after the first landing arrives (the column hanging at t = 0 and the start-up are
        then behind it; docs/jet.md, "The steady stream")."""
        return 2.0 * first_landing_t if self.stream_start == "steady" else first_landing_t

    def stream_end(self, first_landing_t: float) -> float:
        """s: where the stream window ends and the jet stops (:meth:`stream_t0` + collect_time)."""
        return self.stream_t0(first_landing_t) + self.collect_time

    def viscosity_ratio(self, cp, cp_from=None):
        """μ(c_p)/μ(c_p from) (1) by the scene's rheology law (``cp_from`` defaults to c_p0)."""
        return viscosity_ratio(self.rheology, self.viscosity_B, self.viscosity_m, self.viscosity_exponent, cp,
                               self.cp0 if cp_from is None else cp_from)

    @property
    def field(self) -> float:
        return self.voltage / self.distance

    @property
    def modulus(self) -> float:
        return self.viscosity / self.relaxation_time

    @property
    def feed_speed(self) -> float:
        return self.flow_rate / (math.pi * self.nozzle_radius**2)

    @property
    def end_number(self) -> float:
        """Π_end = ρ_q² a₀² / (4 ε₀ G₀): the repulsion λ²/(4π ε₀) that a column of the nozzle's radius
        exerts on its own free end (λ = ρ_q π a₀²) over its elastic strength π a₀² G₀. Above ~0.22 an
        end outruns what a Maxwell thread can hold and the answer depends on the bead spacing
        (docs/jet.md)."""
        return self.charge_density**2 * self.nozzle_radius**2 / (4.0 * EPS0 * self.modulus)

    @property
    def line_charge(self) -> float:
        """C/m: λ₀ = ρ_q π a₀², the charge per length of the column leaving the nozzle."""
        return self.charge_density * math.pi * self.nozzle_radius**2

    @property
    def line_charge_bound(self) -> float:
        """C/m: :func:`line_charge_bound` at this scene's voltage, distance and start radius."""
        return line_charge_bound(self.voltage, self.distance, self.nozzle_radius)

    @property
    def charge_ratio(self) -> float:
        """λ₀ over its bound: above 1 the start carries more charge than the needle's potential can hold."""
        return self.line_charge / self.line_charge_bound

    @property
    def energy_speed(self) -> float:
        """m/s: :func:`energy_speed` of this scene (the field's, and with jet.gravity gravity's, work)."""
        return energy_speed(self.charge_density, self.voltage, self.density, self.feed_speed, self.gravity,
                            self.distance)

    @property
    def energy_speed_dry(self) -> float:
        """m/s: :func:`energy_speed` of fluid dried to ``solid_fraction`` (evaporation's limit; without
        evaporation the wet bound): the bound on any bead's speed."""
        r = self.solid_fraction / self.cp0 if self.evaporation else 1.0
        return energy_speed(self.charge_density, self.voltage, self.density, self.feed_speed, self.gravity,
                            self.distance, r)

    @property
    def field_number(self) -> float:
        """Π_field = ρ_q E H / G₀: the field's pull on a gap-long column over its elastic strength;
        below ~1 the jet only creeps out of the nozzle."""
        return self.charge_density * self.field * self.distance / self.modulus

    @property
    def dry_density(self) -> float:
        """kg/m³ of the dried polymer: ``polymer_density``, or the solution's density where that is 0."""
        return self.polymer_density or self.density

    def dry_radius(self, a, cp):
        """m: radius of a landed fibre of wet radius ``a`` (m) and polymer weight fraction ``cp`` once its
        solvent has left (polymer volume c_p ρ V/ρ_p at the same length)."""
        rho_p = self.dry_density
        return np.asarray(a) * np.sqrt(np.asarray(cp) * self.density / rho_p)

    def with_(self, **kw) -> "JetConfig":
        return replace(self, **kw)

    @classmethod
    def from_scene(cls, scene) -> "JetConfig":
        j, s = scene["jet"], scene["solver"]
        h = j["distance_cm"] * 1e-2
        ins = j["insert_length_um"] * 1e-6 or 5e-4 * h
        seg = j["max_segment_um"]
        max_seg = math.inf if seg < 0 else (seg * 1e-6 or 0.02 * h)
        mu, theta = j["viscosity_Pa_s"], j["relaxation_time_ms"] * 1e-3
        c_ref = j["viscosity_reference_wt"]
        if c_ref > 0:  # the rheology at concentration_wt from the values at c_ref (the evaporation law)
            c0 = j["concentration_wt"]
            mu *= viscosity_ratio(j["rheology"], j["viscosity_B"], j["viscosity_m"], j["viscosity_exponent"], c0, c_ref)
            theta *= c0 / c_ref
        return cls(
            voltage=j["voltage_kV"] * 1e3, distance=h, flow_rate=j["flow_rate_mL_h"] * 1e-6 / 3600.0,
            nozzle_radius=j["nozzle_radius_um"] * 1e-6, cp0=j["concentration_wt"], density=j["density_kg_m3"],
            charge_density=j["charge_density_C_L"] * 1e3, viscosity=mu,
            relaxation_time=theta, surface_tension=j["surface_tension_N_m"],
            perturbation_frequency=j["perturbation_frequency_Hz"], perturbation_amplitude=j["perturbation_amplitude_um"] * 1e-6,
            perturbation_phase=math.radians(j["perturbation_phase_deg"]),
            gravity=9.81 if j["gravity"] else 0.0, evaporation=j["evaporation"],
            vapor_diffusivity=j["vapor_diffusivity_m2_s"], vapor_excess=j["vapor_excess"],
            air_nu=j["air_kinematic_viscosity_m2_s"], air_density=j["air_density_kg_m3"] if j["air_drag"] else 0.0,
            viscosity_B=j["viscosity_B"], viscosity_m=j["viscosity_m"],
            solid_fraction=max(j["solid_fraction"], j["concentration_wt"]), insert_length=ins, max_segment=max_seg,
            coulomb_softening=j["coulomb_softening"],
            coulomb_softening_form=j["coulomb_softening_form"], collect_time=j["collect_ms"] * 1e-3,
            max_time=j["max_time_ms"] * 1e-3, max_beads=j["max_beads"], snapshot_interval=j["snapshot_ms"] * 1e-3,
            initial_length=j["initial_length_um"] * 1e-6, feed=j["feed"], insertion_check=j["insertion_check"],
            needle_radius=j["needle_radius_um"] * 1e-6, polymer_density=j["polymer_density_kg_m3"],
            solid_modulus=j["solid_modulus_Pa"], top_closure=j["top_closure"], rheology=j["rheology"],
            viscosity_exponent=j["viscosity_exponent"], viscous_bending=j["viscous_bending"],
            slender_coulomb=j["slender_coulomb"], capillary=j["capillary"], probe_height=j["probe_height_mm"] * 1e-3,
            stream_start=j["stream_start"],
            integrator=s["integrator"], dt_fixed=s["dt_s"], dt_safety=s["dt_safety"], seed=scene.seed,
        )


# explicit stability limits of ω·dt for an undamped oscillator: symplectic Euler 2, RK4 2√2
STABILITY = {"symplectic": 2.0, "rk4": 2.0 * math.sqrt(2.0)}
#: With jet.viscous_bending the step is also at most BENDING_GEOMETRY · l / |Δv| of every segment at the default
#: dt_safety 0.5 (it scales with dt_safety like every bound). The bending solve takes its joints' geometry from
#: the step's start, so no segment may turn or stretch by more than a fifth of itself in one step. Set here from
#: each frame's start state and checked on the device after every step (kernels/jet.py hold_for_bending).
#: Measured (ps-cone-jet, 100 µm insertion): without it the top's bunched segments (6-20 µm, ends 10-20 m/s apart,
#: i.e. their own length in one step) are thrown back at 0.15 ms at dt_safety 0.5 and 0.25, and run at 0.2 and
#: below (docs/jet.md, "Why viscous bending threw the top back").
BENDING_GEOMETRY = 0.2
#: With jet.top_closure = "jetspin" the two newest beads travel at most CLOSURE_TRAVEL · Δ a step (before dt_safety:
#: Δ/20 at the bundled 0.5). The closure's events lie within half an insertion length of travel (a bead placed when
#: the newest passes 1.5 Δ, its charge ramped in up to 2 Δ, released there), and the step picked from the stiffness
#: alone let the newest bead cross them in a few steps: jetspin-pvp's first arrival moved 2.1 % from dt_safety 0.5
#: to 0.125 (10.08 / 10.22 / 10.30 ms); with the bound 10.34 / 10.37 / 10.39 ms (0.44 %), against JETSPIN's 10.33
#: (docs/jet.md, "JETSPIN run here"; 0.2 and 0.4 were cheaper but less steady there).
CLOSURE_TRAVEL = 0.1


def bending_travel(cfg: JetConfig) -> float:
    """The largest h |Δv| / l a segment of a bending jet may take in one step (the device's check of the bound
    above, kernels/jet.py hold_for_bending): 2 BENDING_GEOMETRY · dt_safety, or 0 (unchecked) without bending or
    with a fixed step (there is no shorter one to take)."""
    if not cfg.viscous_bending or cfg.dt_fixed > 0:
        return 0.0
    return 2.0 * BENDING_GEOMETRY * cfg.dt_safety


def segment_lengths(x: np.ndarray, nozzle: np.ndarray) -> np.ndarray:
    """(n,) m: length of each segment of a jet with beads ``x`` ((n, 3) m, leading bead first); the
    last segment ends at the nozzle."""
    return np.linalg.norm(np.vstack([x[1:], nozzle[None, :]]) - x, axis=1)


def capillary_stiffness(alpha, area, l, tension):
    """N/m: the stiffest capillary mode of a segment of cross-section ``area`` (m²) and length ``l`` (m) at surface
    tension ``alpha`` (N/m): Reneker's curvature force restores a kink with 2 α π a² / l²; the surface energy's
    tension T = α π a (``tension`` true, per segment or per row) makes a string, whose highest transverse mode has
    4 T / l (its axial stiffness dT/dl = −T/(2 l) restores nothing)."""
    reneker = 2.0 * alpha * area / l**2
    if not np.any(tension):  # (every frame, every jet: no square roots for the default form)
        return reneker
    return np.where(tension, 4.0 * alpha * np.sqrt(math.pi * area) / l, reneker)


def stable_dt(cfg: JetConfig, x: np.ndarray, vol: np.ndarray, G: np.ndarray, theta: np.ndarray,
              q: np.ndarray, m: np.ndarray, nozzle: np.ndarray, v: np.ndarray | None = None) -> float:
    """Largest stable step (s) for one jet's current state, times ``dt_safety``.

    ``x`` (n, 3) m bead positions, ``vol``/``G``/``theta`` (n,) per segment, ``q``/``m`` (n,) per
    bead. The stiffest mode of each segment of length l between beads of mass m sets ω:
    elastic ω² = 4 k/m with k = G π a²/l (a chain's highest mode); the Coulomb repulsion of the
    two neighbours, k_C = 2 q_i q_j /(4π ε₀ l³); the capillary restoring force of a kink,
    k_st = 2 α π a² / l² (:func:`capillary_stiffness`; with ``capillary = "surface-energy"`` a string's 4 α π a / l).
    RK4 also needs dt/θ < 2.78 for the stress (symplectic integrates it exactly). A frame keeps the step picked at its
    start, so this ω² is also checked on the device after every step (kernels/jet.py hold_for_stiffness): a segment
    that got stiffer than the frame's step allows ends the frame, and the step is picked again.
    The viscous bending is taken implicitly (kernels/jet.py: bending_assemble, bending_solve), so its rate bounds
    nothing; but that solve holds its joints' geometry at the step's start, so with ``cfg.viscous_bending`` and
    ``v`` ((n, 3) m/s) the step is also at most 2 :data:`BENDING_GEOMETRY` l/|Δv| of every segment (Δv: the
    velocity difference of its ends, the nozzle at rest), times ``dt_safety``. With JETSPIN's closure and ``v``, the
    two newest beads travel at most :data:`CLOSURE_TRAVEL` Δ a step (:func:`_closure_bound`), times ``dt_safety``.
    """
    l = segment_lengths(x, nozzle)
    m_seg = np.minimum(m, np.append(m[1:], m[-1]))  # lighter end of each segment
    q_up = np.append(q[1:], q[-1])
    with np.errstate(divide="ignore", invalid="ignore"):  # (zero-length segments are masked next)
        area = vol / l
        k_el = G * area / l
        k_c = 2.0 * np.abs(q * q_up) / (4 * math.pi * EPS0 * l**3)
        k_st = capillary_stiffness(cfg.surface_tension, area, l, cfg.capillary == "surface-energy")
        w2 = (4.0 * k_el + 2.0 * k_c + k_st) / m_seg
    w2[l == 0] = 0.0  # two beads landed on one spot (a straight jet coiling in place): nothing there moves
    lim = STABILITY[cfg.integrator]
    dt = lim / math.sqrt(float(w2.max()))
    if cfg.integrator == "rk4":
        dt = min(dt, 2.78 * float(theta.min()))
    if cfg.viscous_bending and v is not None:
        dt = min(dt, _bending_bound(l, v))
    if cfg.top_closure == "jetspin" and v is not None:
        dt = min(dt, _closure_bound(v, cfg.insert_length))
    return cfg.dt_safety * dt


def _bending_bound(l: np.ndarray, v: np.ndarray) -> float:
    """s, before dt_safety: 2 BENDING_GEOMETRY · min l/|Δv| over one jet's segments (``l`` (n,) m, ``v`` (n, 3)
    m/s, the newest bead's segment ending at the nozzle, at rest)."""
    dv = np.linalg.norm(np.vstack([v[1:], np.zeros((1, 3))]) - v, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = l / dv
    r[l == 0] = np.inf  # (two beads landed on one spot: no segment to bend)
    return 2.0 * BENDING_GEOMETRY * float(r.min())


def _closure_bound(v: np.ndarray, insert_length: float) -> float:
    """s, before dt_safety: CLOSURE_TRAVEL · Δ over the faster of one jet's two newest beads (``v`` (n, 3) m/s; a
    held bead is at rest, so the bead its events wait on counts), ``insert_length`` Δ (m); inf at rest."""
    speed = float(np.linalg.norm(v[-2:], axis=1).max())
    return CLOSURE_TRAVEL * insert_length / speed if speed > 0 else math.inf


def segment_lengths_batch(x: np.ndarray, nozzle: np.ndarray, n: np.ndarray, w: int | None = None) -> np.ndarray:
    """(J, w) m: :func:`segment_lengths` of every row of ``x`` ((J, ≥ w, 3) m; w defaults to max n ≥ 1), the
    newest bead's segment (index n − 1) ending at the row's ``nozzle`` ((J, 3) m); entries at index ≥ n are
    meaningless. The same subtraction and norm as the one-jet function, so equal to it bit for bit there."""
    w = int(n.max()) if w is None else w
    x = x[:, :w]
    d = np.empty_like(x)
    d[:, :-1] = x[:, 1:] - x[:, :-1]
    d[:, -1] = 0.0  # (the last column is a segment only in the longest rows, set next)
    rows, top = np.arange(len(n)), n - 1
    d[rows, top] = nozzle - x[rows, top]
    return np.linalg.norm(d, axis=2)


def stable_dt_batch(cfgs: list[JetConfig], x: np.ndarray, vol: np.ndarray, G: np.ndarray, theta: np.ndarray,
                    q: np.ndarray, m: np.ndarray, nozzle: np.ndarray, n: np.ndarray,
                    v: np.ndarray | None = None) -> np.ndarray:
    """(J,) s: :func:`stable_dt` of every jet of a batch in one pass (the host's per-frame cost of a large
    batch on a GPU), equal to it jet by jet bit for bit: the same elementwise operations in the same order.

    ``cfgs`` one per row; ``x`` (J, C, 3) m; ``vol``, ``G``, ``theta``, ``q``, ``m`` (J, C); ``nozzle`` (J, 3)
    m; ``n`` (J,) beads of each jet, ≥ 1 (the first n of each row are used); ``v`` (J, C, 3) m/s, read for the
    jets with viscous bending (their geometric bound)."""
    w = int(n.max())
    rows, top = np.arange(len(n)), n - 1
    valid = np.arange(w)[None, :] < n[:, None]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # entries past n are masked at the end
        l = segment_lengths_batch(x, nozzle, n)
        area = vol[:, :w] / l
        m_c, q_c = m[:, :w], q[:, :w]
        m_seg = m_c.copy()  # the lighter end of each segment; the newest bead's segment: its own mass
        np.minimum(m_c[:, :-1], m_c[:, 1:], out=m_seg[:, :-1])
        m_seg[rows, top] = m_c[rows, top]
        q_up = np.empty_like(q_c)
        q_up[:, :-1] = q_c[:, 1:]
        q_up[rows, top] = q_c[rows, top]
        st = np.array([cf.surface_tension for cf in cfgs])[:, None]
        tension = np.array([cf.capillary == "surface-energy" for cf in cfgs])[:, None]
        k_el = G[:, :w] * area / l
        k_c = 2.0 * np.abs(q_c * q_up) / (4 * math.pi * EPS0 * l**3)
        k_st = capillary_stiffness(st, area, l, tension)
        w2 = (4.0 * k_el + 2.0 * k_c + k_st) / m_seg
    w2[l == 0] = 0.0  # (stable_dt's: two beads landed on one spot)
    w2[~valid] = -np.inf
    lim = np.array([STABILITY[cf.integrator] for cf in cfgs])
    dt = lim / np.sqrt(w2.max(axis=1))
    for j, cf in enumerate(cfgs):
        if cf.integrator == "rk4":
            dt[j] = min(dt[j], 2.78 * float(theta[j, : n[j]].min()))
        if cf.viscous_bending and v is not None:  # (stable_dt's bounds, on this row)
            dt[j] = min(dt[j], _bending_bound(l[j, : n[j]], v[j, : n[j]]))
        if cf.top_closure == "jetspin" and v is not None:
            dt[j] = min(dt[j], _closure_bound(v[j, : n[j]], cf.insert_length))
    return np.array([cf.dt_safety for cf in cfgs]) * dt
