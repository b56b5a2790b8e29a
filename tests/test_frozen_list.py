"""The frozen-neighbour list (kernels/frozen_list.py): a faster way to the contacts the hash-grid walk
finds, never a different result."""

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.mat import MatEngine
from warpfiber.mat.config import MatConfig
from warpfiber.mat.solver import FrozenContactList
from test_mat import BASE, line
from test_spacers import SPACER_MAT

CURLY = (BASE.replace("diameter_um = 3.0", "diameter_um = 0.8").replace("basis_weight_gsm = 3.0", "basis_weight_gsm = 0.1")
         .replace("spring_N_m_kg = 1e12", "spring_N_m_kg = 5e18").replace("damping_N_s_m_kg = 1e8", "damping_N_s_m_kg = 8e6")) + """
shape = "curly"
length_um = 150.0
[fibers.curl]
R_um = 30.0
r_um = 10.0
a_um = 16.0
"""


def run(text, overrides, margin, monkeypatch):
    monkeypatch.setattr(MatEngine, "frozen_list_margin", margin)
    sc = wf.Scene.from_toml(text).with_overrides(overrides)
    eng = MatEngine(MatConfig.from_scene(sc), "cpu")
    eng.run()
    return eng


@pytest.mark.parametrize("text, overrides", [
    (CURLY, {"domain.size_um": [40.0, 40.0]}),  # a curl meeting itself and the deposit, across the periodic edges
    (SPACER_MAT, {"fibers.basis_weight_gsm": 2.0}),  # straight fibres and spacers
    (BASE, {"solver.fibers_in_flight": 3, "fibers.basis_weight_gsm": 1.0}),  # fibres in flight together
], ids=["curly", "spacers", "in-flight"])
def test_the_list_gives_the_grid_walks_mat_bit_for_bit(text, overrides, monkeypatch):
    """No list (every bead walks the grid), the list built every frame with stale rows walking (``relist``
    off), and the default (built only when the deposit or the chains changed, stale rows built again in
    the step): the same mat bit for bit."""
    walk = run(text, overrides, 0.0, monkeypatch)
    listed = run(text, overrides, 0.5, monkeypatch)
    monkeypatch.setattr(FrozenContactList, "relist", False)
    every = run(text, overrides, 0.5, monkeypatch)
    assert walk.solver.frozen_contacts is None and listed.solver.frozen_contacts is not None
    assert walk.deposit.n > 150 and listed.solver.steps == walk.solver.steps == every.solver.steps
    a = walk.deposit.numpy()
    for other in (listed, every):
        b = other.deposit.numpy()
        for key in ("x", "next", "body", "sp_x", "hmap"):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    fl, fe = listed.solver.frozen_contacts, every.solver.frozen_contacts
    assert fl.cnt.numpy().max() > 0  # the lists were not empty
    # without relist every frame builds; with it most frames keep the rows (fibres freeze once in many frames)
    assert fe.skipped == 0 and fl.skipped > fl.builds > 0 and fl.builds + fl.skipped == fe.builds


@pytest.mark.parametrize("text, overrides", [
    (CURLY, {"domain.size_um": [40.0, 40.0]}),  # a curl meeting itself and the deposit
    (SPACER_MAT, {"fibers.basis_weight_gsm": 1.0}),  # straight fibres and spacers
    (BASE, {"solver.fibers_in_flight": 3, "fibers.basis_weight_gsm": 1.0}),  # idle slots among the beads
], ids=["curly", "spacers", "in-flight"])
def test_one_contact_thread_per_bead_gives_the_cpu_loops_mat_bit_for_bit(text, overrides, monkeypatch):
    """The contact kernel takes every bead in one thread on a CPU (``ChainSolver.beads_per_thread``: the
    per-thread entry paid once) and one bead a thread on a GPU: the same mat bit for bit either way, and
    the CPU default is the loop."""
    mats = {}
    for per in ("loop", 1, 7):  # 7: threads of several beads, the last one short
        sc = wf.Scene.from_toml(text).with_overrides(overrides)
        eng = MatEngine(MatConfig.from_scene(sc), "cpu")
        if per == "loop":
            assert eng.solver.beads_per_thread == eng.model.n
        else:
            eng.solver.beads_per_thread = per
        eng.run()
        mats[per] = eng
    ref = mats["loop"]
    assert ref.deposit.n > 100
    for per in (1, 7):
        assert mats[per].solver.steps == ref.solver.steps
        a, b = ref.deposit.numpy(), mats[per].deposit.numpy()
        for key in ("x", "next", "body", "sp_x"):
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{per}: {key}")


