"""Fibre-mat engine: contact, bending, bookkeeping, oracles, stability."""

import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.errors import SimulationError
from warpfiber.mat import MatEngine, mat_result
from warpfiber.mat.config import MatConfig

BASE = """
[scene]
kind = "mat"
seed = 11
[domain]
size_um = [60.0, 60.0]
[fibers]
diameter_um = 3.0
basis_weight_gsm = 3.0
spring_N_m_kg = 1e12
damping_N_s_m_kg = 1e8
"""


def engine(overrides=None, text=BASE):
    sc = wf.Scene.from_toml(text).with_overrides(overrides or {})
    return sc, MatEngine(MatConfig.from_scene(sc), "cpu")


def line(cfg, start, direction):
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    s = np.arange(cfg.n_beads) * cfg.bead_spacing
    return np.asarray(start, float)[None, :] + s[:, None] * u[None, :]


def chain(eng, body):
    h = eng.deposit.numpy()
    return h["x"][h["body"] == body]


def capsule_gaps(a, b):
    """Smallest centreline distance between the segments of polylines a and b (numpy brute force)."""
    best = np.inf
    s = np.linspace(0, 1, 41)
    for i in range(len(a) - 1):
        pa = a[i] + s[:, None] * (a[i + 1] - a[i])
        for j in range(len(b) - 1):
            pb = b[j] + s[:, None] * (b[j + 1] - b[j])
            best = min(best, np.linalg.norm(pa[:, None] - pb[None], axis=2).min())
    return best


def test_fibre_on_bare_substrate_lies_flat_and_touches():
    sc, eng = engine()
    cfg = eng.cfg
    eng.deposit_fiber(line(cfg, (5e-6, 7e-6, 0), (1, 0.3, 0)))
    z = chain(eng, 0)[:, 2]
    np.testing.assert_allclose(z, cfg.radius, rtol=1e-3)  # touching z = 0 along its whole length


def test_fibre_across_another_bends_over_it_without_penetrating():
    sc, eng = engine()
    cfg = eng.cfg
    L = cfg.fiber_length
    eng.deposit_fiber(line(cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))
    eng.deposit_fiber(line(cfg, (30e-6, 30e-6 - L / 2, 0), (0, 1, 0)))
    a, b = chain(eng, 0), chain(eng, 1)
    d = cfg.diameter
    gap = capsule_gaps(a, b)
    assert gap >= d * (1 - 0.01)  # never closer than the contact distance
    assert gap <= d * 1.01  # and resting on it
    top = b[:, 2].max()
    assert top == pytest.approx(cfg.radius + d, rel=0.02)  # crossing point sits on the lower fibre
    ends = b[[0, -1], 2]
    assert np.all(ends < top - 0.5 * cfg.radius)  # both ends bent down towards the substrate
    assert eng.deposit.max_overlap() <= 0.01


def _crossing_ends(overrides):
    sc, eng = engine(overrides)
    cfg = eng.cfg
    L = cfg.fiber_length
    eng.deposit_fiber(line(cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))
    eng.deposit_fiber(line(cfg, (30e-6, 30e-6 - L / 2, 0), (0, 1, 0)))
    return chain(eng, 1)[[0, -1], 2].mean()  # height of the crossing fibre's ends


def test_stiffer_fibre_bends_less():
    soft = _crossing_ends({"fibers.spring_N_m_kg": 1e11})
    stiff = _crossing_ends({"fibers.spring_N_m_kg": 1e17})
    assert stiff > soft + 0.1e-6


def test_soft_fibre_drapes_to_the_substrate_when_left_to_settle():
    # with a strict rest criterion the field pull bends the free halves down onto the substrate (z = r)
    ends = _crossing_ends({"fibers.spring_N_m_kg": 1e11, "solver.rest_speed_frac": 2e-4})
    assert ends == pytest.approx(1.5e-6, rel=1e-3)


