"""The jet's energy budget (warpfiber/jet/energy.py): the potentials are those whose gradients the force
kernel applies (an elastic jet conserves K + U_e + U_s + U_g to the integrator's error), the Maxwell
dashpots take what their dissipation Σ σ² V/(G θ) says, and every change is booked to one term."""

import math

import numpy as np
import pytest

from warpfiber.jet import JetBatch
from warpfiber.jet.energy import TERMS, EnergyAudit

from test_jet import base_cfg


def _bent_column(b, rng_seed=1):
    """Offset the beads of jet 0 sideways (a 3-D start: the Coulomb sum and the field act in every direction)."""
    rng = np.random.default_rng(rng_seed)
    n = int(b.n[0])
    b.h["x"][0, :n, :2] += rng.uniform(-3e-4, 3e-4, (n, 2))
    b.upload()


def _run(b, t_end=3e-3):
    audit = EnergyAudit(b)
    while b.t[0] < t_end:
        assert b.frame()
    return audit.report(0)


def _cfg(theta, dt, **kw):
    """A 5 mm column of five beads 2 cm above the collector, 20 kV, ρ_q 1 C/m³ (0.17 of the charge bound),
    G = 2e4 Pa, gravity on, a fixed step."""
    return base_cfg(distance=0.02, initial_length=5e-3, relaxation_time=theta, viscosity=2e4 * theta, gravity=9.81,
                    voltage=2e4, charge_density=1.0, dt_fixed=dt, **kw)


@pytest.mark.parametrize("needle", [0.0, 2e-4])
def test_elastic_jet_conserves_energy(needle):
    """θ = 10 s ≫ the 3 ms run: the springs are all but elastic and every force is the gradient of a
    potential (the uniform field or the needle's, the Coulomb sum and the nozzle charge without softening,
    gravity, the springs), so E = K + U_e + U_s + U_g changes only by what the dashpots take, which is
    ~0.4 % of the kinetic energy the jet gains. A potential that did not match its force (a factor, a sign,
    the needle's artanh) would miss by the order of that kinetic energy."""
    b = JetBatch([_cfg(10.0, 2e-6, needle_radius=needle)], "cpu")
    _bent_column(b)
    rep = _run(b)
    assert rep["landed_mass"] == 0 and rep["now"]["K"] > 1e-3 * abs(rep["E_start"])
    assert abs(rep["dynamics"]) < 1e-2 * rep["now"]["K"]
    assert rep["dynamics"] == pytest.approx(-rep["dissipated_estimate"], rel=0.02)
    for k in TERMS:  # nothing is inserted, refined, pumped, dried or landed
        if k != "dynamics":
            assert rep[k] == 0.0, k
    assert abs(rep["residual"]) < 1e-12 * abs(rep["E_start"])


def test_surface_energy_capillary_is_conservative():
    """jet.capillary = "surface-energy": the force is −∇ of U_γ = Σ 2 α √(π V l), so with U_γ in E the elastic
    jet of the test above, at α = 0.5 N/m (U_γ ~80× the kinetic energy it reaches), still loses only what the
    dashpots take (within the frame-end estimate's 10 %). The dissertation's curvature force at the same α is not
    the gradient of any energy: there the dynamics gain ~20× the dashpots' loss (7 % of the kinetic energy)."""
    reps = {}
    for cap in ("surface-energy", "reneker"):
        b = JetBatch([_cfg(10.0, 2e-6, surface_tension=0.5, capillary=cap)], "cpu")
        _bent_column(b)
        reps[cap] = _run(b)
    se, rn = reps["surface-energy"], reps["reneker"]
    assert se["now"]["U_surface"] > 50 * se["now"]["K"] > 0
    assert se["dynamics"] == pytest.approx(-se["dissipated_estimate"], rel=0.1)
    assert se["surface"] == 0.0 and abs(se["residual"]) < 1e-12 * abs(se["E_start"])
    assert rn["dynamics"] > 10 * rn["dissipated_estimate"] > 0  # Reneker's: energy from nowhere
    assert rn["surface"] == 0.0


def test_maxwell_jet_dissipates_what_its_dashpots_say():
    """With θ = 1 ms the springs relax while the jet stretches: the dashpots take ~7 % of the energy, and the
    dynamics term is their loss ∫ Σ σ² V/(G θ) dt (sampled at the frames' ends, 24 frames, trapezoidal)."""
    b = JetBatch([_cfg(1e-3, 5e-7)], "cpu")
    _bent_column(b)
    rep = _run(b)
    assert rep["dissipated_estimate"] > 0.5 * rep["now"]["K"]  # the dashpots matter here
    assert rep["dynamics"] == pytest.approx(-rep["dissipated_estimate"], rel=0.01)


