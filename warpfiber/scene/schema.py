"""The scene schema: every key, its type, unit, default and allowed range, per scene kind.

Units are in the key names (``_um``, ``_m_s``, ``_gsm`` = g/m², ``_kV``, ``_cm``, ``_kg_m3``,
``_N_kg``, ``_s``); the builders convert to SI. A scene holds only the tables its kind needs:
``KIND_TABLES`` lists them, ``OPTIONAL_TABLES`` those that may be left out entirely.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

REQUIRED = object()


@dataclass(frozen=True)
class Key:
    """One scene key.

    ``type`` is one of ``float``, ``int``, ``bool``, ``str``, ``"vec2"`` (two positive floats),
    ``"list"`` (1 to 1000 numbers within ``lo``/``hi``; an empty list where the default is empty).
    ``lo``/``hi`` bound numbers (``lo_open``/``hi_open`` make the bound exclusive); ``choices``
    restricts strings (and, with ``float``, allows those strings beside numbers).
    """

    type: Any
    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = field(default_factory=tuple)

    def allowed(self) -> str:
        """Human-readable description of the allowed values."""
        if self.type is str:
            return "one of " + ", ".join(f'"{c}"' for c in self.choices) if self.choices else "a string"
        if self.type is bool:
            return "true or false"
        if self.type == "vec2":
            return f"a list of two numbers > 0 and <= {self.hi:g}, e.g. [200, 200]"
        if self.type == "list":
            return (f"a list of 1 to {LIST_MAX} numbers {'>' if self.lo_open else '>='} {self.lo:g} and <= {self.hi:g}"
                    + (", or [] (the default)" if self.default == [] else "") + ", e.g. [2.0, 4.0]")
        parts = []
        num = (lambda v: str(int(v))) if self.type is int else (lambda v: f"{v:g}")
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {num(self.lo)}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {num(self.hi)}")
        kind = "an integer" if self.type is int else "a number"
        txt = kind + (" " + " and ".join(parts) if parts else "")
        if self.choices:
            txt += " or one of " + ", ".join(f'"{c}"' for c in self.choices)
        return txt


#: most numbers a "list" key holds
LIST_MAX = 1000


def _pos(default, doc, hi=None, **kw):
    return Key(float, default, doc, lo=0.0, lo_open=True, hi=hi, **kw)


SCENE = {
    "kind": Key(str, REQUIRED, "what to simulate", choices=("mat", "dust", "jet", "process")),
    "seed": Key(int, 0, "random seed; the same scene, seed and device give the same result", lo=0, hi=2**31 - 1),
    "name": Key(str, "", "short name (defaults to the file's stem)"),
    "description": Key(str, "", "free text"),
}

DOMAIN = {
    "size_um": Key("vec2", [200.0, 200.0], "in-plane size [Lx, Ly] of the periodic domain, µm", lo=0.0, lo_open=True,
                   hi=1e5),
}

FIBERS = {
    "diameter_um": _pos(3.0, "fibre diameter d_f, µm (also the bead diameter and spacing); with [fibers.diameters] "
                        "the mean of the fibres' diameters (a table's is its length-weighted mean); also written "
                        "inline as a distribution: {mean = 3, sd = 0.5} or {values = [2, 4], weights = [1, 1]}",
                        hi=1000.0),
    "density_kg_m3": _pos(1050.0, "fibre material density, kg/m³ (PS 1050, PCL 1145)", hi=25000.0),
    "basis_weight_gsm": _pos(4.0, "target basis weight of the fibres, g/m²", hi=1000.0),
    "velocity_m_s": _pos(20.0, "deposition velocity (downward) of an incoming fibre, m/s", hi=500.0),
    "shape": Key(str, "straight", "fibre centreline shape", choices=("straight", "curly")),
    "spring_N_m_kg": Key(
        float, "calibrated",
        "normalized spring constant κ_s, N/(m·kg) = s⁻²; \"calibrated\" takes the PS calibration "
        "κ_s(d_f, κ_d) bundled with the package, found on the dissertation's 1 mm² domains (Fig. 2.11), "
        "for 2-6 µm at κ_d = 1e8 (\"calibrated-1mm\" is the same table); \"calibrated-33df\" the earlier "
        "table found on 33 d_f domains, a finite-size artefact kept to reproduce older results "
        "(docs/calibration.md)",
        lo=0.0, lo_open=True, hi=1e24, choices=("calibrated", "calibrated-1mm", "calibrated-33df"),
    ),
    "damping_N_s_m_kg": _pos(1e8, "normalized damping constant κ_d, N·s/(m·kg) = s⁻¹", hi=1e14),
    "length_um": Key(float, 0.0, "fibre length, µm; 0 = the shorter domain side", lo=0.0, hi=1e5),
    "field_force_N_kg": Key(float, 1.1e5, "constant downward body force per mass on incoming fibres: "
                            "the collector field's pull q E / m, N/kg (default: 1 C/kg, i.e. Yarin's 1 C/L "
                            "at ~1000 kg/m³, times E = 11 kV / 10 cm); without it a fibre that rebounds "
                            "off a crossing never settles", lo=0.0, hi=1e12),
    "friction": Key(float, 0.5, "Coulomb friction coefficient at fibre contacts (tangential velocity "
                    "removed up to this times the normal velocity removed)", lo=0.0, hi=100.0),
}

CURL = {
    "R_um": _pos(60.0, "epitrochoid fixed-circle radius R, µm", hi=1e4),
    "r_um": _pos(10.0, "epitrochoid rolling-circle radius r, µm", hi=1e4),
    "a_um": Key(float, 16.0, "epitrochoid pen distance a from the rolling circle's centre, µm", lo=0.0, hi=1e4),
}

DIAMETERS = {
    "distribution": Key(str, "lognormal", "how each fibre draws its diameter: \"lognormal\" of mean fibers.diameter_um and "
                        "standard deviation sd_um (per fibre, i.e. by length: every fibre is equally long), "
                        "\"table\" from values_um with weights, \"monodisperse\" all fibers.diameter_um",
                        choices=("lognormal", "table", "monodisperse")),
    "sd_um": Key(float, 0.0, "lognormal: standard deviation of the fibre diameter, µm", lo=0.0, hi=1000.0),
    "values_um": Key("list", [], "table: the fibre diameters, µm", lo=0.0, lo_open=True, hi=1000.0),
    "weights": Key("list", [], "table: the weight of each diameter in values_um; [] = equal", lo=0.0, hi=1e12),
    "weights_by": Key(str, "length", "table: the weights are fractions of fibre \"length\" (= of fibres, all "
                      "equally long) or of fibre \"mass\"", choices=("length", "mass")),
    "min_um": Key(float, 0.0, "smallest diameter drawn, µm (a draw below is drawn again); 0 = no bound", lo=0.0,
                  hi=1000.0),
    "max_um": Key(float, 0.0, "largest diameter drawn, µm (a draw above is drawn again); 0 = no bound", lo=0.0,
                  hi=1000.0),
}

SPACERS = {
    "diameter_um": _pos(20.0, "spacer sphere diameter, µm", hi=5000.0),
    "density_kg_m3": _pos(1050.0, "spacer density, kg/m³", hi=25000.0),
    "basis_weight_gsm": Key(float, 0.0, "spacer basis weight, g/m²; 0 = no spacers", lo=0.0, hi=1000.0),
}

DUST = {
    "shape": Key(str, "sphere", "body shape", choices=("sphere", "spherocylinder", "brick", "dandelion")),
    "aspect_ratio": Key(float, 2.0, "aspect ratio (spheres per leg / length in sphere diameters)", lo=1.0, hi=20.0),
    "legs": Key(int, 3, "dandelion legs (mutually perpendicular lines through a centre sphere)", lo=2, hi=3),
    "mass_diameter_um": _pos(6.0, "diameter of the equal spheres a body is built of, µm", hi=1000.0),
    "density_kg_m3": _pos(2000.0, "particle density, kg/m³", hi=25000.0),
    "basis_weight_gsm": _pos(40.0, "target basis weight of the cake, g/m²", hi=10000.0),
    "velocity_m_s": _pos(10.0, "deposition velocity, m/s", hi=500.0),
    "body_force_N_kg": Key(float, 0.04, "body force per unit mass, N/kg", lo=0.0, hi=1e12),
    "mode": Key(str, "ballistic", "ballistic: exact first contact, no time stepping; dynamic: every sphere "
                "time-stepped (RK4) with bonds and the non-penetration correction (the dissertation's reference)",
                choices=("dynamic", "ballistic")),
    "spring_N_m_kg": Key(float, 1e14, "dynamic mode: κ_s of the bonds between a body's spheres, N/(m·kg) = s⁻² "
                         "(a body falls rigidly, so its bonds carry no load; the dissertation's 3e20 is stable "
                         "only at dt ≲ 1e-13 s)", lo=0.0, hi=1e24),
    "damping_N_s_m_kg": Key(float, 1e6, "dynamic mode: κ_d of the bonds, N·s/(m·kg) = s⁻¹ (the dissertation's "
                            "3e12 needs dt ≲ 5e-14 s in RK4)", lo=0.0, hi=1e16),
}

JET = {
    "voltage_kV": _pos(11.0, "needle-to-collector voltage, kV", hi=200.0),
    "distance_cm": _pos(10.0, "needle-to-collector distance, cm", hi=200.0),
    "flow_rate_mL_h": _pos(0.5, "flow rate, mL/h", hi=1000.0),
    "nozzle_radius_um": _pos(30.0, "radius at which the bead chain starts, µm: where the jet leaves the Taylor cone "
                             "(the needle's radius is needle_radius_um); with the charge it must stay within the "
                             "bound 2π ε₀ V₀/ln(2H/a₀) on the charge per length (charge_check)", hi=1e4),
    "concentration_wt": Key(float, 0.2, "initial polymer weight fraction", lo=0.0, lo_open=True, hi=1.0),
    "density_kg_m3": _pos(1000.0, "solution density, kg/m³", hi=25000.0),
    "charge_density_C_L": _pos(0.0193, "charge per volume, C/L (the default is the charge whose field work gives "
                               "a 20 m/s landing at 11 kV, ρ v²/(2 V₀) for ρ = 1060 kg/m³; Yarin's 1 C/L is ~800× the "
                               "bound from a 150 µm start)", hi=1e3),
    "charge_check": Key(str, "error", "the start's charge per length λ₀ = ρ_q π a₀² against the most a column at "
                        "the needle's potential can carry, 2π ε₀ V₀/ln(2H/a₀): \"error\" refuses a scene beyond 4× "
                        "(its self-repulsion, not the field, would decide the flight; docs/jet.md), \"warn\" runs it "
                        "with a warning", choices=("error", "warn")),
    "viscosity_Pa_s": _pos(1e3, "zero-shear viscosity μ, Pa·s", hi=1e12),
    "relaxation_time_ms": _pos(10.0, "relaxation time θ, ms", hi=1e6),
    "surface_tension_N_m": _pos(0.07, "surface tension α, N/m", hi=10.0),
    "perturbation_frequency_Hz": _pos(1e4, "nozzle perturbation frequency, Hz", hi=1e12),
    "perturbation_amplitude_um": Key(float, 10.0, "nozzle perturbation amplitude, µm", lo=0.0, hi=1e5),
    "perturbation_phase_deg": Key(float, 0.0, "phase of the circular nozzle perturbation at t = 0, degrees: members "
                                  "of an ensemble of a chaotic whipping jet differ in it (tools/jet_ensemble.py)",
                                  lo=-360.0, hi=360.0),
    "gravity": Key(bool, False, "include gravity (the nozzle is above the collector)"),
    "evaporation": Key(bool, True, "include solvent evaporation (Yarin 2001) and the rheology it changes"),
    "vapor_diffusivity_m2_s": _pos(1e-5, "diffusivity D_a of the solvent vapour in air, m²/s", hi=1.0),
    "vapor_excess": Key(float, 3e-4, "Δc: saturation minus far-field vapour density over the liquid solvent "
                        "density (toluene/acetone 7:3 at 20 °C ≈ 3e-4)", lo=0.0, hi=1.0),
    "air_kinematic_viscosity_m2_s": _pos(1.5e-5, "kinematic viscosity of air ν_air, m²/s", hi=1.0),
    "air_drag": Key(bool, False, "include axial air friction (Ziabicki's correlation)"),
    "air_density_kg_m3": _pos(1.2, "air density (air drag), kg/m³", hi=100.0),
    "rheology": Key(str, "yarin", "how drying thickens the solution (c_p the polymer weight fraction): \"yarin\" "
                    "μ/μ₀ = 10^{B (c_p^m − c_p0^m)} (Yarin 2001, the dissertation); \"entangled\" μ/μ₀ = (c_p/c_p0)^n, "
                    "an entangled solution's steep power law (n = viscosity_exponent), continuous up to solid_fraction; "
                    "θ/θ₀ = c_p/c_p0 and G = μ/θ either way", choices=("yarin", "entangled")),
    "viscosity_exponent": Key(float, 3.75, "n in μ/μ₀ = (c_p/c_p0)^n (rheology = \"entangled\"; 3.4–4 for entangled "
                              "solutions and melts, 15/4 de Gennes' good-solvent scaling)", lo=0.0, hi=20.0),
    "viscous_bending": Key(bool, False, "resist bending with the viscous moment of a thread, 3 μ π a⁴ κ̇ / 4 "
                           "(Trouton: a viscous rod's bending viscosity is 3 μ I); μ = G θ of each segment. It also holds the "
                           "automatic step to a fifth of each segment's length over its ends' speed difference, "
                           "checked every step (docs/jet.md, \"Why viscous bending threw the top back\")"),
    "capillary": Key(str, "reneker", "the surface tension's force: \"reneker\", the bead model's α π ā² k ĉ at each bead "
                     "(the dissertation's and Reneker et al. 2000's; not the gradient of an energy, and per bead, so a finer "
                     "spacing adds more of it), or \"surface-energy\", −∇ of the surface energy 2 α √(π V l) of each "
                     "segment: a tension α π a along it, whose pull on a bent thread is α π a κ per length at any spacing "
                     "(docs/jet.md, 'The capillary force')", choices=("reneker", "surface-energy")),
    "slender_coulomb": Key(bool, False, "add to the bead-bead Coulomb sum the local slender-body field it misses: the "
                           "sum over charges Δ apart cuts the line charge's near field off at the spacing Δ, a thread "
                           "at its radius a, so each bead gets −ln(Δ/a) λ′/(2π ε₀) along the thread (λ′ the gradient "
                           "of the charge per length); experimental (docs/jet.md, 'The Coulomb sum's cut-off')"),
    "viscosity_B": Key(float, 7.0, "B in μ/μ₀ = 10^{B (c_p^m − c_p0^m)} (Yarin 2001, PEO: 7)", lo=0.0, hi=100.0),
    "viscosity_m": _pos(0.1, "m in μ/μ₀ = 10^{B (c_p^m − c_p0^m)} (Yarin 2001, PEO: 0.1)", hi=10.0),
    "viscosity_reference_wt": Key(float, 0.0, "polymer weight fraction at which viscosity_Pa_s and "
                                  "relaxation_time_ms were measured: the solution at concentration_wt then has "
                                  "μ₀ = μ_ref 10^{B (c_p0^m − c_ref^m)} and θ₀ = θ_ref c_p0/c_ref (the evaporation "
                                  "law's rheology, so a concentration sweep changes the viscosity); 0 = they are "
                                  "the values at concentration_wt", lo=0.0, hi=1.0),
    "polymer_density_kg_m3": Key(float, 0.0, "density of the dry polymer, kg/m³, for the dry fibre diameter "
                                 "d √(c_p ρ/ρ_p) of a landed bead (its solvent leaves on the collector); 0 = the "
                                 "solution density", lo=0.0, hi=25000.0),
    "solid_fraction": Key(float, 0.9, "polymer weight fraction at which evaporation stops (solidified)",
                          lo=0.0, lo_open=True, hi=1.0),
    "solid_modulus_Pa": Key(float, 0.0, "elastic modulus of a segment once it has dried to solid_fraction, Pa: "
                            "it turns elastic (relaxation time 1 s) and stops stretching, as a dry fibre does; 0 = it "
                            "keeps flowing by the solution's rheology law (the dissertation)", lo=0.0, hi=1e12),
    "insert_length_um": Key(float, 0.0, "a bead is inserted at the nozzle when the newest one is this far from "
                            "it, µm (the new one at half of it); 0 = 0.0005 × distance (the dissertation)", lo=0.0,
                            hi=1e5),
    "initial_length_um": Key(float, 0.0, "length of the straight jet hanging from the nozzle at t = 0, µm, cut into "
                             "segments of insert_length_um (a start that does not change with the resolution); "
                             "0 = one insertion length (Reneker's single first segment)", lo=0.0, hi=2e6),
    "needle_radius_um": Key(float, 0.0, "tip radius of curvature of the needle, µm: the applied field is the "
                            "exact field of a hyperboloidal needle at voltage_kV over the grounded collector (strong "
                            "at the tip, about 2 V₀/(R ln(4H/R)), weaker than V₀/H in the gap); 0 = the uniform "
                            "field V₀/H (the dissertation)", lo=0.0, hi=1e5),
    "feed": Key(str, "drawn", "how fluid leaves the nozzle: \"drawn\" (the dissertation: a bead with new fluid "
                "is inserted when the newest one is insert_length_um away, whatever the pump delivers) or \"pump\" "
                "(flow_rate_mL_h flows into the top segment, which is cut by a new bead when it is insert_length_um "
                "long: the jet carries exactly the pumped fluid)", choices=("drawn", "pump")),
    "insertion_check": Key(str, "step", "when the nozzle's insertion condition is tested: \"step\" (every step on "
                           "the device: the newest bead overshoots by at most one step, so the bead count does not "
                           "depend on the step; tools/jet_step_ladder.py, docs/jet.md) or \"frame\" (once a frame of "
                           "up to 256 steps, as before 2026-12-17: a bead that accelerates can travel several "
                           "insertion lengths between checks, and the count changes with solver.dt_safety; kept to "
                           "reproduce older results)", choices=("step", "frame")),
    "top_closure": Key(str, "free", "how the jet's top is closed: \"free\" (a new bead moves at once; the nozzle "
                       "carries half the top segment's charge) or \"jetspin\" (JETSPIN's: a new bead of fresh fluid is "
                       "placed insert_length_um below the nozzle when the newest is 1.5× that away, held there with no "
                       "forces while its charge ramps in, released stress-free when its neighbour is 2× away; the "
                       "nozzle carries a full bead's charge). \"jetspin\" needs feed = \"drawn\" and "
                       "insertion_check = \"step\"", choices=("free", "jetspin")),
    "max_segment_um": Key(float, 0.0, "segments stretched longer than this are split in two (volume, charge "
                          "and momentum conserved), µm; 0 = 2 % of the distance; -1 = never", lo=-1.0, hi=2e6),
    "coulomb_softening": Key(float, 1.0, "Coulomb softening length in units of the beads' jet radius", lo=0.0,
                             hi=100.0),
    "coulomb_softening_form": Key(str, "quadratic", "how the softening enters the bead-bead and nozzle Coulomb "
                                  "law: \"quadratic\" (R² + s²(a_i² + a_k²), the nozzle charge softened by a_i "
                                  "alone) or \"linear\" (JETSPIN's: (R + s max(a_i, a_k))², the nozzle charge "
                                  "with the nozzle radius a₀ as its own)", choices=("quadratic", "linear")),
    "collect_ms": Key(float, 0.0, "keep spinning this long after the leading bead lands (or, with stream_start "
                      "= \"steady\", after the stream window starts), ms: the stream window (deposition points, "
                      "whipping envelope on the collector, the landed stream's medians)", lo=0.0, hi=1e5),
    "stream_start": Key(str, "landing", "where the stream window of collect_ms starts: \"landing\" (at the leading "
                        "bead's landing: what lands first is mostly the column hanging at t = 0) or \"steady\" (one "
                        "flight time later, when the fluid that left the nozzle after the first landing arrives: a "
                        "pumped stream then lands at the pump's rate; docs/jet.md, 'The steady stream')",
                        choices=("landing", "steady")),
    "probe_height_mm": Key(float, 0.0, "height above the collector of a plane where every bead's first downward "
                           "crossing is recorded (time, velocity, radius, polymer fraction; /jet/probe), giving the "
                           "stream's mass-weighted speed and diameter before the collector lays it in loops "
                           "(needs collect_ms > 0), mm; 0 = no plane", lo=0.0, hi=1e4),
    "energy_audit": Key(bool, False, "book the jet's energy frame by frame (kinetic, electrostatic, springs, "
                        "gravity) to the supply, the dynamics' losses, evaporation, drying, insertion, refinement "
                        "and the landings: summary keys energy_*; costs ~3 Coulomb sums a frame"),
    "max_time_ms": _pos(200.0, "give up (error) if the leading bead has not landed by then, ms", hi=1e6),
    "max_beads": Key(int, 20000, "bead capacity per jet (error if exceeded)", lo=4, hi=10_000_000),
    "snapshot_ms": Key(float, 0.0, "interval of trajectory snapshots in /jet, ms; 0 = about 50 per flight", lo=0.0,
                        hi=1e6),
}

PROCESS = {
    "diameter_from_jet": Key(bool, True, "the mat's fibre diameter is the jet's landing diameter "
                             "(else fibers.diameter_um)"),
    "velocity_from_jet": Key(bool, True, "the mat's deposition velocity is the jet's landing speed "
                             "(else fibers.velocity_m_s)"),
    "jet_output": Key(str, "leading", "which landing the mat takes from the jet: \"leading\" (the leading bead, "
                      "the dissertation's definition) or \"stream\" (the medians over every bead landed within "
                      "jet.collect_ms: the steady fibre, which is what a mat is made of) or \"probe\" (the stream's "
                      "mass-weighted means where it crosses the plane jet.probe_height_mm above the collector, before "
                      "the collector lays it in loops: docs/jet.md, 'The stream above the collector')",
                      choices=("leading", "stream", "probe")),
    "jet_diameter": Key(str, "dry", "which diameter of the landed jet the mat's fibres get: \"dry\" (its polymer "
                        "once the solvent left on the collector, d √(c_p ρ/ρ_p): what lies in the mat) or \"wet\" "
                        "(the jet's diameter at landing, solvent included)", choices=("dry", "wet")),
    "mat_integrator": Key(str, "auto", "the mat's integrator (solver.integrator is the jet's)",
                          choices=("auto", "symplectic", "implicit")),
    "jet_dt_safety": Key(float, 0.0, "the jet's step safety (its solver.dt_safety; the mat keeps solver.dt_safety), "
                         "0 = solver.dt_safety for both: a steady stream's diameter needs a finer jet step than its "
                         "flight (docs/jet.md, 'The steady stream')", lo=0.0, hi=1.0),
}

#: solver.integrator values each kind accepts; the first is what "auto" means, except for mats,
#: whose "auto" is chosen from the stiffness (mat/config.py: implicit when the explicit step would be
#: under a tenth of the contact bound)
INTEGRATORS = {"jet": ("rk4", "symplectic"), "process": ("rk4", "symplectic"),
               "mat": ("symplectic", "implicit"), "dust": ("rk4",)}
#: kinds whose solver.integrator = "auto" stays "auto" in the validated scene (resolved by the config)
AUTO_RESOLVED_LATER = ("mat",)

SOLVER = {
    "dt_s": Key(float, 0.0, "time step, s; 0 = automatic from the stiffness and damping "
                "(recommended: kappa_s h^2 + 2 kappa_d h < 4 for each chain mode, times dt_safety)", lo=0.0, hi=1.0),
    "dt_safety": Key(float, 0.5, "fraction of the stability limit used by the automatic step (mats with the "
                     "implicit integrator: the contact bound 0.02 d_f / v times dt_safety / 0.5)",
                     lo=0.0, lo_open=True, hi=1.0),
    "contact_search": Key(str, "grid", "contact candidates from a hash grid or a brute-force "
                          "loop over every frozen segment (the test oracle)", choices=("grid", "brute")),
    "rest_speed_frac": Key(float, 1e-3, "an incoming fibre freezes once every bead has stayed slower than "
                           "this fraction of the deposition velocity for 20 d_f / v, a bead's speed being its "
                           "displacement over a frame (check_every base steps) / the frame's time (residual "
                           "creep, e.g. a fibre balanced on a crossing tipping under the field pull, is slower; "
                           "pcl-curly-mat takes 3e-3, measured inside the seed scatter: docs/performance.md)",
                           lo=0.0, lo_open=True, hi=1.0),
    "max_settle_time_s": Key(float, 0.0, "longest time one fibre may take to come to rest, s; "
                             "0 = automatic (200 × fibre length / velocity); a fibre still moving then "
                             "is frozen where it is and counted in n_unsettled", lo=0.0, hi=100.0),
    "dt_growth": Key(int, 8, "mats: the automatic step may grow by up to this factor (powers of two, one "
                     "per frame) while every bead in flight is slow enough that it still moves at most the "
                     "contact bound 0.02 d_f per step (dt_safety / 0.5 times); 1 = a fixed step. The explicit "
                     "integrator stays under its stability bound, so this helps the implicit one "
                     "(docs/performance.md; spacer-mat takes 4: 8 made spacer media 11-14 % thicker than a "
                     "fixed step, docs/filtration.md)", lo=1, hi=1024),
    "check_every": Key(int, 200, "sub-steps between host checks (rest, error word)", lo=1, hi=100000),
    "integrator": Key(str, "auto", "time integrator: jets rk4 (classical RK4 on (x, v, σ), the dissertation's; "
                      "the default) or symplectic (Euler, the Maxwell stress integrated exactly, one force "
                      "evaluation per step); mats symplectic (explicit Euler, step bounded by the stiffest "
                      "bond) or implicit (linearly implicit θ-method, one block-LDLᵀ sweep per fibre "
                      "and step, step bounded by the contacts); auto = the kind's default (mats: implicit when "
                      "the explicit step would be under a tenth of the contact bound, i.e. stiff fibres, else "
                      "symplectic)",
                      choices=("auto", "rk4", "symplectic", "implicit")),
    "implicit_theta": Key(float, 0.6, "mats, integrator = implicit: θ of the linearly implicit θ-method "
                          "(1 = backward Euler, the most dissipative; towards 0.5 less numerical damping: 0.6 halves "
                          "the thickness bias of 1 and ran every hard case stably; docs/performance.md)",
                          lo=0.5, hi=1.0),
    "implicit_solver": Key(str, "auto", "mats, integrator = implicit: how each step's chain system is solved: "
                           "sweep (block LDLᵀ down each fibre, one thread a fibre; O(n) work) or pcr (parallel "
                           "cyclic reduction, one thread a bead pair; O(n log n) work); auto = sweep on the CPU, "
                           "pcr on a GPU. Both solve the same system (tests/test_implicit.py)",
                           choices=("auto", "sweep", "pcr")),
    "fibers_in_flight": Key(int, 1, "mats: fibres falling at once (1 = strictly one after another, the "
                            "dissertation's; more keep a GPU busy: a fibre lying on an older one in flight takes "
                            "the whole contact correction, as in serial order; 4 and 16 gave the serial statistics "
                            "within the sampling error, docs/performance.md)",
                            lo=1, hi=100_000),
    "position_friction": Key(bool, True, "mats: enforce the Coulomb friction of fibers.friction also at the "
                             "position level (a stuck contact's tangential displacement of the step undone, up to "
                             "friction × the depth the contact removes), not only on velocities; false: velocities "
                             "only, where a statically stuck contact creeps by what the integrated pull moved it "
                             "each step, so the growing step compacts mats (3–5 % thinner; docs/performance.md)"),
    "bodies_in_flight": Key(int, 0, "dust dynamic mode: bodies falling at once (1 = strictly one at a time; "
                            "0 = automatic: 1 on the CPU, 1024 on a GPU); bodies sharing a column never fly "
                            "together, so the deposit does not depend on it", lo=0, hi=1_000_000),
}

# Which [solver] keys each kind reads (its config is their only reader). A key of another kind is
# an error naming the kinds it belongs to; a process scene's [solver] serves its jet and its mat.
_SOLVER_JET = ("dt_s", "dt_safety", "integrator")
_SOLVER_MAT = ("dt_s", "dt_safety", "integrator", "contact_search", "rest_speed_frac", "max_settle_time_s",
               "dt_growth", "check_every", "implicit_theta", "implicit_solver", "fibers_in_flight",
               "position_friction")
_SOLVER_DUST = ("dt_s", "dt_safety", "integrator", "contact_search", "check_every", "bodies_in_flight")
SOLVER_KEYS = {"jet": _SOLVER_JET, "mat": _SOLVER_MAT, "dust": _SOLVER_DUST,
               "process": tuple(dict.fromkeys(_SOLVER_JET + _SOLVER_MAT))}

#: what dt_safety means for each kind (the key's documentation, per kind)
DT_SAFETY_MEANING = {
    "mat": "fraction of the explicit stability bound; with the implicit step, the contact bound 0.02 d_f / v "
           "times dt_safety / 0.5",
    "dust": "dynamic mode: fraction of the RK4 stability bound of the bonds and of the contact step",
    "jet": "fraction of the stable step of the jet's stiffest term (Maxwell, Coulomb, surface tension)",
    "process": "the jet's and the mat's, as in their own kinds",
}


def solver_table(kind: str) -> dict:
    """The [solver] keys of a scene kind (a per-kind view of :data:`SOLVER`)."""
    return {k: SOLVER[k] for k in SOLVER_KEYS[kind]}


OUTPUT = {
    "path": Key(str, "", "result file; empty = <scene name>.h5 in the working directory"),
    "mesh": Key(str, "", "also export the geometry to this path after the run (any export format, "
                         "from the suffix: stl, obj, ply, vti, raw, xdmf, tiff)"),
    "checkpoint_s": Key(float, 300.0, "wall seconds between checkpoints of a long run (<result>.ckpt, for "
                        "`warpfiber run --resume`); 0 = at every fibre/body", lo=0.0, hi=1e6),
    "voxel_um": Key(float, 0.0, "voxel / mesh grid size for exports, µm; 0 = the thinnest solid's diameter "
                               "/ 4 for volumes, / 8 for meshes", lo=0.0, hi=1e4),
}

TABLES = {
    "scene": SCENE,
    "domain": DOMAIN,
    "fibers": FIBERS,
    "fibers.curl": CURL,
    "fibers.diameters": DIAMETERS,
    "spacers": SPACERS,
    "dust": DUST,
    "jet": JET,
    "process": PROCESS,
    "solver": SOLVER,
    "output": OUTPUT,
}

KIND_TABLES = {
    "mat": ("scene", "domain", "fibers", "fibers.curl", "fibers.diameters", "spacers", "solver", "output"),
    "dust": ("scene", "domain", "dust", "solver", "output"),
    "jet": ("scene", "jet", "solver", "output"),
    "process": ("scene", "jet", "process", "domain", "fibers", "fibers.curl", "fibers.diameters", "spacers", "solver",
                "output"),
}

# Tables a scene of that kind may leave out (filled with defaults when relevant).
OPTIONAL_TABLES = {"domain", "fibers.curl", "fibers.diameters", "spacers", "process", "solver", "output"}
