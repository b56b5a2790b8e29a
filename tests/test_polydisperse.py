"""Polydisperse mats (issue 29): each fibre draws its diameter, the basis weight is honoured, each fibre
has its own beads, κ_s and contact radius, and filtration sums over the deposited diameters."""

import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.errors import BadInputError
from warpfiber.filtration import Media, filtration, single_fiber_efficiencies
from warpfiber.mat.calibration import ps_spring_constant
from warpfiber.mat.config import MatConfig
from warpfiber.mat.diameters import describe, distribution_of, draw

from conftest import TINY_MAT

BASE = wf.Scene.from_toml(TINY_MAT)
PS = wf.load_scene("ps-mat")


def test_inline_forms_become_the_table_and_round_trip():
    s = BASE.with_overrides({"fibers.diameter_um": {"mean": 3.0, "sd": 0.5, "min": 2.0, "max": 5.0}})
    assert s["fibers"]["diameter_um"] == 3.0
    dd = s["fibers.diameters"]
    assert (dd["distribution"], dd["sd_um"], dd["min_um"], dd["max_um"]) == ("lognormal", 0.5, 2.0, 5.0)
    t = BASE.with_overrides(["fibers.diameter_um={values = [2.0, 4.0], weights = [3, 1]}"])
    assert t["fibers"]["diameter_um"] == pytest.approx((3 * 2.0 + 4.0) / 4)  # derived: the length-weighted mean
    m = BASE.with_overrides(["fibers.diameter_um={values = [2.0, 4.0], weights = [1, 1], by = \"mass\"}"])
    # mass fractions -> length fractions ∝ w / d²: 1/4 and 1/16 -> 0.8, 0.2
    assert m["fibers"]["diameter_um"] == pytest.approx(0.8 * 2.0 + 0.2 * 4.0)
    for sc in (s, t, m):
        assert wf.Scene.from_toml(sc.to_toml(), stored=True) == sc
    # a stored table's mean is checked, and a new table derives a new mean
    assert t.with_overrides(["fibers.diameters.values_um=[3.0, 5.0]"])["fibers"]["diameter_um"] == pytest.approx(3.5)


@pytest.mark.parametrize("sets, key", [
    (["fibers.diameter_um={mean = 3, spread = 1}"], "fibers.diameter_um"),
    (["fibers.diameter_um={values = [2.0, 4.0], weights = [1]}"], "fibers.diameters.weights"),
    (["fibers.diameter_um={values = [2.0, 4.0]}", "fibers.diameters.max_um=1.5"], "fibers.diameters.values_um"),
    (["fibers.diameters.distribution=\"table\""], "fibers.diameters.values_um"),
    (["fibers.diameters.sd_um=0.5", "fibers.diameters.min_um=4", "fibers.diameters.max_um=3"], "fibers.diameters.min_um"),
    (["fibers.diameters.values_um=[-1.0]"], "fibers.diameters.values_um"),
])
def test_bad_distributions_name_their_key(sets, key):
    with pytest.raises(BadInputError) as e:
        BASE.with_overrides(sets)
    assert e.value.key == key


def test_a_table_mean_that_disagrees_is_refused():
    t = BASE.with_overrides(["fibers.diameter_um={values = [2.0, 4.0]}"])
    with pytest.raises(BadInputError, match="length-weighted mean") as e:
        t.with_overrides(["fibers.diameter_um=3.5"])
    assert e.value.key == "fibers.diameter_um"


