"""Filtration formulas (dissertation Eqs. 4.1–4.8) against hand evaluations, limits, validation, CLI.

Reference medium: d_f = 3 µm, α = 0.05, t = 75 µm, U = 0.1 m/s, d_p = 300 nm, air at 293.15 K
(μ = 1.81e-5 Pa·s, λ = 66.5 nm), particle density 1000 kg/m³. Intermediate values written out:
  Ku  = −ln(0.05)/2 − 0.75 + 0.05 − 0.05²/4 = 1.4978661 − 0.75 + 0.05 − 0.000625 = 0.7972411
  Kn  = 2 λ / d_p = 133 nm / 300 nm = 0.4433333
  C_c = 1 + 0.4433333 (1.257 + 0.4 exp(−1.1/0.4433333)) = 1 + 0.4433333 · 1.2904570 = 1.5721026
  D   = k_B T C_c / (3π μ d_p) = 1.380649e-23 · 293.15 · 1.5721026 / (3π · 1.81e-5 · 3e-7) = 1.2433206e-10 m²/s
  Pe  = U d_f / D = 0.1 · 3e-6 / 1.2433206e-10 = 2412.8934
  E_D = 2.9 · 0.7972411^(−1/3) · 2412.8934^(−2/3) + 0.62 / 2412.8934 = 0.0173851 + 0.0002570 = 0.0176420
  R   = 0.1;  E_R = 0.6 · 0.95 / 0.7972411 · 0.01 / 1.1 = 0.0064997
  Stk = 1000 · (3e-7)² · 1.5721026 · 0.1 / (18 · 1.81e-5 · 3e-6) = 0.0144761
  E_I = Stk³ / (Stk³ + 0.77 Stk² + 0.22) = 3.0336e-6 / 0.2201647 = 1.37786e-5
  E_Σ = 1 − (1 − 0.0176420)(1 − 0.0064997)(1 − 0.0000138) = 0.0240405
  P   = exp(−4 · 0.05 · 0.0240405 · 75e-6 / (π · 0.95 · 3e-6)) = exp(−0.0402754) = 0.9605249
  ΔP  = 16 μ U t α / (Ku d_f²) = 16 · 1.81e-5 · 0.1 · 75e-6 · 0.05 / (0.7972411 · 9e-12) = 15.13553 Pa
  Q   = −ln P / ΔP = 0.0402754 / 15.13553 = 0.00266099 1/Pa
"""

import json

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.cli import main
from warpfiber.errors import BadInputError
from warpfiber.filtration import Air, FiltrationModel, Media, filtration, parse_particles
from warpfiber.filtration import single_fiber as sf
from warpfiber.filtration.pressure_drop import pressure_drop

REF = Media(3e-6, 0.05, 75e-6)


def test_each_formula_against_hand_values():
    assert sf.kuwabara(0.05) == pytest.approx(0.7972411, rel=1e-6)
    cc = sf.cunningham(300e-9, 66.5e-9)
    assert cc == pytest.approx(1.5721026, rel=1e-6)
    d = sf.diffusion_coefficient(300e-9, cc, 293.15, 1.81e-5)
    assert d == pytest.approx(1.2433206e-10, rel=1e-6)
    assert sf.diffusion_stechkina(2412.8934, 0.7972411) == pytest.approx(0.0176420, rel=1e-5)
    assert sf.interception_lee_liu(0.1, 0.05, 0.7972411) == pytest.approx(0.0064997, rel=1e-4)
    assert sf.impaction_landahl_herrmann(0.0144761) == pytest.approx(1.37786e-5, rel=1e-4)


def test_whole_chain_against_hand_values():
    rep = filtration(REF, velocity_cm_s=10, particle_nm=[300])
    assert rep.mechanisms["E_sum"][0] == pytest.approx(0.0240405, rel=1e-5)
    assert rep.penetration[0] == pytest.approx(0.9605249, rel=1e-6)
    assert rep.pressure_drop == pytest.approx(15.13553, rel=1e-6)
    assert rep.figure_of_merit[0] == pytest.approx(0.00266099, rel=1e-5)


