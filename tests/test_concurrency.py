"""Several fibres in flight at once (solver.fibers_in_flight): they meet through the mobile
contact list, never interpenetrate, the bookkeeping stays exact, spacers wait for a clear column."""

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.mat import MatEngine
from warpfiber.mat.config import MatConfig

from test_mat import BASE, capsule_gaps, chain, line
from warpfiber.kernels.contact import mobile_share


def engine(overrides):
    sc = wf.Scene.from_toml(BASE).with_overrides(overrides)
    return MatEngine(MatConfig.from_scene(sc), "cpu")


def settle_all(eng):
    while eng.flight.on.any():
        eng.frame()
        eng.freeze_settled()


def test_crossing_fibres_in_flight_together_stack_without_penetrating():
    """Two fibres released together across each other: the second is placed above the first (the
    placement sees fibres in flight), they meet in the air and settle as a crossing."""
    eng = engine({"solver.fibers_in_flight": 2})
    cfg = eng.cfg
    L, d = cfg.fiber_length, cfg.diameter
    eng.place(0, line(cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))
    eng.place(1, line(cfg, (30e-6, 30e-6 - L / 2, 0), (0, 1, 0)))
    x = eng.solver.state.x.numpy()
    assert x[cfg.n_beads:, 2].min() >= x[:cfg.n_beads, 2].max() + d  # placed above the one in flight
    settle_all(eng)
    assert eng.deposit.n_bodies == 2 and eng.n_unsettled == 0
    a, b = chain(eng, 0), chain(eng, 1)
    lower, upper = (a, b) if a[:, 2].max() < b[:, 2].max() else (b, a)
    gap = capsule_gaps(lower, upper)
    assert d * (1 - 0.01) <= gap <= d * 1.01  # touching, not penetrating
    assert upper[:, 2].max() == pytest.approx(cfg.radius + d, rel=0.02)  # resting on the lower one
    np.testing.assert_allclose(lower[:, 2], cfg.radius, rtol=1e-3)  # which lies flat on the substrate
    assert eng.deposit.max_overlap() <= 0.01


def test_a_stale_frame_is_rewound_and_run_again_shorter():
    """A frame whose contact list went stale is void: ``rewind`` restores the frame's start bit for
    bit, and the engine runs it again at the base step over half the time. With the list's
    margin cut to a tenth the crossing of the test above still settles without penetrating."""
    eng = engine({"solver.fibers_in_flight": 2})
    cfg = eng.cfg
    L = cfg.fiber_length
    eng.place(0, line(cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))
    eng.place(1, line(cfg, (30e-6, 30e-6 - L / 2, 0), (0, 1, 0)))
    s = eng.solver
    x0, v0, steps = s.state.x.numpy().copy(), s.state.v.numpy().copy(), s.steps
    s.advance(eng.step.frame_steps, cfg.dt)
    assert not np.array_equal(s.state.x.numpy(), x0)
    s.rewind(eng.step.frame_steps)
    np.testing.assert_array_equal(s.state.x.numpy(), x0)
    np.testing.assert_array_equal(s.state.v.numpy(), v0)
    assert s.steps == steps
    s.mobile_contacts.max_margin *= 0.1  # the arrival at v now outruns it within a full frame
    settle_all(eng)
    assert eng.n_rewinds > 0 and eng.n_unsettled == 0
    gap = capsule_gaps(chain(eng, 0), chain(eng, 1))
    assert gap >= cfg.diameter * (1 - 0.01)
    assert eng.deposit.max_overlap() <= 0.01


def test_domain_too_small_for_fibres_in_flight_is_a_clear_error():
    sc = wf.Scene.from_toml(BASE).with_overrides({"domain.size_um": [50.0, 50.0], "fibers.diameter_um": 6.0,
                                                  "solver.fibers_in_flight": 8})
    with pytest.raises(wf.BadInputError, match=r"domain.size_um.*too small for fibres in flight.*at least \d+ µm"):
        wf.run(sc, device="cpu")


def test_concurrent_mat_bookkeeping_and_no_overlap():
    """A mat with 4 fibres in flight: every fibre deposited once, the basis weight exact, no solid
    overlap, the same result for the same seed."""
    # 1.5 g/m² (13 fibres: four generations of up to 4 in flight, the later ones landing on the earlier) keeps
    # both runs of the suite's slowest test to ~100 s on a CI core
    sc = wf.Scene.from_toml(BASE).with_overrides({"solver.fibers_in_flight": 4, "fibers.basis_weight_gsm": 1.5})
    r1 = wf.run(sc, device="cpu")
    s = r1.summary
    cfg = MatConfig.from_scene(sc)
    assert s["n_fibers"] == cfg.n_fibers and s["n_unsettled"] == 0
    assert s["basis_weight_gsm"] == pytest.approx(cfg.n_fibers * cfg.fiber_mass / cfg.area * 1e3, rel=1e-12)
    assert s["max_overlap_frac"] <= 0.01
    assert s["fibers_in_flight"] == 4
    body = r1.arrays["beads/body"]
    assert np.array_equal(np.bincount(body), np.full(cfg.n_fibers, cfg.n_beads))
    r2 = wf.run(sc, device="cpu")
    np.testing.assert_array_equal(r1.arrays["beads/position_m"], r2.arrays["beads/position_m"])


