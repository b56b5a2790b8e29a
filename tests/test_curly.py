"""Curly (epitrochoid) fibres (dissertation ch. 3): centreline, crossing stacking, self-contact."""

import math

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.errors import SimulationError
from warpfiber.mat import MatEngine
from warpfiber.mat.config import MatConfig
from warpfiber.mat.shapes import curve_length, epitrochoid
from warpfiber.mat.solver import ChainModel, MobileContactList

# a quarter-scale dissertation curl (R, r, a = 15, 2.5, 4 µm) keeps the test fibre at ~240 beads
CURLY = """
[scene]
kind = "mat"
seed = 2
[domain]
size_um = [60.0, 60.0]
[fibers]
diameter_um = 0.8
density_kg_m3 = 1145.0
basis_weight_gsm = 0.2
velocity_m_s = 5.0
shape = "curly"
spring_N_m_kg = 5e18
damping_N_s_m_kg = 8e6
[fibers.curl]
R_um = 15.0
r_um = 2.5
a_um = 4.0
"""


def test_epitrochoid_closed_form():
    # a = 0 is a circle of radius R + r; the curve closes after one turn for R/r = 6
    xy, arc = epitrochoid(60e-6, 10e-6, 0.0)
    assert arc[-1] == pytest.approx(2 * math.pi * 70e-6, rel=1e-6)
    xy, arc = epitrochoid(60e-6, 10e-6, 16e-6)
    np.testing.assert_allclose(xy[0], xy[-1], atol=1e-12)
    r = np.hypot(xy[:, 0], xy[:, 1])
    assert r.max() == pytest.approx(86e-6, rel=1e-6) and r.min() == pytest.approx(54e-6, rel=1e-6)
    assert curve_length(15e-6, 2.5e-6, 4e-6) == pytest.approx(curve_length(60e-6, 10e-6, 16e-6) / 4, rel=1e-9)


def test_crossings_are_stacked_one_diameter_apart():
    sc = wf.Scene.from_toml(CURLY)
    cfg = MatConfig.from_scene(sc)
    eng = MatEngine(cfg, "cpu")
    pts = eng.shape(cfg, np.random.default_rng(7))
    flat = pts.copy()
    flat[:, 2] = 0
    n = len(pts)
    i, j = np.triu_indices(n, 4)
    dflat = np.linalg.norm(flat[i] - flat[j], axis=1)
    assert dflat.min() < 0.5 * cfg.diameter  # the planar curl does cross itself
    d = np.linalg.norm(pts[i] - pts[j], axis=1)
    assert d.min() >= cfg.diameter  # after stacking, no two non-bonded beads closer than d
    assert np.all(np.abs(np.diff(pts[:, 2])) <= 0.25 * cfg.bead_spacing + 1e-15)  # gentle ramps