def test_pressure_drop_models():
    air = Air()
    # Davies: 64 μ U t α^1.5 (1 + 56 α³) / d_f² = 64·1.81e-5·0.1·75e-6·0.0111803·1.007/9e-12 = 10.86830 Pa
    assert pressure_drop("davies", REF, 0.1, air) == pytest.approx(10.86830, rel=1e-5)
    # the slip models fall back to their no-slip forms as λ → 0 and lower ΔP as Kn grows
    no_slip = Air(mean_free_path_m=1e-15)
    assert pressure_drop("pich", REF, 0.1, no_slip) == pytest.approx(pressure_drop("kuwabara", REF, 0.1, air), rel=1e-9)
    # KSF no-slip factor −ln α/2 − 0.52 + 0.64 α = 1.0098661 → ΔP = 15.13553 · 0.7972411 / 1.0098661
    assert pressure_drop("ksf", REF, 0.1, no_slip) == pytest.approx(15.13553 * 0.7972411 / 1.0098661, rel=1e-6)
    nano = Media(0.2e-6, 0.05, 10e-6)
    for m in ("pich", "ksf"):
        assert pressure_drop(m, nano, 0.1, air) < pressure_drop(m, nano, 0.1, no_slip)


@pytest.mark.parametrize("model", ["kuwabara", "davies", "pich", "ksf"])
def test_pressure_drop_linear_in_velocity_and_thickness(model):
    air = Air()
    p = pressure_drop(model, REF, 0.1, air)
    assert pressure_drop(model, REF, 0.3, air) == pytest.approx(3 * p, rel=1e-12)
    assert pressure_drop(model, Media(3e-6, 0.05, 150e-6), 0.1, air) == pytest.approx(2 * p, rel=1e-12)


def test_efficiency_limits():
    dp = [20, 300, 2000]
    assert np.all(filtration(Media(3e-6, 0.05, 0.0), particle_nm=dp).efficiency == 0.0)
    effs = [filtration(Media(3e-6, 0.05, t), particle_nm=dp).efficiency for t in (10e-6, 50e-6, 200e-6)]
    assert np.all(np.diff(np.array(effs), axis=0) > 0)
    # penetrations compose: two layers of t pass P(t)² (Eq. 4.1 is exponential in t)
    p1 = filtration(Media(3e-6, 0.05, 50e-6), particle_nm=dp).penetration
    p2 = filtration(Media(3e-6, 0.05, 100e-6), particle_nm=dp).penetration
    assert p2 == pytest.approx(p1 ** 2, rel=1e-12)


def test_mpps_is_the_efficiency_minimum():
    rep = filtration(REF, particle_nm="10:5000:400")
    k = int(np.argmin(rep.efficiency))
    assert rep.particle[k - 1] <= rep.mpps <= rep.particle[k + 1]
    # a coarse request still finds the same MPPS (searched on a fine grid)
    assert filtration(REF, particle_nm="10:5000:5").mpps == pytest.approx(rep.mpps, rel=1e-3)


def test_diffusion_guard():
    tiny = [2.0]  # nm: Pe < 10, where Eq. 4.3 exceeds 1
    raw = filtration(REF, particle_nm=tiny, model=FiltrationModel(diffusion_guard="none")).mechanisms["E_D"][0]
    assert raw > 1.0
    assert filtration(REF, particle_nm=tiny).mechanisms["E_D"][0] == 1.0