def test_spacer_waits_while_a_fibre_is_in_flight_over_its_column():
    eng = engine({"solver.fibers_in_flight": 2, "spacers.diameter_um": 8.0, "spacers.basis_weight_gsm": 1.0})
    cfg = eng.cfg
    L = cfg.fiber_length
    eng.place(0, line(cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))
    eng.pending.append((30e-6, 31e-6))  # under the fibre
    eng.release_spacers(1)
    assert eng.deposit.n_sp == 0 and len(eng.pending) == 1  # column busy: it waits
    settle_all(eng)
    eng.release_spacers(1)
    assert eng.deposit.n_sp == 1 and not eng.pending
    z = eng.deposit.sp_x.numpy()[0, 2]
    r = 0.5 * cfg.spacer_diameter
    top = chain(eng, 0)[:, 2].max() + cfg.radius
    assert z > top  # it fell onto the fibre, not through it
    assert eng.deposit.max_overlap() <= 0.01


def test_who_yields_between_fibres_in_flight():
    """mobile_share: a younger fibre on top of an older one takes the whole correction and the
    older none (serial order); an older one that came down onto a younger one shares it ½–½; a
    curl against itself ½."""
    wp = pytest.importorskip("warp")

    @wp.kernel
    def shares(x: wp.array(dtype=wp.vec3d), first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32),
               chain: wp.array(dtype=wp.int32), seq: wp.array(dtype=wp.int32), ij: wp.array(dtype=wp.vec2i),
               out: wp.array(dtype=wp.float64)):
        t = wp.tid()
        i = ij[t][0]
        out[t] = mobile_share(i, ij[t][1], x, first[i], last[i], chain, seq)

    # chain 0 (beads 0-2) at z = 0, chain 1 (beads 3-5) at z = 1: chain 1 lies on top of chain 0
    x = np.zeros((6, 3))
    x[3:, 2] = 1.0
    first, last, chain = [0, 0, 0, 3, 3, 3], [2, 2, 2, 5, 5, 5], [0, 0, 0, 1, 1, 1]
    pairs = [(4, 0), (1, 3), (0, 1)]  # top bead vs bottom segment, bottom bead vs top segment, own chain
    a = lambda v, t: wp.array(np.asarray(v), dtype=t, device="cpu")  # noqa: E731
    out = wp.zeros(3, dtype=wp.float64, device="cpu")
    res = {}
    for name, seq in (("top is younger", [0, 1]), ("top is older", [1, 0])):
        wp.launch(shares, 3, inputs=[a(x, wp.vec3d), a(first, wp.int32), a(last, wp.int32), a(chain, wp.int32),
                                     a(seq, wp.int32), a(pairs, wp.vec2i)], outputs=[out], device="cpu")
        res[name] = out.numpy().tolist()
    assert res["top is younger"] == [1.0, 0.0, 0.5]  # serial order: the older one below ignores it
    assert res["top is older"] == [0.5, 0.5, 0.5]  # out of order: both yield


def test_older_fibre_coming_down_onto_a_younger_one_does_not_pin_it():
    """Out of serial order: an older fibre in flight above a younger one (it came down beside it).
    If the older ignored the younger, it would press it into the substrate and the run would stop
    with a penetration; it yields half, so they end as a crossing with no overlap."""
    eng = engine({"solver.fibers_in_flight": 2})
    cfg = eng.cfg
    L, d = cfg.fiber_length, cfg.diameter
    eng.place(0, line(cfg, (30e-6 - L / 2, 30e-6, 0), (1, 0, 0)))  # lower
    eng.place(1, line(cfg, (30e-6, 30e-6 - L / 2, 0), (0, 1, 0)))  # above it
    eng.flight.seq[:] = [1, 0]  # the upper one is the older
    eng.solver.set_active(eng.flight.on, eng.flight.seq)
    settle_all(eng)
    a, b = chain(eng, 0), chain(eng, 1)
    lower, upper = (a, b) if a[:, 2].max() < b[:, 2].max() else (b, a)
    assert d * (1 - 0.01) <= capsule_gaps(lower, upper) <= d * 1.01
    assert upper[:, 2].max() == pytest.approx(cfg.radius + d, rel=0.02)
    assert eng.deposit.max_overlap() <= 0.01


def test_four_in_flight_give_the_serial_statistics():
    """Over seeds, 4 fibres in flight give the serial mat's thickness (each seed one sample of a chaotic
    deposit: ±6 % here). The first concurrent version, where both fibres yielded, was 18 % thin
    (docs/performance.md); the bound is 3 standard errors of the paired ratio."""
    from warpfiber.bench import MAT, _small_mat

    L, w = _small_mat(True)
    sc = wf.Scene.from_toml(MAT.format(L=L, w=w, ks=2e19, safety=0.5, search="grid", integ="implicit", grow=1))
    ratio = []
    for seed in range(1, 7):
        t = [wf.run(sc.with_overrides({"scene.seed": seed, "solver.fibers_in_flight": k}), device="cpu")
             .summary["thickness_um"] for k in (1, 4)]
        ratio.append(t[1] / t[0] - 1.0)
    r = np.array(ratio)
    assert abs(r.mean()) < max(3 * r.std(ddof=1) / np.sqrt(len(r)), 0.01) and abs(r.mean()) < 0.05
