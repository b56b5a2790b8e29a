"""Spacer spheres (dissertation ch. 4): exact first-contact drop, fibres over spacers, bookkeeping."""

import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.mat import MatEngine
from warpfiber.mat.config import MatConfig
from warpfiber.mat.deposit import Deposit
from test_mat import BASE, chain, line
from warpfiber.kernels.spheres import touch_height

SPACER_MAT = BASE + """
[spacers]
diameter_um = 12.0
density_kg_m3 = 1050.0
basis_weight_gsm = 1.5
"""


def engine(text=BASE, overrides=None):
    sc = wf.Scene.from_toml(text).with_overrides(overrides or {})
    return MatEngine(MatConfig.from_scene(sc), "cpu")


def touch_height_numpy(c, R, p0, p1, n=200001):
    """Brute-force oracle: highest centre height on the vertical through c within R of p0–p1."""
    s = np.linspace(0, 1, n)[:, None]
    p = p0 + s * (p1 - p0)
    h2 = (p[:, 0] - c[0]) ** 2 + (p[:, 1] - c[1]) ** 2
    ok = h2 <= R * R
    return (p[ok, 2] + np.sqrt(R * R - h2[ok])).max() if ok.any() else -1.0


def test_touch_height_against_sampling(wp):
    @wp.kernel
    def th(c: wp.array(dtype=wp.vec3d), R: wp.array(dtype=wp.float64), p0: wp.array(dtype=wp.vec3d),
           p1: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.float64)):
        i = wp.tid()
        out[i] = touch_height(c[i][0], c[i][1], R[i], p0[i], p1[i])

    rng = np.random.default_rng(4)
    n = 60
    c = np.c_[rng.uniform(-1, 1, (n, 2)), np.zeros(n)]
    p0 = rng.uniform(-1, 1, (n, 3))
    p1 = p0 + rng.uniform(-1, 1, (n, 3))
    p1[:5] = p0[:5]  # spheres
    p1[5:10, :2] = p0[5:10, :2]  # vertical segments
    R = rng.uniform(0.2, 1.0, n)
    arr = lambda a, t: wp.array(a, dtype=t, device="cpu")  # noqa: E731
    out = wp.zeros(n, dtype=wp.float64, device="cpu")
    wp.launch(th, n, inputs=[arr(c, wp.vec3d), arr(R, wp.float64), arr(p0, wp.vec3d), arr(p1, wp.vec3d)],
              outputs=[out], device="cpu")
    got = out.numpy()
    ref = np.array([touch_height_numpy(c[i], R[i], p0[i], p1[i]) for i in range(n)])
    hit = ref > -1
    assert hit.sum() > 20 and (~hit).sum() > 3
    np.testing.assert_allclose(got[hit], ref[hit], atol=1e-8)
    assert np.all(got[~hit] == -1.0)


def test_sphere_drops_onto_fibre_and_touches_it():
    eng = engine()
    cfg = eng.cfg
    eng.deposit_fiber(line(cfg, (5e-6, 30e-6, 0), (1, 0, 0)))
    rs, off = 5e-6, 3e-6  # lands 3 µm to the side of the fibre axis
    z = eng.deposit.drop_sphere(30e-6, 30e-6 + off, rs)
    f = chain(eng, 0)
    R = rs + cfg.radius
    assert z == pytest.approx(f[:, 2].mean() + math.sqrt(R * R - off * off), rel=1e-6)
    z2 = eng.deposit.drop_sphere(30e-6, 30e-6 + 20e-6, rs)  # misses: rests on the substrate
    assert z2 == pytest.approx(rs)
    z3 = eng.deposit.drop_sphere(30e-6 + 1e-6, 30e-6 + 20e-6, rs)  # on top of the last sphere
    assert z3 == pytest.approx(rs + math.sqrt((2 * rs) ** 2 - 1e-12), rel=1e-9)
    assert eng.deposit.max_overlap() <= 1e-6


def test_sphere_drop_sees_periodic_images():
    eng = engine()
    rs = 4e-6
    eng.deposit.drop_sphere(1e-6, 1e-6, rs)
    z = eng.deposit.drop_sphere(59e-6, 59e-6, rs)  # 2√2 µm away across the corner
    assert z == pytest.approx(rs + math.sqrt((2 * rs) ** 2 - 8e-12), rel=1e-9)


def test_fibre_bends_over_a_spacer():
    eng = engine()
    cfg = eng.cfg
    rs = 6e-6
    eng.deposit.drop_sphere(30e-6, 30e-6, rs)
    eng.deposit_fiber(line(cfg, (30e-6 - cfg.fiber_length / 2, 30e-6, 0), (1, 0, 0)))
    f = chain(eng, 0)
    top = f[:, 2].max()
    assert top == pytest.approx(2 * rs + cfg.radius, rel=0.02)  # draped over the sphere's top
    assert np.all(f[[0, -1], 2] < top - cfg.radius)  # both ends bent down by more than a radius
    d = np.linalg.norm(f - np.array([30e-6, 30e-6, rs]), axis=1).min()
    assert d >= (rs + cfg.radius) * (1 - 0.01)
    assert eng.deposit.max_overlap() <= 0.01