@pytest.mark.parametrize("bad", [
    lambda: Media(3e-6, 0.0, 75e-6), lambda: Media(3e-6, 1.0, 75e-6), lambda: Media(-3e-6, 0.05, 75e-6),
    lambda: Media(3e-6, 0.05, -1e-6), lambda: parse_particles("100:10"), lambda: parse_particles("a,b"),
    lambda: parse_particles([-5.0]), lambda: filtration(REF, velocity_cm_s=0),
    lambda: FiltrationModel(pressure_drop="darcy"), lambda: Air(viscosity_Pa_s=-1.0),
])
def test_bad_input_is_rejected(bad):
    with pytest.raises(BadInputError):
        bad()


def test_cli_from_result_file(small_mat_toml, tmp_path, capsys):
    res = wf.run(wf.Scene.from_toml(small_mat_toml), device="cpu")
    out = tmp_path / "m.h5"
    res.save(out)
    csv_path = tmp_path / "e.csv"
    assert main(["filter", str(out), "--particle-nm", "10:5000:30", "--csv", str(csv_path), "--json"]) == 0
    js = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    s = res.summary
    assert js["fiber_diameter_um"] == pytest.approx(s["fiber_diameter_um"])
    assert js["svf"] == pytest.approx(s["svf_fibers"])
    assert js["thickness_um"] == pytest.approx(s["thickness_um"])
    assert len(js["particle_nm"]) == len(js["efficiency"]) == len(js["figure_of_merit_per_Pa"]) == 30
    ref = filtration(Media(s["fiber_diameter_um"] * 1e-6, s["svf_fibers"], s["thickness_um"] * 1e-6),
                     particle_nm="10:5000:30")
    assert js["efficiency"] == pytest.approx(list(ref.efficiency), rel=1e-9)
    assert len(csv_path.read_text().splitlines()) == 31
    # caliper thickness keeps the fibre volume per area
    assert main(["filter", str(out), "--thickness", "caliper", "--json"]) == 0
    jc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert jc["svf"] * jc["thickness_um"] == pytest.approx(js["svf"] * js["thickness_um"], rel=1e-9)


def test_cli_bad_input_exits_2(capsys, tmp_path):
    assert main(["filter", "--fiber-diameter-um", "3", "--svf", "1.2", "--thickness-um", "75"]) == 2
    assert "svf" in capsys.readouterr().err
    assert main(["filter", "--fiber-diameter-um", "3"]) == 2
    assert main(["filter", str(tmp_path / "missing.h5")]) == 2
    assert main(["filter", "--fiber-diameter-um", "3", "--svf", "0.1", "--thickness-um", "75",
                 "--pressure-drop", "darcy"]) == 2
    err = capsys.readouterr().err
    assert "kuwabara" in err and "Traceback" not in err


