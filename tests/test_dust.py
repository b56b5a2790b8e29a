"""Dust bodies and the ballistic (exact first contact) dust engine (dissertation ch. 5)."""

import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.dust import BallisticDust, DustConfig
from warpfiber.dust import spheres_by_body as bodies
from warpfiber.dust.bodies import build_body, random_rotations, union_volume

DUST = """
[scene]
kind = "dust"
seed = 3
[domain]
size_um = [80.0, 80.0]
[dust]
shape = "{shape}"
aspect_ratio = {ar}
legs = {legs}
mass_diameter_um = 6.0
density_kg_m3 = 1000.0
basis_weight_gsm = {w}
"""


def cfg_of(shape="brick", ar=2, legs=3, w=20.0):
    return DustConfig.from_scene(wf.Scene.from_toml(DUST.format(shape=shape, ar=ar, legs=legs, w=w)))


@pytest.mark.parametrize("shape,ar,legs,count", [
    ("sphere", 1, 3, 1), ("spherocylinder", 2, 3, 2), ("spherocylinder", 4, 3, 4),
    ("brick", 2, 3, 9), ("brick", 3, 3, 14), ("brick", 4, 3, 19),
    ("dandelion", 2, 3, 7), ("dandelion", 4, 3, 19), ("dandelion", 3, 2, 9),
])
def test_body_builders(shape, ar, legs, count):
    p = build_body(shape, ar, legs)
    assert len(p) == count
    np.testing.assert_allclose(p.mean(axis=0), 0, atol=1e-12)
    if count > 1:
        d = np.linalg.norm(p[:, None] - p[None], axis=2) + 2 * np.eye(count)
        nearest = d.min(axis=1)
        if shape == "brick":  # corners one d apart, centre spheres √3/2 from their cube's corners
            assert set(np.round(nearest, 6)) <= {1.0, round(math.sqrt(3) / 2, 6)}
        else:
            np.testing.assert_allclose(nearest, 1.0, atol=1e-12)  # every sphere touches a neighbour


def test_union_volume_against_monte_carlo():
    p = build_body("brick", 2)
    rng = np.random.default_rng(0)
    lo, hi = p.min(axis=0) - 0.5, p.max(axis=0) + 0.5
    q = rng.uniform(lo, hi, size=(400_000, 3))
    inside = np.zeros(len(q), bool)
    for c in p:
        inside |= np.sum((q - c) ** 2, axis=1) <= 0.25
    mc = inside.mean() * np.prod(hi - lo)
    exact = union_volume(p, 1.0)
    assert exact == pytest.approx(mc, rel=0.01)
    assert exact < 9 * math.pi / 6  # the centre sphere overlaps its corners


def test_rotations_are_isotropic():
    rot = random_rotations(np.random.default_rng(5), 20000)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", rot, rot)[:50], np.broadcast_to(np.eye(3), (50, 3, 3)),
                               atol=1e-12)
    axis = rot[:, :, 2]
    np.testing.assert_allclose(axis.mean(axis=0), 0, atol=0.02)
    np.testing.assert_allclose((axis ** 2).mean(axis=0), 1 / 3, atol=0.01)


def test_body_on_bare_substrate_touches_at_lowest_sphere():
    cfg = cfg_of("dandelion", 3)
    eng = BallisticDust(cfg, "cpu")
    rot = random_rotations(np.random.default_rng(1), 1)[0]
    eng.drop((40e-6, 40e-6), rot)
    z = eng.x.numpy()[: eng.n, 2]
    assert z.min() == pytest.approx(0.5 * cfg.diameter, rel=1e-12)


def test_sphere_on_sphere_closed_form_and_periodic_image():
    cfg = cfg_of("sphere", 1)
    eng = BallisticDust(cfg, "cpu")
    d = cfg.diameter
    eng.drop((40e-6, 40e-6), np.eye(3))
    h = 2e-6
    z = eng.drop((40e-6 + h, 40e-6), np.eye(3))
    assert z == pytest.approx(0.5 * d + math.sqrt(d * d - h * h), rel=1e-12)
    eng.drop((1e-6, 1e-6), np.eye(3))
    z = eng.drop((79.5e-6, 1e-6), np.eye(3))  # 1.5 µm away across the x boundary
    assert z == pytest.approx(0.5 * d + math.sqrt(d * d - (1.5e-6) ** 2), rel=1e-12)


def test_grid_matches_brute_force_and_nothing_interpenetrates():
    cfg = cfg_of("spherocylinder", 3, w=15.0)
    a, b = BallisticDust(cfg, "cpu", "grid"), BallisticDust(cfg, "cpu", "brute")
    a.REBUILD = b.REBUILD = 50  # exercise the grid and the recent-spheres loop together
    a.run()
    b.run()
    np.testing.assert_allclose(a.x.numpy()[: a.n], b.x.numpy()[: b.n], atol=1e-15)
    assert a.max_overlap() <= 1e-9
    # every body rests on something: its lowest sphere on the substrate or some sphere touching it
    x = a.x.numpy()[: a.n]
    body = a.body.numpy()[: a.n]
    d = cfg.diameter
    for k in range(a.n_bodies):
        mine = x[body == k]
        others = x[body != k]
        if mine[:, 2].min() <= 0.5 * d * (1 + 1e-9):
            continue
        dd = others[None] - mine[:, None]
        dd[..., :2] -= np.round(dd[..., :2] / cfg.lx) * cfg.lx
        assert np.linalg.norm(dd, axis=2).min() == pytest.approx(d, rel=1e-9)