def _sampled_distance(p, q, a, b, n=201):
    """Distance of segments p–q and a–b from n samples on each: at least the true one, at most it
    plus half the longer segment / (n − 1)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.linalg.norm((p + s * (q - p))[:, None] - (a + s * (b - a))[None], axis=2).min()


@pytest.mark.parametrize("search", ["grid", "brute"])
@pytest.mark.parametrize("capsule_filter", [False, True], ids=["all-capsules", "capsule-filter"])
def test_mobile_contact_list_against_numpy_and_stale_check(search, capsule_filter, monkeypatch):
    """The device-built Verlet list (two random-walk chains in a periodic 20 µm box, one idle
    third chain) equals a numpy brute-force reference, grows instead of truncating, and a bead
    moving more than margin/2 relative to the others within a frame is an error. With the capsule
    filter an entry names exactly the capsules of the bead within contact distance + margin of the
    segment (sampled distances; pairs within the sampling error of the limit are not judged)."""
    wp = pytest.importorskip("warp")
    monkeypatch.setattr(MobileContactList, "capsule_filter", capsule_filter)
    rng = np.random.default_rng(1)
    chains = [np.cumsum(rng.normal(size=(60, 3)) * 0.6e-6, axis=0) + rng.uniform(0, 20e-6, 3) for _ in range(3)]
    r = 0.4e-6
    model = ChainModel.from_polylines(chains, [r] * 3, "cpu")
    lx = ly = 20e-6
    margin = 1e-6
    lst = MobileContactList(model, lx, ly, reach=2.4e-6, margin=margin, capacity=2, search=search)
    on = np.array([1, 1, 0], np.int32)
    pts = np.concatenate(chains)
    x_dev = wp.array(pts, dtype=wp.vec3d, device="cpu")
    lst.rebuild(x_dev, pts, wp.array(on, dtype=wp.int32, device="cpu"))
    cnt, nbr = lst.cnt.numpy(), lst.nbr.numpy()
    assert lst.capacity >= cnt.max() > 2  # grew instead of truncating
    first, last = model.first.numpy(), model.last.numpy()
    active = np.repeat(on, 60) != 0
    lim, judged, dropped = 2 * r + margin, 0, 0
    for a in range(len(pts)):
        ref = set()
        if active[a]:
            for b in range(len(pts)):
                d = pts[b] - pts[a]
                d[:2] -= np.array([lx, ly]) * np.round(d[:2] / np.array([lx, ly]))
                own = first[b] == first[a]
                if (active[b] and b < last[b] and np.linalg.norm(d) <= 3.4e-6
                        and (b < a - 3 or b > a + 2 or not own)):
                    ref.add(b)
        entries = nbr[a, :cnt[a]]
        assert list(entries) == sorted(entries)  # sorted: both search paths sum in the same order
        listed = dict(zip(entries // 4, entries % 4))
        if not capsule_filter:
            assert sorted(listed) == sorted(ref) and set(listed.values()) <= {3}
            continue
        assert set(listed) <= ref
        p0 = pts[a]
        for b in ref:
            s0 = p0 + (pts[b] - p0) - np.array([lx, ly, 0]) * np.round(np.r_[(pts[b] - p0)[:2] / [lx, ly], 0])
            s1 = s0 + pts[b + 1] - pts[b]
            for bit, other in ((1, a - 1), (2, a + 1)):
                if not first[a] <= other <= last[a]:
                    continue
                dist = _sampled_distance(pts[min(a, other)], pts[max(a, other)], s0, s1)
                err = 0.5 * max(np.linalg.norm(pts[other] - p0), np.linalg.norm(s1 - s0)) / 200
                kept = bool(listed.get(b, 0) & bit)
                if dist < lim:  # the true distance is at most the sampled one
                    assert kept, (a, b, bit)
                    judged += 1
                elif dist - err > lim:
                    assert not kept, (a, b, bit)
                    judged += 1
                    dropped += 1
    if capsule_filter:
        assert judged > 500 and dropped > 100  # the filter was exercised both ways
    pairs = {(a // 60, b // 240) for a in range(len(pts)) for b in nbr[a, :cnt[a]]}
    assert {(0, 1), (1, 0)} <= pairs and not any(2 in p for p in pairs)  # both ways; the idle chain never
    lst.check(pts + 5e-6, active)  # a rigid shift of everything is fine
    moved = pts.copy()
    moved[10] += 0.6e-6  # one bead moved more than margin/2 relative to the rest
    with pytest.raises(SimulationError, match="stale"):
        lst.check(moved, active)


def test_curly_fibre_lies_on_substrate_without_self_penetration():
    sc = wf.Scene.from_toml(CURLY)
    cfg = MatConfig.from_scene(sc)
    eng = MatEngine(cfg, "cpu")
    eng.deposit_one()
    x = eng.deposit.numpy()["x"]
    assert eng.n_unsettled == 0
    assert eng.deposit.max_overlap() <= 0.01  # includes the fibre against itself
    assert x[:, 2].min() == pytest.approx(cfg.radius, rel=1e-3)  # touches the substrate
    assert x[:, 2].max() <= cfg.radius + cfg.diameter * 1.1  # crossings stacked one diameter up, no more
    lengths = np.linalg.norm(np.diff(x, axis=0), axis=1)
    np.testing.assert_allclose(lengths, eng.model.rest1.numpy()[:-1], rtol=0.01)  # barely strained


def test_rest_test_ignores_the_kick_the_contacts_undo():
    """A curly fibre resting on itself and the substrate: each step the field pull gives its
    beads a velocity ~a·dt that the contacts take back, so at 4× the automatic step the speed at
    a frame's end stays above the rest speed for ever (it did, before the rest test measured
    the frame's displacement instead); the fibre must come to rest, at 4× the step as at 1×."""
    sc = wf.Scene.from_toml(CURLY).with_overrides({"solver.integrator": "implicit"})
    dt = MatConfig.from_scene(sc).dt
    for f in (1, 4):
        cfg = MatConfig.from_scene(sc.with_overrides({"solver.dt_s": f * dt}))
        eng = MatEngine(cfg, "cpu")
        eng.deposit_one()
        assert eng.n_unsettled == 0
        assert eng.settle_steps[0] * f * dt < 0.5 * cfg.max_settle_time
        assert eng.deposit.max_overlap() <= 0.01