def _pumped_run(capacity=64, **kw):
    """A pumped jet 1 cm above the collector, 0.5 mm insertion, refined past 1 mm, 0.5 ms of landings, run to
    its end with an audit: (report, log), after checking that it inserted, refined and landed, and booked
    both bead-model jumps."""
    cfg = base_cfg(distance=0.01, flow_rate=5e-12, insertion=True, insert_length=5e-4, initial_length=2e-3,
                   max_segment=1e-3, voltage=5e3, charge_density=1.5, feed="pump", collect_time=5e-4,
                   perturbation_amplitude=2e-5, perturbation_frequency=1e4, **kw)
    b = JetBatch([cfg], "cpu", capacity=capacity)
    audit = EnergyAudit(b)
    while b.frame():
        pass
    rep, lg = audit.report(0), b.logs[0]
    assert lg.inserted > 0 and lg.refined > 0 and len(lg.landed_t) > 0
    assert rep["insertion"] != 0.0 and rep["refinement"] != 0.0
    return rep, lg


def test_an_inserting_refining_landing_jet_loses_what_its_dashpots_say():
    """Pump, insertion, refinement and landings, without evaporation, surface tension or softening: every
    event is booked to its own term, so the dynamics are the dashpots' loss alone, within 2 % at the
    automatic step (37 frames)."""
    rep, lg = _pumped_run()
    assert rep["pump"] != 0.0 and rep["landing"] < 0
    assert rep["mass"] == pytest.approx(0.0, abs=1e-3 * rep["dissipated_estimate"])  # (the pump's fresh mass only)
    assert rep["dynamics"] == pytest.approx(-rep["dissipated_estimate"], rel=0.02)
    # the arrays grown from 4 slots on the way (the pump's work carried over): the same budget
    small, _ = _pumped_run(capacity=4)
    assert all(small[k] == rep[k] for k in TERMS)


@pytest.mark.parametrize("form", ["quadratic", "linear"])
def test_budget_closes_on_a_pumped_drying_inserting_jet(form):
    """Pump, insertion, refinement, evaporation, surface tension, softening (either form) and landing at once:
    the terms sum to E(now) − E(start) + the landed kinetic energy (round-off: each term is a difference of the
    same evaluations), every process shows up where it acts, and evaporation takes kinetic energy away."""
    rep, lg = _pumped_run(evaporation=True, surface_tension=0.05, coulomb_softening=1.0, coulomb_softening_form=form)
    assert rep["stress"] != 0.0
    # the supply adds electrostatic energy, the collector takes it (a landed bead's charge, its springs), evaporation
    # takes kinetic energy away, the dashpots dissipate
    assert rep["landing"] < 0 < rep["supply"] and rep["mass"] < 0 < rep["landed_kinetic"]
    assert rep["dissipated_estimate"] > 0
    scale = rep["landed_kinetic"] + sum(abs(rep[k]) for k in TERMS)
    assert abs(rep["residual"]) < 1e-10 * scale
    # the kinetic energy booked at the landings is that of the landing records: its rms speed lies among theirs
    speeds = np.linalg.norm(np.array(lg.landed_v), axis=1)
    assert speeds.min() <= rep["landed_speed_rms_m_s"] <= speeds.max()


def test_the_scene_key_books_a_bundled_jet_without_changing_it():
    """`jet.energy_audit = true` on ps-cone-jet (300 µm, 0.5 ms of landings): the jet is the same jet (every
    other summary key equal), the budget closes, nothing is booked to the host terms (a pruned landed bead
    holds no energy) and the supply brings each kilogram fed its charge's share of the needle's potential:
    ρ_q V₀/ρ, less because half of a fresh segment's charge enters at the top bead, below the needle's
    potential, more by the jet's own potential there (small: U_coulomb ≪ U_field)."""
    import warpfiber as wf

    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.insert_length_um": 300.0, "jet.max_segment_um": 12000.0,
                                                      "jet.collect_ms": 0.5, "jet.stream_start": "landing"})
    plain = wf.run(sc, device="cpu").summary
    s = wf.run(sc.with_overrides({"jet.energy_audit": True}), device="cpu").summary
    timing = {"engine_s", "wall_s"}
    assert {f"energy_{k}_J" for k in TERMS} <= set(s) - set(plain) and all(k.startswith("energy_") for k in set(s) - set(plain))
    assert all(s[k] == plain[k] for k in set(plain) - timing)
    terms = [s[f"energy_{k}_J"] for k in TERMS] + [s["energy_landed_kinetic_J"]]
    assert abs(s["energy_residual_J"]) < 1e-12 * sum(abs(t) for t in terms)
    assert abs(s["energy_host_J"]) < 1e-12 * s["energy_supply_J"]
    assert 0.8 * s["energy_field_work_J_kg"] < s["energy_supply_J_kg"] < 1.02 * s["energy_field_work_J_kg"]
    assert s["energy_landed_speed_rms_m_s"] <= s["energy_speed_m_s"]  # the collector gets at most the field's work