def cross(monkeypatch, x0, built_dx=0.0):
    """A fibre frozen on the substrate along x and a mobile one along y at x = ``x0`` (m) across it,
    4 % too low (in contact), the frozen list built with the mobile fibre ``built_dx`` (m) along x
    from where it lies. Returns (engine, contact(use_list) -> corrected positions, the grid walk's
    corrected positions, which beads the contact moved)."""
    monkeypatch.setattr(MatEngine, "frozen_list_margin", 0.5)
    sc = wf.Scene.from_toml(BASE)
    eng = MatEngine(MatConfig.from_scene(sc), "cpu")
    cfg = eng.cfg
    L = cfg.fiber_length
    eng.deposit_fiber(line(cfg, (x0 - L / 2, 30e-6, 0), (1, 0, 0)))
    s = eng.solver
    s.set_active([True])
    pts = line(cfg, (x0, 30e-6 - L / 2, cfg.radius + 0.96 * cfg.diameter), (0, 1, 0))
    s.n_frozen.fill_(eng.deposit.n)
    fc = s.frozen_contacts
    s.stage.x.assign(pts + np.array([built_dx, 0.0, 0.0]))
    fc.rebuild(s.stage.x, s.chain_on)
    assert fc.cnt.numpy().max() > 0
    s.stage.x.assign(pts)
    s.stage.v.zero_()

    def contact(use_list, fl=None):
        saved, s.frozen_contacts = s.frozen_contacts, ((fl or fc) if use_list else None)
        s.contact_term()
        s.frozen_contacts = saved
        return s.state.x.numpy().copy()

    ref = contact(False)
    moved = np.linalg.norm(ref - pts, axis=1) > 1e-3 * cfg.radius
    assert 0 < moved.sum() < len(pts)  # only the beads at the crossing are pushed out
    return eng, contact, ref, moved


@pytest.fixture
def crossing(monkeypatch):
    return cross(monkeypatch, 30e-6)


def test_a_bead_within_the_margin_reads_its_list(crossing):
    eng, contact, ref, moved = crossing
    fc = eng.solver.frozen_contacts
    np.testing.assert_array_equal(contact(True), ref)  # the list: the same corrections, bit for bit
    fc.cnt.zero_()  # an emptied list is read as it is: the crossing beads are then not pushed out
    got = contact(True)
    assert np.abs(got - ref)[moved].max() > 1e-3 * eng.cfg.radius


def rows(fc):
    """The list's rows as the host sees them: (entries as lists, counts, xb, xb_lo, xb_hi)."""
    nbr, cnt = fc.nbr.numpy(), fc.cnt.numpy()
    return ([list(nbr[i, :c]) for i, c in enumerate(cnt)], cnt.copy(), fc.xb.numpy().copy(), fc.xb_lo.numpy().copy(),
            fc.xb_hi.numpy().copy())