@pytest.mark.parametrize("name", ["dust-spherocylinder", "dust-brick", "dust-dandelion"])
def test_bundled_dust_scenes_small(name):
    sc = wf.load_scene(name).with_overrides({"domain.size_um": [100.0, 100.0]})
    s = wf.run(sc, device="cpu").summary
    cfg = DustConfig.from_scene(sc)
    assert s["max_overlap_frac"] <= 1e-9
    assert s["svf"] * s["dimensionless_thickness"] == pytest.approx(1.0)
    assert abs(s["basis_weight_gsm"] - 40.0) <= 0.5 * cfg.density * cfg.body_volume / (cfg.lx * cfg.ly) * 1e3
    assert 0.01 < s["svf"] < 0.3  # a loose cake (first-contact sticking packs far below random close packing)


# ---------------------------------------------------------------- dynamic (time-stepped) mode

def dynamic_scene(w=6.0, flight=32, extra=None, size=60.0, shape="brick", seed=4):
    sc = wf.Scene.from_toml(DUST.format(shape=shape, ar=2, legs=3, w=w).replace("seed = 3", f"seed = {seed}")
                            .replace("[80.0, 80.0]", f"[{size}, {size}]"))
    return sc.with_overrides({"dust.mode": "dynamic", "solver.bodies_in_flight": flight, **(extra or {})})




def test_dynamic_matches_ballistic_body_by_body():
    """Same seed, same bodies in the same order: the time-stepped deposit is the exact one up to the
    contact discretization (a sphere moves 0.5 % of d_p per step), with 32 bodies in flight."""
    dyn = wf.run(dynamic_scene(), device="cpu")
    bal = wf.run(dynamic_scene().with_overrides({"dust.mode": "ballistic"}), device="cpu")
    d = 6e-6
    a, b = bodies(dyn), bodies(bal)
    assert a.shape == b.shape
    assert np.abs(a - b).max() < 0.05 * d
    assert dyn.summary["max_overlap_frac"] <= 0.01
    assert dyn.summary["thickness_um"] == pytest.approx(bal.summary["thickness_um"], rel=0.01)
    assert dyn.summary["steps"] > 0 and dyn.summary["dt_max_s"] <= 0.005 * d / 10.0 * (1 + 1e-9)


def test_dynamic_concurrency_does_not_change_the_deposit():
    one = wf.run(dynamic_scene(w=3.0, flight=1), device="cpu")
    many = wf.run(dynamic_scene(w=3.0, flight=64), device="cpu")
    assert many.summary["bodies_in_flight"] > 1 and one.summary["bodies_in_flight"] == 1
    assert np.abs(bodies(one) - bodies(many)).max() < 0.05 * 6e-6
    assert many.summary["steps"] < one.summary["steps"]  # bodies fall side by side


def test_dynamic_grid_matches_brute_force():
    g = wf.run(dynamic_scene(w=3.0), device="cpu")
    b = wf.run(dynamic_scene(w=3.0, extra={"solver.contact_search": "brute"}), device="cpu")
    np.testing.assert_allclose(bodies(g), bodies(b), atol=1e-9 * 6e-6)


def test_dynamic_body_rests_on_substrate_and_stiff_bonds_stay_stable():
    from warpfiber.dust.dynamic import DynamicDust

    # one dandelion on a bare substrate with the dissertation's bonds (3e20, 3e12): the automatic step
    # follows the stiffness (far below its printed 0.003 µs), the body lands at its lowest sphere
    sc = dynamic_scene(w=0.01, size=60.0, shape="dandelion",
                       extra={"dust.spring_N_m_kg": 3e20, "dust.damping_N_s_m_kg": 3e12, "dust.velocity_m_s": 500.0})
    cfg = DustConfig.from_scene(sc)
    eng = DynamicDust(cfg, "cpu", in_flight=1, check_every=2000)
    lam = 7 * 3e12 / 2 + math.sqrt((7 * 3e12 / 2) ** 2 + 7 * 3e20)
    assert eng.dt_stable == pytest.approx(0.5 * 2.5 / lam)
    eng.run()
    x = eng.frozen.x.numpy()[: eng.frozen.n]
    assert x[:, 2].min() == pytest.approx(0.5 * cfg.diameter, abs=1e-12)
    rest = np.linalg.norm(cfg.template[:, None] - cfg.template[None], axis=2)
    # the body fell rigidly (bonds unstretched), and only the landing correction moved a sphere
    dd = x[:, None] - x[None]
    dd[..., :2] -= np.round(dd[..., :2] / cfg.lx) * cfg.lx  # frozen centres are wrapped into the domain
    assert np.abs(np.linalg.norm(dd, axis=2) - rest).max() < 1e-4 * cfg.diameter


def test_dynamic_unstable_step_is_an_error_not_garbage():
    sc = dynamic_scene(w=1.0, extra={"dust.spring_N_m_kg": 1e20, "solver.dt_s": 1e-9})
    with pytest.raises(wf.SimulationError, match="NaN|overlapped"):
        wf.run(sc, device="cpu")