def test_capillary_forms_on_a_straight_column():
    """A straight column, no field to speak of (tools/jet_capillary_column.py's): the surface energy's tension
    α π a pulls the free end up from rest by ½ (α π a / m) t² (5 µs: the springs have not yet answered, 1e-3),
    and nothing else moves; Reneker's curvature force vanishes on a straight thread, so nothing moves at all."""
    import sys
    from pathlib import Path

    from warpfiber.jet import JetConfig
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from jet_capillary_column import BASE

    for cap in ("surface-energy", "reneker"):
        b = JetBatch([JetConfig(**BASE, relaxation_time=1e-3, viscosity=1.0, capillary=cap)], "cpu")
        n = int(b.n[0])
        x0 = b.h["x"][0, :n].copy()
        m = float(b.d["m"].numpy()[0, 0])
        a = math.sqrt(b.h["vol"][0, 0] / (math.pi * np.linalg.norm(x0[1] - x0[0])))
        while b.t[0] < 5e-6:
            assert b.frame()
        x1, t = b.h["x"][0, :n], float(b.t[0])
        if cap == "surface-energy":
            assert x1[0, 2] - x0[0, 2] == pytest.approx(0.5 * BASE["surface_tension"] * math.pi * a / m * t * t, rel=1e-3)
            assert np.abs(x1[1:] - x0[1:]).max() < 1e-4 * (x1[0, 2] - x0[0, 2])
        else:
            np.testing.assert_array_equal(x1, x0)


@pytest.mark.parametrize("form", ["quadratic", "linear"])
def test_coulomb_force_is_minus_the_gradient_of_the_energy(form):
    """Both softening forms are conservative at fixed radii: the force kernel's Coulomb and nozzle-charge force on a
    bead (all else off) is −∇ of the energy's U_coulomb + U_nozzle (kernels/jet.py ``potentials``: pair_potential),
    by central differences, h = 1 nm, to 1e-6."""
    from warpfiber.jet.energy import jet_energy

    rng = np.random.default_rng(5)
    b = JetBatch([base_cfg(coulomb_softening=0.7, voltage=0.0, viscosity=1e-3, coulomb_softening_form=form)], "cpu")
    n = 12
    for _ in range(n - 1):
        b.append_at_nozzle(0, 1e-3)
    h = b.h
    h["x"][0, :n] = rng.uniform(-2e-4, 2e-4, (n, 3)) + [0, 0, 0.999]  # within ~radii of each other and the nozzle
    h["vol"][0, :n] = h["vol0"][0, :n] = rng.uniform(1e-12, 1e-11, n)
    b.upload()
    b.rate_stage(0.0, "z", "k0")
    p = {k: b.d[k].numpy()[0, :n].copy() for k in ("m", "q", "soft")}
    p.update({k: h[k][0, :n].copy() for k in ("vol", "G", "frozen")}, q_noz=float(b.d["q_noz"].numpy()[0]))
    force = p["m"][:, None] * b.d["k0v"].numpy()[0, :n]
    x, zero = h["x"][0, :n].copy(), np.zeros((n, 3))

    def energy(xx):
        e = jet_energy(b, 0, xx, zero, np.zeros(n), p)
        return e["U_coulomb"] + e["U_nozzle"]

    step = 1e-9
    for i in (0, 5, n - 1):
        grad = np.zeros(3)
        for k in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, k] += step
            xm[i, k] -= step
            grad[k] = (energy(xp) - energy(xm)) / (2 * step)
        np.testing.assert_allclose(force[i], -grad, rtol=1e-6, atol=1e-6 * np.abs(force[i]).max())