def test_grid_and_brute_force_contacts_agree():
    res = {}
    for mode in ("grid", "brute"):
        sc, eng = engine({"solver.contact_search": mode, "domain.size_um": [40.0, 40.0]})
        for _ in range(6):
            eng.deposit_one()
        res[mode] = eng.deposit.numpy()["x"]
    np.testing.assert_allclose(res["grid"], res["brute"], rtol=0, atol=1e-12)


def test_deposited_beads_never_move():
    sc, eng = engine({"domain.size_um": [40.0, 40.0]})
    eng.deposit_one()
    eng.deposit_one()
    before = eng.deposit.numpy()["x"].copy()
    for _ in range(4):
        eng.deposit_one()
    after = eng.deposit.numpy()["x"][: len(before)]
    assert np.array_equal(before, after)


def test_bookkeeping_tau_svf_and_no_overlap():
    sc = wf.Scene.from_toml(BASE)
    res = wf.run(sc, device="cpu")
    s = res.summary
    cfg = MatConfig.from_scene(sc)
    # achieved basis weight: whole fibres, within half a fibre of the target
    assert s["n_fibers"] == cfg.n_fibers
    fibre_gsm = cfg.fiber_mass / cfg.area * 1e3
    assert abs(s["basis_weight_gsm"] - 3.0) <= 0.5 * fibre_gsm + 1e-12
    assert s["basis_weight_gsm"] == pytest.approx(s["n_fibers"] * fibre_gsm, rel=1e-12)
    assert s["dimensionless_thickness"] * s["svf"] == pytest.approx(1.0, rel=1e-12)
    assert s["porosity"] == pytest.approx(1.0 - s["svf"])
    assert s["max_overlap_frac"] <= 0.01
    assert s["thickness_um"] > 3.0
    # measured fibre length: the chains are not stretched by more than 1 %
    assert s["fiber_length_measured_um"] == pytest.approx(s["fiber_length_um"], rel=0.01)
    # the SVF profile integrates to the solid volume
    z, prof = res["profile/z_um"], res["profile/svf"]
    dz = z[1] - z[0]
    assert np.sum(prof) * dz == pytest.approx(s["svf"] * s["thickness_um"], rel=0.01)


def test_overlap_measure_against_numpy():
    sc, eng = engine({"domain.size_um": [40.0, 40.0]})
    cfg = eng.cfg
    L = cfg.fiber_length
    eng.deposit_fiber(line(cfg, (20e-6 - L / 2, 20e-6, 0), (1, 0, 0)))
    # freeze a second chain by hand, sunk 10 % into the first at the crossing
    pts = line(cfg, (20e-6, 20e-6 - L / 2, 0), (0, 1, 0))
    pts[:, 2] = cfg.radius + 0.9 * cfg.diameter
    eng.solver.state.assign(pts, np.zeros_like(pts))
    eng.deposit.freeze(eng.solver.mobile())
    a, b = chain(eng, 0), chain(eng, 1)
    expect = 1 - capsule_gaps(a, b) / cfg.diameter
    assert eng.deposit.max_overlap() == pytest.approx(expect, abs=2e-3)
    assert expect == pytest.approx(0.1, abs=2e-3)


def _energy(x, v, ks, r1, r2):
    ke = 0.5 * np.sum(v * v)
    l1 = np.linalg.norm(x[1:] - x[:-1], axis=1)
    l2 = np.linalg.norm(x[2:] - x[:-2], axis=1)
    return ke + 0.5 * ks * (np.sum((l1 - r1[:-1]) ** 2) + np.sum((l2 - r2[:-2]) ** 2))


