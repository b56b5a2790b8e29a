"""Frozen SI configuration of a mat scene, and the automatic stable time step."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import BadInputError

# Largest eigenvalue of the graph Laplacian of a long chain joined to its 1st and 2nd neighbours:
# 2(1 − cos k) + 2(1 − cos 2k) is largest at cos k = −1/4, where it is 6.25. The stiffest chain mode
# has ω² = 6.25 κ_s and damping rate 6.25 κ_d (the damper acts on the same pairs).
CHAIN_EIGEN_MAX = 6.25


CONTACT_STEP_FRAC = 0.02  # largest travel of an arriving bead per automatic step, fraction of d_f
#: solver.integrator = "auto" takes the implicit step where the contact bound (grown by solver.dt_growth
#: where the springs bound the explicit step: MatConfig.from_scene) is more than this many explicit stable
#: steps (below it the explicit step is cheaper, or not worth the implicit bias: docs/performance.md)
AUTO_IMPLICIT_RATIO = 10.0
MAX_REST_STEPS = 2e7  # steps one fibre may need to come to rest before a scene is refused as infeasible


def stable_dt(ks: float, kd: float, safety: float = 0.5) -> float:
    """Largest stable symplectic-Euler step for the Kelvin–Voigt chain, times ``safety`` (s).

    For one mode x'' = −k x − c x' the semi-implicit Euler map has det = 1 − c h and
    trace = 2 − k h² − c h; it is stable iff c h < 2 and k h² + 2 c h < 4 (Jury). With
    k = 6.25 κ_s and c = 6.25 κ_d the bound is h* = (−c + sqrt(c² + 4k)) / k.
    """
    k = CHAIN_EIGEN_MAX * ks
    c = CHAIN_EIGEN_MAX * kd
    if k <= 0:
        h = 2.0 / c
    else:
        h = (-c + math.sqrt(c * c + 4.0 * k)) / k
    return safety * min(h, 2.0 / c if c > 0 else h)


@dataclass(frozen=True)
class MatConfig:
    """A mat scene in SI units. Lengths m, speeds m/s, κ_s s⁻², κ_d s⁻¹, basis weight kg/m²."""

    lx: float
    ly: float
    diameter: float
    density: float
    basis_weight: float
    velocity: float
    ks: float
    kd: float
    fiber_length: float
    n_segments: int
    field_accel: float
    friction: float
    dt: float
    dt_auto: bool
    contact_search: str
    rest_speed: float
    max_settle_time: float
    check_every: int
    seed: int
    shape: str
    integrator: str = "symplectic"  # or "implicit" (see ChainSolver)
    theta: float = 0.6  # the implicit θ-method's θ (solver.implicit_theta)
    curl: tuple = ()  # (R, r, a) m of the epitrochoid, curly fibres only
    fibers_in_flight: int = 1  # fibres falling at once (solver.fibers_in_flight)
    position_friction: bool = True  # friction also at the position level (solver.position_friction)
    implicit_solver: str = "auto"  # "sweep", "pcr" or auto (solver.implicit_solver)
    dt_levels: int = 0  # the step may grow to dt · 2**dt_levels while the beads in flight are slow
    spacer_diameter: float = 0.0
    spacer_density: float = 0.0
    spacer_basis_weight: float = 0.0
    #: polydisperse mats (:mod:`.diameters`): each fibre's diameter (m), κ_s (s⁻²) and segment count, in
    #: deposition order; empty for a monodisperse mat (then ``diameter``, ``ks``, ``n_segments`` are every fibre's)
    diameters: tuple = ()
    fiber_ks: tuple = ()
    fiber_segments: tuple = ()
    distribution: str = "monodisperse"  # or "lognormal", "table" (fibers.diameters.distribution)

    @property
    def polydisperse(self) -> bool:
        return bool(self.diameters)

    def fiber(self, i: int) -> "MatConfig":
        """The configuration of fibre ``i`` alone: its diameter, κ_s and segment count (self if monodisperse)."""
        if not self.diameters:
            return self
        return replace(self, diameter=self.diameters[i], ks=self.fiber_ks[i], n_segments=self.fiber_segments[i],
                       diameters=(), fiber_ks=(), fiber_segments=())

    @property
    def d_min(self) -> float:
        """m: the thinnest fibre (sets the contact step and the height map's cell)."""
        return min(self.diameters) if self.diameters else self.diameter

    @property
    def d_max(self) -> float:
        """m: the thickest fibre (sets the contact reach)."""
        return max(self.diameters) if self.diameters else self.diameter

    @property
    def ks_max(self) -> float:
        """s⁻²: the stiffest fibre's κ_s (sets the explicit step)."""
        return max(self.fiber_ks) if self.fiber_ks else self.ks

    @property
    def max_beads(self) -> int:
        """Beads of the fibre with the most."""
        return (max(self.fiber_segments) if self.fiber_segments else self.n_segments) + 1

    @property
    def spacing_max(self) -> float:
        """m: the longest bead spacing of any fibre."""
        return self.fiber_length / (min(self.fiber_segments) if self.fiber_segments else self.n_segments)

    @property
    def spacer_mass(self) -> float:
        """kg: one spacer sphere."""
        return self.spacer_density * math.pi / 6.0 * self.spacer_diameter ** 3

    @property
    def n_spacers(self) -> int:
        """Spacers needed for their basis weight (nearest whole number; 0 when none are asked)."""
        if self.spacer_basis_weight <= 0:
            return 0
        return max(1, round(self.spacer_basis_weight * self.area / self.spacer_mass))

    @property
    def rest_window(self) -> float:
        """s: how long a fibre must stay slower than ``rest_speed`` to count as at rest: twenty
        impact times d / v (the time the fibre needs to fall one diameter at the deposition speed)."""
        return 20.0 * self.diameter / self.velocity

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter

    @property
    def n_beads(self) -> int:
        return self.n_segments + 1

    @property
    def bead_spacing(self) -> float:
        return self.fiber_length / self.n_segments

    @property
    def contact_query_radius(self) -> float:
        """m: reach of a contact query from a mobile bead to the first bead of a frozen segment: its own
        segment, both radii, the frozen segment (5 % slack for stretched bonds); of the thickest fibre and
        the longest spacing in a polydisperse mat."""
        return 1.05 * (2.0 * self.spacing_max + self.d_max)

    @property
    def fiber_mass(self) -> float:
        """kg: a tube of the fibre's length (the solid volume used for basis weight and SVF)."""
        return self.density * math.pi * self.radius ** 2 * self.fiber_length

    @property
    def deposit_beads(self) -> int:
        """Beads the frozen deposit is sized for: every fibre's, 5 % spare, and one more fibre's."""
        total = sum(self.fiber_segments) + self.n_fibers if self.diameters else self.n_fibers * self.n_beads
        return int(total * 1.05) + self.max_beads

    @property
    def area(self) -> float:
        return self.lx * self.ly

    @property
    def n_fibers(self) -> int:
        """Fibres needed for the target basis weight (nearest whole number, at least one; a polydisperse
        mat's drawn fibres: :func:`.diameters.draw_fibers`)."""
        if self.diameters:
            return len(self.diameters)
        return max(1, round(self.basis_weight * self.area / self.fiber_mass))

    @classmethod
    def from_scene(cls, scene) -> "MatConfig":
        from .calibration import ps_spring_constant

        f, s = scene["fibers"], scene["solver"]
        lx, ly = (v * 1e-6 for v in scene["domain"]["size_um"])
        d = f["diameter_um"] * 1e-6
        curl = ()
        if f["shape"] == "curly":
            from .shapes import curve_length

            c = scene["fibers.curl"]
            curl = (c["R_um"] * 1e-6, c["r_um"] * 1e-6, c["a_um"] * 1e-6)
            full = curve_length(*curl)

            def length_of(dm):
                # a closed curve: one bead spacing short of the full period, so the ends do not meet
                return f["length_um"] * 1e-6 or full * (1.0 - (1.0 / max(3, round(full / dm)) if dm > 0 else 0.0))
        else:
            def length_of(dm):
                return f["length_um"] * 1e-6 or (min(lx, ly) - 2 * dm)
        from .diameters import distribution_of, draw_fibers

        poly = {}
        if distribution_of(scene) is not None:
            target = f["basis_weight_gsm"] * 1e-3 * lx * ly
            ds, length = draw_fibers(scene, target, f["density_kg_m3"], length_of, scene.source)
            poly = dict(diameters=tuple(float(x) for x in ds), distribution=scene["fibers.diameters"]["distribution"])
            d_max = float(ds.max())
        else:
            length, d_max = length_of(d), d
        if f["shape"] == "curly" and length > full * (1 + 1e-9):
            raise BadInputError(f"a curly fibre can be at most one period of its curl long "
                                f"({full * 1e6:.4g} µm)", file=scene.source, key="fibers.length_um")
        if f["shape"] == "straight" and length > min(lx, ly) - 2 * d_max + 1e-15:
            raise BadInputError(f"fibre length must be at most the shorter domain side minus two diameters "
                                f"({(min(lx, ly) - 2 * d_max) * 1e6:g} µm"
                                + (", of the thickest fibre drawn" if poly else "") + ") so a fibre cannot touch its "
                                "own periodic image", file=scene.source, key="fibers.length_um")
        if poly and min(lx, ly) < 8 * d_max:
            raise BadInputError(f"the domain must be at least 8 diameters of the thickest fibre drawn "
                                f"({8e6 * d_max:.3g} µm) wide; bound the distribution (fibers.diameters.max_um) or "
                                "use a larger domain", file=scene.source, key="domain.size_um")
        kd = f["damping_N_s_m_kg"]
        ks = f["spring_N_m_kg"]
        if poly:
            # each fibre its own κ_s (the calibration at its diameter) and its own beads (spacing ≈ its diameter,
            # the discretization the calibration was found at)
            table = ks if isinstance(ks, str) else None
            uniq = {x: (ps_spring_constant(x * 1e6, kd, source=scene.source, table=table, key_hint=(
                "fibers.diameters.min_um / max_um bound the drawn diameters")) if table else float(ks))
                for x in set(poly["diameters"])}
            poly["fiber_ks"] = tuple(uniq[x] for x in poly["diameters"])
            poly["fiber_segments"] = tuple(max(2, round(length / x)) for x in poly["diameters"])
            ks = uniq[min(uniq, key=lambda x: abs(x - d))]  # the summary's: of the fibre nearest the mean
        elif isinstance(ks, str):  # a bundled PS calibration table
            ks = ps_spring_constant(f["diameter_um"], kd, source=scene.source, table=ks)
        ks_max = max(poly["fiber_ks"]) if poly else ks  # the stiffest fibre bounds the explicit step
        d_min = min(poly["diameters"]) if poly else d  # the thinnest the contact step
        dt_auto = s["dt_s"] == 0.0
        v0 = f["velocity_m_s"]
        # short enough that an arriving bead moves at most CONTACT_STEP_FRAC d_f per step (thin, fast
        # fibres: the contact projection must not jump), and for the explicit scheme stable for the
        # springs; the implicit one is stable at any step (the contacts bound it)
        dt_contact = CONTACT_STEP_FRAC * d_min / v0
        integrator = s["integrator"]
        if integrator == "auto":
            # the explicit step where it is about as long as the contact bound; the implicit one where the
            # springs would force the explicit step far below it (stiff, calibrated fibres). Where the chain's
            # stiffest mode is underdamped (6.25 κ_s > (6.25 κ_d)²: the springs, not the dampers, bound the
            # explicit step) the implicit step also grows by dt_growth while the explicit one cannot pass its
            # stability bound: curly PCL at κ_s 5e18 is 9× under the contact bound, 72× with the growth, and
            # ran 49× faster implicit (docs/performance.md). Overdamped soft chains keep the explicit step:
            # there the implicit's bias is largest (crossing drape 0.058 d_f at κ_s 1e16, 0.017 at 1e18).
            # Both steps scale with dt_safety, so the choice does not depend on it.
            ratio = dt_contact * (s["dt_safety"] / 0.5) / stable_dt(ks_max, kd, s["dt_safety"])
            if dt_auto and CHAIN_EIGEN_MAX * ks_max > (CHAIN_EIGEN_MAX * kd) ** 2:
                ratio *= s["dt_growth"]
            integrator = "implicit" if ratio > AUTO_IMPLICIT_RATIO else "symplectic"
        # the explicit scheme's stability bound (none for the implicit one)
        dt_stable = math.inf if integrator == "implicit" else stable_dt(ks_max, kd, s["dt_safety"])
        if integrator == "implicit":
            dt = dt_contact * s["dt_safety"] / 0.5  # dt_safety scales it like the explicit step (0.5 = default)
        else:
            dt = min(dt_stable, dt_contact)
        dt = dt if dt_auto else s["dt_s"]
        # growth by powers of two up to solver.dt_growth, never past the explicit stability bound
        grow = min(s["dt_growth"], dt_stable / dt) if dt_auto else 1
        dt_levels = max(0, int(math.floor(math.log2(max(grow, 1.0)) + 1e-9)))
        n_seg = max(2, round(length / d))
        sp = scene["spacers"] if "spacers" in scene else None
        spacer = {}
        if sp is not None and sp["basis_weight_gsm"] > 0:
            if sp["diameter_um"] * 1e-6 >= 0.5 * min(lx, ly):
                raise BadInputError(f"spacers must be smaller than half the domain ({0.5e6 * min(lx, ly):g} µm)",
                                    file=scene.source, key="spacers.diameter_um")
            spacer = dict(spacer_diameter=sp["diameter_um"] * 1e-6, spacer_density=sp["density_kg_m3"],
                          spacer_basis_weight=sp["basis_weight_gsm"] * 1e-3)
        cfg = cls(
            lx=lx, ly=ly, diameter=d, density=f["density_kg_m3"], basis_weight=f["basis_weight_gsm"] * 1e-3,
            velocity=v0, ks=float(ks), kd=kd, fiber_length=length, n_segments=n_seg,
            field_accel=f["field_force_N_kg"], friction=f["friction"], dt=dt, dt_auto=dt_auto,
            contact_search=s["contact_search"], rest_speed=s["rest_speed_frac"] * v0,
            max_settle_time=s["max_settle_time_s"] or 200.0 * length / v0,
            check_every=s["check_every"], seed=scene.seed, shape=f["shape"], integrator=integrator,
            theta=s["implicit_theta"], curl=curl, fibers_in_flight=s["fibers_in_flight"],
            position_friction=s["position_friction"], dt_levels=dt_levels,
            implicit_solver=s["implicit_solver"],
            **spacer, **poly,
        )
        rest_steps = cfg.fiber(int(np.argmax(cfg.diameters))).rest_window / cfg.dt if poly else cfg.rest_window / cfg.dt
        if rest_steps > MAX_REST_STEPS:
            # explicit stepping at these constants cannot finish: say so now, not after days
            raise BadInputError(
                f"at κ_s = {cfg.ks_max:.3g} s⁻² and κ_d = {kd:.3g} s⁻¹ the stable step is {cfg.dt:.3g} s, so one "
                f"fibre needs at least {rest_steps:.3g} steps to come to rest (the rest window 20 d_f / v): "
                f"over the {MAX_REST_STEPS:.0e} this explicit engine accepts. The step is bounded by "
                f"{'the damping (6.25 κ_d dt < 2)' if 6.25 * kd * cfg.dt > 0.5 else 'the stiffness'}; "
                "lower fibers.damping_N_s_m_kg or spring_N_m_kg to values the explicit step can afford, or use "
                'solver.integrator = "implicit" (its step is set by the contacts, not the bonds)',
                file=scene.source, key="fibers.damping_N_s_m_kg")
        if spacer:
            reach = cfg.contact_query_radius + 0.5 * cfg.spacer_diameter  # the spacers' hash-grid query
            if reach >= 0.5 * min(lx, ly):
                raise BadInputError(
                    f"spacers of {sp['diameter_um']:g} µm with {f['diameter_um']:g} µm fibres need a domain of "
                    f"more than {2e6 * reach:.3g} µm (the contact reach, {1e6 * reach:.3g} µm, must stay under half "
                    "the domain)", file=scene.source, key="spacers.diameter_um")
            expected = cfg.spacer_basis_weight * cfg.area / cfg.spacer_mass
            if expected < 1.0:  # rounding to a whole sphere would miss the basis weight by > 50 %
                side = math.sqrt(cfg.spacer_mass / cfg.spacer_basis_weight) * 1e6
                raise BadInputError(
                    f"the domain holds only {expected:.2g} spacers of {sp['diameter_um']:g} µm at "
                    f"{sp['basis_weight_gsm']:g} g/m²; use a domain of at least {side:.0f} µm square "
                    "(better 2-3x that, for statistics)", file=scene.source, key="spacers.basis_weight_gsm")
        return cfg