def test_sphere_grid_and_brute_force_contacts_agree(monkeypatch):
    """Fibres landing among many small spacers: the spacers' hash-grid path (periodic images
    included) gives the same mat as the loop over every sphere, the test oracle."""
    text = BASE + "[spacers]\ndiameter_um = 6.0\ndensity_kg_m3 = 1050.0\nbasis_weight_gsm = 2.0\n"
    res = {}
    for mode, grid_min in (("grid", 0), ("grid", 10), ("brute", 0)):
        sc = wf.Scene.from_toml(text).with_overrides({"solver.contact_search": mode, "domain.size_um": [40.0, 40.0],
                                                      "fibers.basis_weight_gsm": 2.0})
        monkeypatch.setattr(Deposit, "sphere_grid_min", grid_min)  # 0: the grid from the first sphere on
        r = wf.run(sc, device="cpu")
        res[mode, grid_min] = r["beads/position_m"]
        n_sp = r.summary["n_spacers"]
    # the loop up to sphere_grid_min spheres, the grid past them (here mid-run): the same mat again
    np.testing.assert_allclose(res["grid", 10], res["brute", 0], rtol=0, atol=1e-12)
    res = {"grid": res["grid", 0], "brute": res["brute", 0]}
    sp = res["grid"][-n_sp:]
    assert n_sp >= 20
    edge = np.minimum(sp[:, :2], 40e-6 - sp[:, :2]).min(axis=1)
    assert (edge < 6e-6).any()  # some spheres reach across the periodic boundary
    np.testing.assert_allclose(res["grid"], res["brute"], rtol=0, atol=1e-12)


def test_spacer_mat_bookkeeping():
    sc = wf.Scene.from_toml(SPACER_MAT)
    res = wf.run(sc, device="cpu")
    s = res.summary
    cfg = MatConfig.from_scene(sc)
    assert s["n_spacers"] == cfg.n_spacers > 0
    assert s["spacer_basis_weight_gsm"] == pytest.approx(s["n_spacers"] * cfg.spacer_mass / cfg.area * 1e3)
    assert abs(s["spacer_basis_weight_gsm"] - 1.5) <= 0.5 * cfg.spacer_mass / cfg.area * 1e3
    assert s["basis_weight_gsm"] == pytest.approx(s["fiber_basis_weight_gsm"] + s["spacer_basis_weight_gsm"])
    assert s["max_overlap_frac"] <= 0.01
    assert s["svf"] * s["dimensionless_thickness"] == pytest.approx(1.0)
    assert s["svf_fibers"] < s["svf"]
    # the SVF profile integrates to all the solid (segment cylinders as stored, plus whole spheres)
    dz = (res["profile/z_um"][1] - res["profile/z_um"][0]) * 1e-6
    sp = res["bodies/kind"][res["beads/body"]] == b"spacer"
    vol = np.pi * cfg.radius ** 2 * res["fibers/length_m"].sum() + (4 / 3 * np.pi * res["beads/radius_m"][sp] ** 3).sum()
    assert np.sum(res["profile/svf"]) * dz * cfg.area == pytest.approx(vol, rel=1e-9)
    kinds = res["bodies/kind"]
    assert list(kinds).count(b"spacer") == s["n_spacers"]
    assert len(res["beads/position_m"]) == s["n_beads"]


def test_bundled_spacer_mat_small():
    sc = wf.load_scene("spacer-mat").with_overrides({"domain.size_um": [70.0, 70.0],
                                                     "fibers.basis_weight_gsm": 3.0, "spacers.basis_weight_gsm": 2.0})
    s = wf.run(sc, device="cpu").summary
    assert s["n_spacers"] >= 1
    assert s["max_overlap_frac"] <= 0.01
    assert s["svf"] * s["dimensionless_thickness"] == pytest.approx(1.0)
    assert s["thickness_max_um"] >= 20.0 * (1 - 1e-6)  # a spacer's top, at least
    assert s["n_unsettled"] == 0


def test_spacers_too_large_for_the_contact_reach_is_a_clear_error():
    """A spacer under half the domain whose contact reach (fibre reach + its radius) is not: exit-2
    error naming spacers.diameter_um, before anything runs."""
    sc = wf.Scene.from_toml(SPACER_MAT).with_overrides({"domain.size_um": [30.0, 30.0], "spacers.diameter_um": 14.0,
                                                        "spacers.basis_weight_gsm": 20.0})
    with pytest.raises(wf.BadInputError, match="contact reach") as e:
        MatConfig.from_scene(sc)
    assert e.value.key == "spacers.diameter_um"


def test_too_few_spacers_for_the_domain_is_a_clear_error():
    sc = wf.Scene.from_toml(SPACER_MAT).with_overrides({"spacers.diameter_um": 25.0, "spacers.basis_weight_gsm": 0.5})
    with pytest.raises(wf.BadInputError, match="domain of at least"):
        MatConfig.from_scene(sc)