@pytest.mark.parametrize("safety, stable, swing", [(0.5, True, 0.35), (0.05, True, 0.04), (1.5, False, None)])
def test_undamped_chain_energy_bounded_and_step_limit(safety, stable, swing):
    """κ_d = 0, no field, far above everything: symplectic Euler keeps the energy bounded (its
    swing shrinks with the step: first order) with no drift; above the stability limit it blows
    up and the error word stops the run."""
    sc, eng = engine({"fibers.damping_N_s_m_kg": 1e-30, "fibers.field_force_N_kg": 0.0,
                      "fibers.spring_N_m_kg": 1e13})
    cfg = eng.cfg
    from warpfiber.mat.config import stable_dt

    dt = stable_dt(cfg.ks, cfg.kd, safety)  # the stiffness bound alone (cfg.dt may be contact-limited)
    eng.solver.dt = dt
    rng = np.random.default_rng(0)
    x = line(cfg, (1e-6, 2e-6, 200e-6), (1, 0, 0))
    v = rng.normal(scale=0.5, size=x.shape)
    v -= v.mean(axis=0)
    eng.solver.state.assign(x, v)
    eng.solver.set_active([True])  # the engine's one slot, driven by hand
    eng.solver.set_escape_height(1.0)
    r1 = eng.model.rest1.numpy()
    r2 = eng.model.rest2.numpy()
    e0 = _energy(x, v, cfg.ks, r1, r2)
    energies = []
    if not stable:
        with pytest.raises(SimulationError, match="NaN|unstable"):
            for _ in range(200):
                eng.solver.advance(100)
        return
    for _ in range(40):
        eng.solver.advance(100)
        energies.append(_energy(eng.solver.state.x.numpy(), eng.solver.state.v.numpy(), cfg.ks, r1, r2))
    energies = np.array(energies) / e0
    assert np.all(np.abs(energies - 1) < swing)
    assert abs(energies[-10:].mean() - energies[:10].mean()) < 0.05  # no drift


def test_bundled_ps_mat_small():
    sc = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [40.0, 40.0], "fibers.basis_weight_gsm": 1.0})
    s = wf.run(sc, device="cpu").summary
    from warpfiber.mat.calibration import load_table
    assert s["spring_N_m_kg"] == pytest.approx(next(p["ks"] for p in load_table() if p["d_um"] == 3.0))
    assert s["max_overlap_frac"] <= 0.01
    assert s["dimensionless_thickness"] * s["svf"] == pytest.approx(1.0)
    assert 0.5 < s["porosity"] < 1.0
    assert s["n_unsettled"] == 0


def test_caliper_thickness_closed_form():
    from warpfiber.analysis.structure import caliper_thickness, thickness_from_heightmap

    h = np.zeros((8, 8))
    h[0, 0] = 4.0  # one peak per 4x4 tile in two of the four tiles
    h[5, 6] = 2.0
    assert caliper_thickness(h, 1.0, 4.0) == pytest.approx((4.0 + 2.0) / 4)
    assert thickness_from_heightmap(h) == pytest.approx(6.0 / 64)


def test_calibration_table_interpolates_and_refuses_outside():
    """One PS calibration: "calibrated" is the 1 mm² table, 2-6 µm, log-linear between its points,
    refused (never extrapolated) outside its diameters and damping, naming the key and the range."""
    from warpfiber.errors import BadInputError
    from warpfiber.mat.calibration import load_table, ps_spring_constant

    pts = {p["d_um"]: p["ks"] for p in load_table()}
    assert sorted(pts) == [2.0, 3.0, 4.0, 5.0, 6.0]
    assert ps_spring_constant(3.0, 1e8) == pytest.approx(pts[3.0])
    assert ps_spring_constant(2.0, 1e8) == pytest.approx(pts[2.0])  # Eq. 2.15's whole 2-6 µm
    for a, b in ((2.0, 3.0), (3.0, 4.0), (5.0, 6.0)):
        assert ps_spring_constant(0.5 * (a + b), 1e8) == pytest.approx(math.sqrt(pts[a] * pts[b]))  # log-linear
    for d, kd in ((1.9, 1e8), (6.1, 1e8), (3.0, 1e9)):
        with pytest.raises(BadInputError, match="never extrapolated") as e:
            ps_spring_constant(d, kd)
        assert e.value.key == "fibers.spring_N_m_kg" and "[2, 6] µm" in e.value.message
    # the former name is the same table
    assert ps_spring_constant(3.5, 1e8, table="calibrated-1mm") == ps_spring_constant(3.5, 1e8)