def test_sampling_statistics_over_ten_thousand_fibres():
    rng = np.random.default_rng(1)
    s = PS.with_overrides({"fibers.diameter_um": {"mean": 3.0, "sd": 0.6}})
    d = draw(distribution_of(s), 10_000, rng, 0.0, math.inf) * 1e6
    # mean and sd within 4 standard errors (the sd's standard error ~ sd / √(2n) times the kurtosis factor)
    assert abs(d.mean() - 3.0) < 4 * 0.6 / 100
    assert abs(d.std() - 0.6) < 4 * 0.6 / math.sqrt(2 * 10_000) * 1.5
    # truncated: every draw within the bounds
    e = draw(distribution_of(s), 10_000, rng, 2.5e-6, 3.5e-6)
    assert e.min() >= 2.5e-6 and e.max() <= 3.5e-6
    # a table: each diameter's share within 4 binomial standard errors of its length fraction
    t = PS.with_overrides({"fibers.diameter_um": {"values": [2.0, 3.0, 5.0], "weights": [1, 2, 1]}})
    u = draw(distribution_of(t), 10_000, rng, 0.0, math.inf)
    for v, p in zip((2e-6, 3e-6, 5e-6), (0.25, 0.5, 0.25)):
        assert abs(np.mean(np.isclose(u, v, rtol=1e-12)) - p) < 4 * math.sqrt(p * (1 - p) / 10_000)


def test_config_honours_the_basis_weight_with_each_fibres_beads_and_calibration():
    s = PS.with_overrides({"domain.size_um": [300.0, 300.0],
                           "fibers.diameter_um": {"mean": 3.5, "sd": 0.8, "min": 2.0, "max": 6.0}})
    cfg = MatConfig.from_scene(s)
    d = np.array(cfg.diameters)
    assert cfg.polydisperse and len(d) == cfg.n_fibers > 10 and d.min() >= 2e-6 and d.max() <= 6e-6
    assert len(set(d.tolist())) > 10
    # the fibre length clears the thickest fibre's periodic image; the mass is within half a fibre of the target
    assert cfg.fiber_length == pytest.approx(300e-6 - 2 * d.max())
    masses = cfg.density * math.pi / 4 * d**2 * cfg.fiber_length
    target = cfg.basis_weight * cfg.area
    assert abs(masses.sum() - target) <= 0.5 * masses.max() + 1e-30
    assert abs(masses.sum() - target) <= abs(masses[:-1].sum() - target)  # one fewer is not nearer
    for i in (0, int(np.argmin(d)), int(np.argmax(d))):
        f = cfg.fiber(i)
        assert f.diameter == d[i] and f.n_segments == round(cfg.fiber_length / d[i])
        assert f.ks == pytest.approx(ps_spring_constant(d[i] * 1e6, cfg.kd))
    # the step is the thinnest and stiffest fibre's; the contact reach the thickest's
    assert cfg.dt == pytest.approx(0.02 * d.min() / cfg.velocity * s["solver"]["dt_safety"] / 0.5)
    assert cfg.contact_query_radius == pytest.approx(1.05 * (2 * cfg.fiber_length / min(cfg.fiber_segments) + d.max()))


def test_a_draw_outside_the_calibration_names_the_bounds():
    s = PS.with_overrides({"domain.size_um": [300.0, 300.0], "fibers.diameter_um": {"mean": 3.0, "sd": 1.0}})
    with pytest.raises(BadInputError, match="min_um / max_um") as e:
        MatConfig.from_scene(s)
    assert e.value.key == "fibers.spring_N_m_kg"


@pytest.mark.parametrize("sets", [{}, {"solver.implicit_solver": "pcr"}, {"solver.fibers_in_flight": 3},
                                  {"solver.integrator": "symplectic", "fibers.spring_N_m_kg": 1e17}])