def test_plot_written_atomically(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "eff.png"
    filtration(REF).plot(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["eff.png"]


def test_guard_caps_interception_beyond_its_range():
    # R = d_p/d_f = 1.67 at α = 0.14: Lee–Liu gives E_R > 1; the guard caps it, E_Σ stays in [0, 1]
    dense = Media(3e-6, 0.14, 50e-6)
    raw = filtration(dense, particle_nm=[5000], model=FiltrationModel(diffusion_guard="none")).mechanisms
    assert raw["E_R"][0] > 1.0 and raw["E_sum"][0] > 1.0
    m = filtration(dense, particle_nm=[5000]).mechanisms
    assert m["E_R"][0] == 1.0 and m["E_sum"][0] == 1.0


# --- polydisperse media (issue 29) -------------------------------------------------------------
def test_polydisperse_reduces_to_monodisperse_and_sums_by_length_fraction():
    import math

    from warpfiber.filtration import Air, FiltrationModel, Media, filtration, single_fiber_efficiencies
    from warpfiber.filtration.polydisperse import DiameterDistribution

    dp = [30, 100, 300, 1000, 3000]
    mono = filtration(Media(3e-6, 0.06, 80e-6), 10.0, dp)
    one = filtration(Media.polydisperse(DiameterDistribution.table([3e-6]), 0.06, 80e-6), 10.0, dp)
    assert np.array_equal(one.penetration, mono.penetration) and one.pressure_drop == mono.pressure_drop
    same = filtration(Media.polydisperse(DiameterDistribution.table([3e-6, 3e-6], [0.3, 0.7]), 0.06, 80e-6), 10.0, dp)
    assert np.allclose(same.penetration, mono.penetration, rtol=1e-12)
    # two diameters: ln P = −4αt/(π(1−α)) Σ f d E(d) / Σ f d², each E at its own diameter in the same α
    d, f, a, t = np.array([2e-6, 5e-6]), np.array([0.6, 0.4]), 0.06, 80e-6
    two = filtration(Media.polydisperse(DiameterDistribution.table(d, f), a, t), 10.0, dp)
    E = [single_fiber_efficiencies(Media(di, a, t), 0.1, np.array(dp) * 1e-9, Air(), FiltrationModel())["E_sum"]
         for di in d]
    lnP = -4 * a * t / (math.pi * (1 - a)) * (f[0] * d[0] * E[0] + f[1] * d[1] * E[1]) / np.dot(f, d**2)
    assert np.allclose(np.log(two.penetration), lnP, rtol=1e-12)
    # Kuwabara's drag per length does not depend on d: ΔP at the length-weighted RMS diameter
    rms = math.sqrt(np.dot(f, d**2))
    assert two.pressure_drop == pytest.approx(filtration(Media(rms, a, t), 10.0, dp).pressure_drop, rel=1e-12)
    # mass fractions are length fractions × d²
    by_mass = DiameterDistribution.table(d, f * d**2 / np.dot(f, d**2), by="mass")
    assert np.allclose(by_mass.fractions, f)


def test_diameter_sampling_statistics():
    from warpfiber.filtration.polydisperse import DiameterDistribution

    rng = np.random.default_rng(7)
    ln = DiameterDistribution.lognormal(3e-6, 0.9e-6)
    x = ln.sample(10_000, rng)
    # mean and sd within 3 standard errors of the sample statistics
    assert abs(x.mean() - 3e-6) < 3 * 0.9e-6 / 100
    assert abs(x.std() - 0.9e-6) < 0.05 * 0.9e-6
    assert np.sqrt(np.mean(x**2)) == pytest.approx(ln.rms, rel=0.01)
    tab = DiameterDistribution.table([2e-6, 4e-6], [0.25, 0.75])
    y = tab.sample(10_000, rng)
    assert abs((y == 2e-6).mean() - 0.25) < 3 * (0.25 * 0.75 / 1e4) ** 0.5
    d, f = ln.discretize(128)
    assert np.dot(f, d) == pytest.approx(3e-6, rel=1e-3)
    with pytest.raises(BadInputError):
        DiameterDistribution.lognormal(-1e-6, 1e-7)
    with pytest.raises(BadInputError):
        DiameterDistribution.table([2e-6, 3e-6], [1.0])


def test_filter_cli_polydisperse(capsys):
    import json

    from warpfiber.cli import main

    assert main(["filter", "--fiber-diameters-um", "2,4", "--fiber-length-fractions", "0.5,0.5", "--svf", "0.05",
                 "--thickness-um", "80", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fiber_diameters_um"] == [2.0, 4.0] and out["fiber_diameter_um"] == pytest.approx(10**0.5)
    assert main(["filter", "--fiber-diameter-lognormal-um", "3,1", "--svf", "0.05", "--thickness-um", "80"]) == 0
    for bad in (["--fiber-diameters-um", "2,x"], ["--fiber-diameters-um", "2,3", "--fiber-length-fractions", "1"],
                ["--fiber-diameter-lognormal-um", "3"], ["--fiber-length-fractions", "1,2"],
                ["--fiber-diameter-um", "3", "--fiber-diameters-um", "2,3"]):
        assert main(["filter", *bad, "--svf", "0.05", "--thickness-um", "80"]) == 2, bad