def test_full_size_calibration_table():
    """The bundled table: each point brackets Eq. 2.15's target between two serial 1 mm² mats, and at
    every diameter it is stiffer than the old 33 d_f table ("calibrated-33df": shorter fibres sag over
    fewer crossings, a finite-size artefact); a scene picks either by name."""
    from warpfiber.mat.calibration import load_table

    small = {p["d_um"]: p["ks"] for p in load_table("calibrated-33df")}
    full = load_table("calibrated")
    for p in full:
        lo, hi = p["bracket_tau"]
        assert min(lo, hi) <= p["target"] <= max(lo, hi) and p["size_um"] == 1000.0
        assert p["d_um"] not in small or p["ks"] > small[p["d_um"]]
    ks = [p["ks"] for p in sorted(full, key=lambda p: p["d_um"])]
    assert all(a > b for a, b in zip(ks, ks[1:]))  # thinner fibres need stiffer springs
    for name, table in (("calibrated", full), ("calibrated-33df", load_table("calibrated-33df"))):
        sc = wf.load_scene("ps-mat").with_overrides({"fibers.spring_N_m_kg": name})
        assert MatConfig.from_scene(sc).ks == pytest.approx(next(p["ks"] for p in table if p["d_um"] == 3.0))


def test_auto_integrator_follows_the_stiffness():
    """solver.integrator = "auto" (the default): explicit where its stable step is within a tenth of
    the contact bound (soft fibres: cheaper), implicit where the springs would force it far below (the
    calibrated PS fibres: κ_s 9.4e19 at 3 µm, the explicit step ~70x under the contact bound). Where the
    springs (not the dampers) bound the explicit step, the growth the implicit step may take counts too:
    curly PCL at κ_s 5e18 is 9x under the contact bound, 72x with the growth."""
    from warpfiber.mat.config import AUTO_IMPLICIT_RATIO, CONTACT_STEP_FRAC, stable_dt

    soft = wf.load_scene("ps-mat").with_overrides({"fibers.spring_N_m_kg": 1e13})
    stiff = wf.load_scene("ps-mat").with_overrides({"solver.integrator": "auto"})
    curly = wf.load_scene("pcl-curly-mat")
    fixed = curly.with_overrides({"solver.dt_s": 1e-10})  # a given step does not grow: explicit is the cheaper
    for sc, want in ((soft, "symplectic"), (stiff, "implicit"), (curly, "implicit"), (fixed, "symplectic")):
        cfg = MatConfig.from_scene(sc)
        underdamped = 6.25 * cfg.ks > (6.25 * cfg.kd) ** 2
        grow = sc["solver"]["dt_growth"] if sc["solver"]["dt_s"] == 0 and underdamped else 1
        ratio = grow * CONTACT_STEP_FRAC * cfg.diameter / cfg.velocity / stable_dt(cfg.ks, cfg.kd, 0.5)
        assert cfg.integrator == want and (ratio > AUTO_IMPLICIT_RATIO) == (want == "implicit")
    # the choice does not depend on dt_safety (both steps scale with it)
    for saf in (0.125, 0.25, 1.0):
        for sc in (soft, stiff, curly):
            assert (MatConfig.from_scene(sc.with_overrides({"solver.dt_safety": saf})).integrator
                    == MatConfig.from_scene(sc).integrator)
    # an explicit choice is kept
    assert MatConfig.from_scene(stiff.with_overrides({"solver.integrator": "symplectic"})).integrator == "symplectic"