def test_equal_diameters_give_the_monodisperse_mat_bit_for_bit(sets):
    """The polydisperse layout (each slot room for the most beads, the rest an idle chain; κ_s per chain) with
    every fibre alike is the monodisperse engine exactly: the same random fibres, the same arithmetic."""
    base = PS.with_overrides({"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 2.0, **sets})
    mono = wf.run(base, device="cpu")
    poly = wf.run(base.with_overrides({"fibers.diameter_um": {"values": [3.0]}}), device="cpu")
    assert poly.summary["fiber_diameter_distribution"] == "table"
    assert mono.summary["n_fibers"] == poly.summary["n_fibers"]
    np.testing.assert_array_equal(mono["beads/position_m"], poly["beads/position_m"])
    assert mono.summary["thickness_um"] == poly.summary["thickness_um"]


@pytest.fixture(scope="module")
def two_diameters():
    s = PS.with_overrides({"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 3.0,
                           "fibers.diameter_um": {"values": [2.0, 4.0]}})
    return s, MatConfig.from_scene(s), wf.run(s, device="cpu")


def test_two_diameter_mat_deposits_each_fibre_at_its_own_diameter(two_diameters):
    s, cfg, res = two_diameters
    sm = res.summary
    off, body, r = res["fibers/offsets"], res["beads/body"], res["beads/radius_m"]
    d = res["fibers/diameter_m"]
    assert sm["n_fibers"] == cfg.n_fibers == len(d) and np.allclose(np.unique(d), [2e-6, 4e-6], rtol=1e-12, atol=0)
    for k in range(sm["n_fibers"]):
        beads = slice(off[k], off[k + 1])
        assert np.all(body[beads] == k) and np.all(r[beads] == d[k] / 2)
        assert off[k + 1] - off[k] == round(cfg.fiber_length / d[k]) + 1  # beads at ≈ its own diameter
    # deposited = drawn (in the order they froze: one in flight at a time)
    np.testing.assert_array_equal(d, cfg.diameters)
    for k, v in describe(d).items():
        assert sm[k] == pytest.approx(v)
    assert abs(sm["basis_weight_gsm"] - 3.0) <= 0.5 * 1050 * math.pi * 4e-12 / 4 * cfg.fiber_length / cfg.area * 1e3
    # never interpenetrating, thin on thick included
    assert sm["max_overlap_frac"] < 0.05 and sm["n_unsettled"] == 0
    assert sm["spring_min_N_m_kg"] == pytest.approx(ps_spring_constant(4.0, cfg.kd))
    assert sm["spring_max_N_m_kg"] == pytest.approx(ps_spring_constant(2.0, cfg.kd))


def test_two_diameter_mat_filtration_is_the_length_weighted_sum(two_diameters, tmp_path):
    """ln P = −4αt/(π(1−α)) · Σ f_k d_k E_k / Σ f_k d_k² (docs/filtration.md), each E_k at its own d_k."""
    _, _, res = two_diameters
    path = res.save(tmp_path / "poly.h5")
    loaded = wf.load_result(path, arrays=False)  # the diameters are read from the file
    particles = np.array([50e-9, 300e-9, 1e-6])
    rep = filtration(loaded, velocity_cm_s=5.3, particle_nm=particles * 1e9)
    d, length = res["fibers/diameter_m"], res["fibers/length_m"]
    u = np.unique(d)  # the two diameters
    f = np.array([length[d == v].sum() for v in u]) / length.sum()
    media = rep.media
    num = np.zeros(3)
    for fk, dk in zip(f, u):
        num += fk * dk * single_fiber_efficiencies(Media(dk, media.svf, media.thickness), 0.053, particles)["E_sum"]
    a, t = media.svf, media.thickness
    ln_p = -4 * a * t / (math.pi * (1 - a)) * num / float(np.dot(f, u * u))
    np.testing.assert_allclose(rep.penetration, np.exp(ln_p), rtol=1e-12)
    assert media.fiber_diameter == pytest.approx(math.sqrt(np.dot(f, u * u)))


@pytest.mark.parametrize("size, oracle, atol", [
    (80.0, {"solver.contact_search": "brute"}, 1e-12),  # the hash grid against the brute-force oracle
    (100.0, {"solver.implicit_solver": "pcr"}, 1e-9),  # PCR against the sweep: one system, roundoff apart
])
def test_fast_paths_agree_with_their_oracles_across_diameters(size, oracle, atol):
    # whole mats on velocity-only friction: the two paths differ by rounding (summation order, solver),
    # and with position-level friction these mats carry it further (1.2e-11 m at 80 µm; a fibre landing
    # elsewhere at 100 µm), as their chaos does with any change of rounding; the contacts found and the
    # systems solved do not depend on the friction law (tests/test_mat.py checks grid = brute with it)
    s = PS.with_overrides({"domain.size_um": [size, size], "fibers.basis_weight_gsm": 2.0,
                           "fibers.diameter_um": {"values": [2.0, 4.0]}, "solver.position_friction": False})
    a = wf.run(s, device="cpu")
    b = wf.run(s.with_overrides(oracle), device="cpu")
    np.testing.assert_allclose(a["beads/position_m"], b["beads/position_m"], rtol=0, atol=atol)


def test_bundled_ps_polydisperse_mat_small():
    """The bundled scene at a small size: each fibre within the bounds at its own diameter, the basis weight
    honoured, nothing interpenetrating; with sd = 0 it is ps-mat bit for bit."""
    small = {"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 2.0}
    sc = wf.load_scene("ps-polydisperse-mat").with_overrides(small)
    res = wf.run(sc, device="cpu")
    s, d = res.summary, res["fibers/diameter_m"]
    assert s["fiber_diameter_distribution"] == "lognormal" and len(np.unique(d)) == s["n_fibers"] > 5
    assert 2e-6 <= d.min() and d.max() <= 6e-6 and s["fiber_diameter_sd_um"] > 0.3
    length = MatConfig.from_scene(sc).fiber_length
    assert abs(s["basis_weight_gsm"] - 2.0) * 1e-3 * 1e-8 <= 0.5 * 1050 * math.pi / 4 * d.max() ** 2 * length
    assert s["max_overlap_frac"] < 0.05 and s["n_unsettled"] == 0 and 0.8 < s["porosity"] < 1.0
    mono = wf.run(wf.load_scene("ps-mat").with_overrides(small), device="cpu")
    same = wf.run(sc.with_overrides({"fibers.diameters.sd_um": 0.0}), device="cpu")
    np.testing.assert_array_equal(mono["beads/position_m"], same["beads/position_m"])


def test_a_process_takes_the_jets_diameter_as_a_lognormal_mean_and_refuses_a_table():
    from warpfiber.process import mat_scene_of

    pr = wf.load_scene("ps-process")
    m = mat_scene_of(pr.with_overrides({"fibers.diameter_um": {"mean": 3.0, "sd": 0.4}}), 2.5, 18.0)
    assert m["fibers"]["diameter_um"] == 2.5 and m["fibers.diameters"]["sd_um"] == 0.4
    with pytest.raises(BadInputError) as e:
        mat_scene_of(pr.with_overrides({"fibers.diameter_um": {"values": [2.0, 4.0]}}), 2.5, 18.0)
    assert e.value.key == "process.diameter_from_jet"
    fixed = pr.with_overrides({"fibers.diameter_um": {"values": [2.0, 4.0]}, "process.diameter_from_jet": False})
    assert mat_scene_of(fixed, 2.5, 18.0)["fibers"]["diameter_um"] == pytest.approx(3.0)


def test_a_sweep_over_the_spread_puts_it_and_the_filtration_in_its_table(tmp_path):
    """The chapter-4 question with a spread: --vary fibers.diameters.sd_um with --filter; each row reports the
    deposited spread and its ΔP, which falls as the spread grows (d_rms = √(mean² + sd²) at a fixed mean)."""
    sc = wf.load_scene("ps-polydisperse-mat").with_overrides({"domain.size_um": [60.0, 60.0],
                                                              "fibers.basis_weight_gsm": 1.0})
    res = wf.sweep(sc, {"fibers.diameters.sd_um": [0.0, 0.8]}, tmp_path / "sw", n_workers=1, device="cpu",
                   filter={})
    rows = sorted(res.rows, key=lambda r: r["fibers.diameters.sd_um"])
    assert [r["status"] for r in rows] == ["done", "done"]
    assert rows[0]["fiber_diameter_sd_um"] == 0.0 and rows[1]["fiber_diameter_sd_um"] > 0.4
    assert rows[1]["fiber_diameter_rms_um"] > rows[0]["fiber_diameter_rms_um"]
    assert rows[1]["pressure_drop_Pa"] < rows[0]["pressure_drop_Pa"]