def test_curly_length_validation():
    with pytest.raises(wf.BadInputError, match="one period"):
        MatConfig.from_scene(wf.Scene.from_toml(CURLY).with_overrides({"fibers.length_um": 500.0}))


def test_bundled_pcl_curly_mat_small():
    # two 150 µm arcs of the dissertation's curl (the full 774 µm curve costs ~90 s per fibre on a CPU)
    sc = wf.load_scene("pcl-curly-mat").with_overrides({"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.014})
    s = wf.run(sc, device="cpu").summary
    assert s["n_fibers"] == 2
    assert s["max_overlap_frac"] <= 0.01
    assert s["n_unsettled"] == 0
    assert s["svf"] * s["dimensionless_thickness"] == pytest.approx(1.0)
    assert s["thickness_max_um"] <= 4 * 0.8 + 0.4 + 1e-6  # two thin curls: at most a few diameters high


def _hairpin_solver(band, monkeypatch):
    """A chain folded into a hairpin whose legs (0.9 of a contact distance apart) touch 3–4 bonds along: an
    implicit solver with a mobile list that leaves out ``band`` own-chain segments (MobileContactList.band)."""
    from warpfiber.mat.deposit import Deposit
    from warpfiber.mat.solver import ChainSolver

    monkeypatch.setattr(MobileContactList, "band", band)
    r, l, z = 0.4e-6, 0.8e-6, 20e-6
    leg = [(k * l, 0.0, z) for k in range(6)]
    pts = np.array(leg + [(5.45 * l, 0.45 * l, z)] + [(x, 0.9 * l, z) for x, _, _ in leg[::-1]])
    model = ChainModel.from_polylines([pts], [r], "cpu")
    dep = Deposit(40e-6, 40e-6, 16, 4 * l, 2 * r, "cpu")
    mc = MobileContactList(model, 40e-6, 40e-6, reach=2 * l + 2 * r, margin=1e-6)
    sol = ChainSolver(model, dep, 5e18, 8e6, (0.0, 0.0, -9.3e4), 1.6e-9, mobile_contacts=mc, integrator="implicit")
    sol.set_escape_height(1.0)
    sol.state.assign(pts, np.zeros_like(pts))
    return sol


def test_the_left_out_band_is_checked_every_step_and_a_hairpin_reruns_the_frame(monkeypatch):
    """The mobile list leaves out a curl's own segments 3–4 bonds along (MobileContactList.band) and the
    contact kernel proves them out of reach at every step (kernels/contact.py band_clear): a hairpin whose legs
    touch within the band fails the proof, and the frame is run again with the band listed — the same
    positions, bit for bit, as a list that never left it out; a bundled-like curl never needs the rerun and
    gives the same mat (tests/test_frozen_list.py style: equal arrays)."""
    runs = {}
    for band in (0, 2):
        sol = _hairpin_solver(band, monkeypatch)
        for _ in range(3):
            sol.advance(20)
        runs[band] = (sol.state.x.numpy(), sol.band_reruns, sol.mobile_contacts.cnt.numpy().sum())
    (x0, reruns0, _), (x2, reruns2, _) = runs[0], runs[2]
    assert reruns0 == 0 and reruns2 == 3  # every frame: the legs stay in contact
    np.testing.assert_array_equal(x2, x0)
    legs = np.linalg.norm(x0[4] - x0[8])
    assert legs > 0.9 * 0.8e-6  # the contact pushed the legs apart (the band's contacts were applied)
    mats = {}
    for band in (0, 2):
        monkeypatch.setattr(MobileContactList, "band", band)
        eng = MatEngine(MatConfig.from_scene(wf.Scene.from_toml(CURLY).with_overrides({"fibers.basis_weight_gsm": 0.1})), "cpu")
        eng.run()
        mats[band] = eng
    assert mats[2].solver.band_reruns == 0 and mats[2].solver.steps == mats[0].solver.steps
    a, b = mats[0].deposit.numpy(), mats[2].deposit.numpy()
    for key in ("x", "next", "body"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