@pytest.mark.parametrize("name", ["ps-mat", "spacer-mat", "pcl-curly-mat"])
def test_headline_uses_one_box(name):
    """Every bundled mat's headline: thickness_um is the caliper, and svf, porosity and τ are over the
    same box, so τ·svf = 1 and porosity = 1 − svf exactly; the mean surface keeps its own keys."""
    small = {"ps-mat": {"domain.size_um": [40.0, 40.0], "fibers.basis_weight_gsm": 1.0},
             "spacer-mat": {"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 1.0,
                            "spacers.basis_weight_gsm": 1.0},
             "pcl-curly-mat": {"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.014}}[name]
    s = wf.run(wf.load_scene(name).with_overrides(small), device="cpu").summary
    assert s["thickness_definition"] == "caliper" and s["thickness_um"] == s["thickness_caliper_um"]
    assert s["dimensionless_thickness"] * s["svf"] == pytest.approx(1.0, rel=1e-12)
    assert s["porosity"] == pytest.approx(1.0 - s["svf"], rel=1e-12)
    assert s["thickness_mean_um"] < s["thickness_um"] <= s["thickness_max_um"]
    assert s["svf_mean_surface"] > s["svf"]
    assert s["finite_size_warning"] is True  # each small case is under its kind's finite-size threshold
    assert s["in_flight_warning"] is False  # one fibre in flight


def test_curls_in_flight_warn_above_the_measured_cover(tmp_path, capsys):
    """Curls in flight together warn where more of them lie over a point than the cover below which the mat's excess
    thickness stays within the serial seeds' scatter (1: ~+1.1 % per unit of cover, measured at 1.48 and 2.96 on
    200 µm; docs/calibration.md, "Curls in flight"); one in flight, straight fibres, or few fibres in all never warn."""
    from warpfiber.mat.calibration import CURLS_IN_FLIGHT_MAX_COVER, curls_in_flight_cover, in_flight_warning

    cu = wf.load_scene("pcl-curly-mat")
    at = lambda side, k: cu.with_overrides({"domain.size_um": [side, side], "solver.fibers_in_flight": k})  # noqa: E731
    assert curls_in_flight_cover(at(200.0, 4), 180) == pytest.approx(4 * 172.0**2 / 200.0**2, rel=1e-12)
    assert curls_in_flight_cover(at(300.0, 2), 400) < CURLS_IN_FLIGHT_MAX_COVER < curls_in_flight_cover(at(200.0, 2), 180)
    assert in_flight_warning(at(300.0, 2), 400) is None  # 2 × 172² / 300²: 0.66
    msg = in_flight_warning(at(200.0, 2), 180)
    assert "2 curls in flight" in msg and "lie 1.5 deep" in msg and "solver.fibers_in_flight" in msg
    assert in_flight_warning(at(1000.0, 16), 4500) is None and in_flight_warning(at(1000.0, 64), 4500) is not None
    assert in_flight_warning(at(200.0, 4), 1) is None  # K = min(fibers_in_flight, fibres): one fibre in all
    assert in_flight_warning(cu, 45) is None  # the bundled scene: one in flight
    # a shorter piece of the curl reaches less far: 150 µm pieces, 4 in flight on 200 µm lie 2.25 deep
    assert curls_in_flight_cover(at(200.0, 4).with_overrides({"fibers.length_um": 150.0}), 180) == pytest.approx(2.25)
    assert in_flight_warning(wf.load_scene("ps-mat").with_overrides({"solver.fibers_in_flight": 64}), 1000) is None
    # a run says it once on stderr and in its summary: two 150 µm pieces in flight on 100 µm lie 4.5 deep
    from warpfiber.cli import main

    out = tmp_path / "k2.h5"
    assert main(["run", "pcl-curly-mat", "-o", str(out), "--quiet", "--device", "cpu", "--set", "fibers.length_um=150",
                 "--set", "fibers.basis_weight_gsm=0.03", "--set", "solver.fibers_in_flight=2"]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if "curls in flight" in x]
    assert len(lines) == 1 and "lie 4.5 deep" in lines[0]
    assert wf.load_result(out, arrays=False).summary["in_flight_warning"] is True


def test_finite_size_warning_is_one_line_and_a_summary_key(tmp_path, capsys):
    """A calibrated straight mat under 100 d_f warns once on stderr and says so in its summary; at the
    threshold it does not (docs/calibration.md, the finite-size study)."""
    from warpfiber.cli import main
    from warpfiber.mat.calibration import finite_size_min_um, finite_size_warning

    assert finite_size_min_um(3.0) == 300.0 and finite_size_min_um(5.0) == 500.0
    assert finite_size_warning(wf.load_scene("ps-mat")) is None  # the bundled 300 µm
    # a spacer medium's thickness needs a larger domain than its fibres' (docs/filtration.md): the bundled
    # 300 µm spacer-mat warns, at 600 µm it does not, and without spacers it is the fibres' rule again
    sp = wf.load_scene("spacer-mat")
    assert "spacer medium" in finite_size_warning(sp)
    assert finite_size_warning(sp.with_overrides({"domain.size_um": [600.0, 600.0]})) is None
    assert finite_size_warning(sp.with_overrides({"spacers.basis_weight_gsm": 0.0})) is None
    assert finite_size_warning(wf.load_scene("ps-mat").with_overrides({"fibers.spring_N_m_kg": 9e19,
                                                                       "domain.size_um": [40.0, 40.0]})) is None
    # curly mats: 1.16 spans of the curl (Fig. 3.9's 172 µm curl: 200 µm), at any κ_s; a shorter piece of a
    # curl reaches less far, so needs less
    from warpfiber.mat.calibration import curl_span_um

    cu = wf.load_scene("pcl-curly-mat")
    assert curl_span_um(cu["fibers.curl"]) == 172.0 and curl_span_um(cu["fibers.curl"], 150.0) == 150.0
    assert "200 µm (1.16 spans" in finite_size_warning(cu)  # the bundled 100 µm scene warns
    assert finite_size_warning(cu.with_overrides({"domain.size_um": [200.0, 200.0]})) is None
    assert finite_size_warning(cu.with_overrides({"domain.size_um": [190.0, 190.0],
                                                  "fibers.spring_N_m_kg": 5e20})) is not None
    assert finite_size_warning(cu.with_overrides({"domain.size_um": [180.0, 180.0], "fibers.length_um": 150.0})) is None
    assert finite_size_warning(cu.with_overrides({"domain.size_um": [170.0, 170.0], "fibers.length_um": 150.0}))
    out = tmp_path / "m.h5"
    assert main(["run", "ps-mat", "-o", str(out), "--quiet", "--device", "cpu", "--set", "domain.size_um=[40,40]",
                 "--set", "fibers.basis_weight_gsm=1"]) == 0
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if "warning" in x]
    assert len(lines) == 1 and "40 µm domain is under the 300 µm" in lines[0]
    assert wf.load_result(out, arrays=False).summary["finite_size_warning"] is True


def test_a_slow_fibre_is_reported_once_and_changes_nothing(monkeypatch, capsys):
    """A fibre in flight far longer than those at rest so far gets one stderr line naming the key that bounds it
    (solver.max_settle_time_s), at most SLOW_FIBRE_REPORTS a run; reporting changes no result. With the factor at 1
    some fibres of any mat pass it (about half take longer than the mean)."""
    import warpfiber.mat.engine as engine

    sc = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [60.0, 60.0], "fibers.basis_weight_gsm": 2.0,
                                                  "solver.integrator": "implicit"})
    plain = wf.run(sc, device="cpu").summary
    capsys.readouterr()
    monkeypatch.setattr(engine, "SLOW_FIBRE_FACTOR", 1.0)
    monkeypatch.setattr(engine, "SLOW_FIBRE_REPORTS", 2)
    told = wf.run(sc, device="cpu").summary
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "has been in flight" in ln]
    assert plain["n_fibers"] > 10
    assert len(lines) == 2  # capped ...
    monkeypatch.setattr(engine, "SLOW_FIBRE_REPORTS", 100)
    wf.run(sc, device="cpu")
    assert sum("has been in flight" in ln for ln in capsys.readouterr().err.splitlines()) > 2  # ... with more to tell
    assert all("solver.max_settle_time_s" in ln and "x the mean" in ln for ln in lines)
    assert len({ln.split("fibre ")[1].split()[0] for ln in lines}) == 2  # two different fibres, once each
    for k in ("thickness_um", "steps", "settle_steps_mean", "n_unsettled"):
        assert told[k] == plain[k], k