@pytest.mark.parametrize("relist", [False, True], ids=["walk", "relist"])
def test_a_bead_outside_the_margin_or_past_the_capacity_walks_the_grid_or_relists(crossing, relist, monkeypatch):
    """A bead whose row went stale walks the grid (``relist`` off) or builds its row again where it is and
    reads it (on); either way the same corrections as the grid walk's, bit for bit. With emptied rows
    read as they are the crossing's beads would stay where they are (the test above), so a stale row
    that were read would fail here; with ``relist`` the rebuilt rows are those a fresh build gives, and
    an overflowed row is not rebuilt in the step (it walks until the frame's build grows the list)."""
    eng, contact, ref, moved = crossing
    fc = eng.solver.frozen_contacts
    monkeypatch.setattr(fc, "relist", relist)
    s = eng.solver
    fresh = rows(fc)  # built where the beads are (the fixture's built_dx = 0)
    fc.cnt.zero_()
    for name in ("xb", "xb_lo", "xb_hi"):  # built "elsewhere": every bead and neighbour outside the margin
        a = getattr(fc, name).numpy()
        a[:, 2] += 1.01 * fc.margin
        getattr(fc, name).assign(a)
    np.testing.assert_array_equal(contact(True), ref)
    got = rows(fc)
    if relist:  # every bead rebuilt its row at the step's positions: a fresh build's rows
        assert got[0] == fresh[0]
        for a, b in zip(got[1:], fresh[1:]):
            np.testing.assert_array_equal(a, b)
    else:  # nothing written: the rows stay stale
        assert got[1].max() == 0 and np.all(got[2][:, 2] > fresh[2][:, 2])
    fc.rebuild(s.stage.x, s.chain_on)
    fc.cnt.fill_(fc.capacity + 1)  # every row "overflowed": read none, rebuild none
    np.testing.assert_array_equal(contact(True), ref)
    assert np.all(fc.cnt.numpy() == fc.capacity + 1)


@pytest.mark.parametrize("relist", [False, True], ids=["walk", "relist"])
def test_a_bead_whose_chain_neighbour_left_the_margin_walks_the_grid_or_relists(crossing, relist, monkeypatch):
    """The capsule filter holds only while both ends of a bead's capsules stayed within the margin:
    a bead within it whose neighbour is not (as its row recorded the neighbour: ``xb_lo``, ``xb_hi``)
    must walk the grid or build its row again (with emptied rows, reading them would leave the
    crossing's beads where they are)."""
    eng, contact, ref, moved = crossing
    fc = eng.solver.frozen_contacts
    monkeypatch.setattr(fc, "relist", relist)
    fc.cnt.zero_()
    xb = fc.xb.numpy()
    shift = xb.copy()
    shift[~moved, 2] += 1.01 * fc.margin  # built "elsewhere", all but the crossing's beads, which
    fc.xb.assign(shift)  # are within their margins, each run of them next to a bead that is not
    for name, step in (("xb_lo", -1), ("xb_hi", 1)):  # and as each row recorded its chain neighbours
        nb = np.clip(np.arange(len(xb)) + step, 0, len(xb) - 1)
        fc_a = getattr(fc, name).numpy()
        fc_a[~moved[nb], 2] += 1.01 * fc.margin
        getattr(fc, name).assign(fc_a)
    np.testing.assert_array_equal(contact(True), ref)
    assert (fc.cnt.numpy()[moved].max() > 0) == relist  # the crossing's beads rebuilt their rows, or walked


@pytest.mark.parametrize("text, overrides", [
    (CURLY, {"domain.size_um": [40.0, 40.0]}),  # a curl against itself and the deposit
    (BASE, {"solver.fibers_in_flight": 3, "fibers.basis_weight_gsm": 1.0}),  # fibres in flight together
], ids=["curly", "in-flight"])
def test_the_capsule_filters_give_the_same_mat_with_fewer_tests(text, overrides, monkeypatch):
    """Both lists name only the capsules that may touch (kernels/frozen_list.py, mobile_list.py):
    with the filters off (every capsule of every listed element tested) the mat is the same bit for
    bit, and the lists are longer."""
    from warpfiber.mat import solver as S
    counts = {}
    for on in (False, True):
        entries = {S.FrozenContactList: 0, S.MobileContactList: 0}
        for cls in entries:
            monkeypatch.setattr(cls, "capsule_filter", on)

            def spy(self, *args, _orig=cls.rebuild, _cls=cls, **kw):
                _orig(self, *args, **kw)
                entries[_cls] += int(self.cnt.numpy().sum())

            monkeypatch.setattr(cls, "rebuild", spy)
        eng = MatEngine(MatConfig.from_scene(wf.Scene.from_toml(text).with_overrides(overrides)), "cpu")
        eng.run()
        monkeypatch.undo()  # the next pass wraps the original rebuild again
        counts[on] = (eng, entries[S.FrozenContactList], entries[S.MobileContactList])
    (ref, f_all, m_all), (fast, f_cut, m_cut) = counts[False], counts[True]
    assert fast.solver.steps == ref.solver.steps and ref.deposit.n > 150
    a, b = ref.deposit.numpy(), fast.deposit.numpy()
    for key in ("x", "next", "body", "hmap"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert 0 < f_cut < 0.8 * f_all  # frozen entries the filter dropped
    if m_all:
        assert 0 < m_cut < 0.9 * m_all  # mobile entries too (a curl against itself; fibres in flight)


def test_a_bead_that_crossed_the_periodic_edge_walks_the_grid(monkeypatch):
    """Built at x = −0.1 r (the periodic cell left of the domain), read at +0.1 r: within the margin,
    but the list's images are the other cell's."""
    r = 1.5e-6
    eng, contact, ref, moved = cross(monkeypatch, 0.1 * r, built_dx=-0.2 * r)
    fc = eng.solver.frozen_contacts
    xb = fc.xb.numpy()
    assert np.all(np.floor(xb[:, 0] / eng.cfg.lx) == -1)
    before = rows(fc)
    fc.relist = False
    np.testing.assert_array_equal(contact(True), ref)  # walked the grid
    fc.relist = True
    np.testing.assert_array_equal(contact(True), ref)  # built the rows again in the bead's own cell
    relisted = rows(fc)
    # what the guard protects against: the list of the bead's own cell holds the same elements at
    # other images (entries 9 k + m), so the list built one cell over would misplace every contact
    s = eng.solver
    fc.rebuild(s.stage.x, s.chain_on)
    now = rows(fc)
    assert relisted[0] == now[0]
    for i in np.flatnonzero(moved):
        old, new = np.array(before[0][i]), np.array(now[0][i])
        assert sorted(old // 36) == sorted(new // 36) and sorted(old // 4 % 9) != sorted(new // 4 % 9)
    np.testing.assert_array_equal(contact(True), ref)


def test_the_list_grows_instead_of_truncating(crossing):
    eng, contact, ref, moved = crossing
    s = eng.solver
    most = int(s.frozen_contacts.cnt.numpy().max())
    small = FrozenContactList(s.model, eng.deposit, s.frozen_contacts.margin, capacity=max(1, most // 3))
    v = small.version
    small.rebuild(s.stage.x, s.chain_on)
    assert small.capacity >= most and small.version > v
    np.testing.assert_array_equal(contact(True, small), ref)


def test_the_mobile_list_margin_follows_the_last_frame_and_changes_nothing(monkeypatch):
    """A curl's mobile list sized each frame from the last frame's speed (``MatEngine.list_margin``)
    instead of an arriving fibre's ~3 d_f: smaller margins while it settles, the same mat bit for bit
    (the list only ever holds extra entries that do not touch; a bead that outran it would void the frame)."""
    from warpfiber.mat import solver as S
    margins = []
    orig = S.MobileContactList.rebuild

    def spy(self, x_dev, x, chain_on, margin=None, **kw):
        orig(self, x_dev, x, chain_on, margin, **kw)
        margins.append((self.margin, self.max_margin))

    monkeypatch.setattr(S.MobileContactList, "rebuild", spy)
    ov = {"domain.size_um": [40.0, 40.0]}
    monkeypatch.setattr(MatEngine, "adaptive_list_margin", False)
    fixed = run(CURLY, ov, 0.25, monkeypatch)
    assert all(m == top for m, top in margins)
    margins.clear()
    monkeypatch.setattr(MatEngine, "adaptive_list_margin", True)
    adaptive = run(CURLY, ov, 0.25, monkeypatch)
    m = np.array(margins)
    assert np.all(m[:, 0] <= m[:, 1]) and m[:, 0].min() < 0.15 * m[0, 1]  # settling: a tenth of the arrival's
    assert np.median(m[:, 0]) < 0.75 * m[0, 1]
    assert adaptive.n_rewinds == fixed.n_rewinds == 0 and adaptive.solver.steps == fixed.solver.steps
    a, b = fixed.deposit.numpy(), adaptive.deposit.numpy()
    for key in ("x", "next", "body"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
