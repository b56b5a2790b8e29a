"""Long runs that survive: checkpoints, --resume after a kill or Ctrl-C (bit-identical on the CPU)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import warpfiber as wf
from warpfiber.checkpoint import checkpoint_path, load_checkpoint
from warpfiber.cli import main

from conftest import TINY_MAT

MAT = wf.Scene.from_toml(TINY_MAT).with_overrides({"output.checkpoint_s": 0.0})
DUST = wf.Scene.from_toml("""
[scene]
kind = "dust"
seed = 7
[domain]
size_um = [80.0, 80.0]
[dust]
shape = "dandelion"
aspect_ratio = 3
basis_weight_gsm = 15.0
[output]
checkpoint_s = 0.0
""")
TIMING = {"wall_s", "engine_s", "resumed_from_checkpoint", "checkpoint_device"}


def same_result(a, b):
    for k in set(a.summary) | set(b.summary):
        if k not in TIMING:
            assert a.summary.get(k) == b.summary.get(k), k
    assert set(a.arrays) == set(b.arrays)
    for k in a.arrays:
        np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=k)


def interrupt_after(monkeypatch, cls, method, n):
    real = getattr(cls, method)
    calls = []

    def wrapped(self, *a, **kw):
        calls.append(1)
        if len(calls) > n:
            raise KeyboardInterrupt
        return real(self, *a, **kw)

    monkeypatch.setattr(cls, method, wrapped)


@pytest.mark.parametrize("kind", ["mat", "mat-concurrent", "mat-spacers", "mat-polydisperse", "dust", "dust-dynamic"])
def test_ctrl_c_keeps_a_checkpoint_and_resume_is_bit_identical(kind, tmp_path, monkeypatch):
    from warpfiber.dust import BallisticDust
    from warpfiber.dust.dynamic import DynamicDust
    from warpfiber.mat import MatEngine

    scene = {"mat": MAT, "dust": DUST, "mat-concurrent": MAT.with_overrides({"solver.fibers_in_flight": 3}),
             # a resumed run must see the spacers frozen before the boundary (their grid and reach)
             "mat-spacers": MAT.with_overrides({"spacers.diameter_um": 8.0, "spacers.basis_weight_gsm": 1.0}),
             # each slot's layout (bead count, radii, κ_s) is rebuilt from its fibre's index
             "mat-polydisperse": MAT.with_overrides({"fibers.diameter_um": {"values": [2.0, 4.0]},
                                                     "solver.fibers_in_flight": 2}),
             "dust-dynamic": DUST.with_overrides({"dust.mode": "dynamic", "dust.basis_weight_gsm": 5.0,
                                                  "solver.bodies_in_flight": 4})}[kind]
    ref = wf.run(scene, device="cpu")
    ckpt = tmp_path / "r.h5.ckpt"
    # mats: interrupted while placing the 7th fibre, i.e. after the 6th froze (one at a time) or
    # amid a refill of the slots (three in flight): a freeze after the last boundary is not saved
    cls, method, n = {"mat": (MatEngine, "place", 6), "mat-concurrent": (MatEngine, "place", 6),
                      "mat-spacers": (MatEngine, "place", 7), "mat-polydisperse": (MatEngine, "place", 6),
                      "dust": (BallisticDust, "drop_random", 20), "dust-dynamic": (DynamicDust, "advance", 12)}[kind]
    with monkeypatch.context() as m:
        interrupt_after(m, cls, method, n)
        with pytest.raises(KeyboardInterrupt):
            wf.run(scene, device="cpu", checkpoint=ckpt)
    assert ckpt.is_file()
    meta = load_checkpoint(ckpt, scene)[0]
    if kind == "mat":
        assert meta["n_bodies"] == n - 1 and meta["n_spawned"] == n  # the 6th was in flight at the boundary
    elif kind in ("mat-concurrent", "mat-polydisperse"):
        assert meta["n_spawned"] <= n and meta["n_bodies"] <= n - scene["solver"]["fibers_in_flight"]
    elif kind == "mat-spacers":
        assert meta["n_sp"] > 0 and meta["n_bodies"] == n - 1
    elif kind == "dust":
        assert meta["n_bodies"] == n  # the body in flight is lost, nothing before it
    else:
        assert meta["steps"] == n * scene["solver"]["check_every"]  # the frame in progress is lost
    res = wf.run(scene, device="cpu", checkpoint=ckpt, resume=True)
    assert res.summary["resumed_from_checkpoint"] is True
    same_result(res, ref)


def test_killed_run_resumes_from_the_command_line(tmp_path):
    """`kill -9` a running `warpfiber run`; the same command with --resume gives the same result."""
    toml = tmp_path / "s.toml"
    toml.write_text(MAT.to_toml())
    env = {**os.environ, "PYTHONPATH": str(Path(wf.__file__).parents[1])}
    ref_out = tmp_path / "ref.h5"
    assert main(["run", str(toml), "-o", str(ref_out), "--quiet", "--device", "cpu"]) == 0
    out = tmp_path / "r.h5"
    cmd = [sys.executable, "-m", "warpfiber", "run", str(toml), "-o", str(out), "--quiet", "--device", "cpu"]
    proc = subprocess.Popen(cmd, env=env, start_new_session=True)
    ckpt = checkpoint_path(out)
    t0 = time.time()
    seen = 0
    while time.time() - t0 < 120 and proc.poll() is None:
        if ckpt.is_file():
            seen += 1
            if seen > 3:  # a few fibres in
                break
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists() and ckpt.is_file(), "the run finished before it could be killed"
    assert main(["run", str(toml), "-o", str(out), "--quiet", "--device", "cpu", "--resume"]) == 0
    assert not ckpt.exists()  # removed once the result is saved
    same_result(wf.load_result(out), wf.load_result(ref_out))


def test_checkpoint_of_another_scene_is_refused(tmp_path, capsys):
    ckpt = tmp_path / "r.h5.ckpt"
    from warpfiber.mat import MatEngine

    with pytest.MonkeyPatch.context() as m:
        interrupt_after(m, MatEngine, "place", 2)
        with pytest.raises(KeyboardInterrupt):
            wf.run(MAT, device="cpu", checkpoint=ckpt)
    other = MAT.with_overrides({"scene.seed": 6})
    toml = tmp_path / "o.toml"
    toml.write_text(other.to_toml())
    assert main(["run", str(toml), "-o", str(tmp_path / "r.h5"), "--resume", "--quiet"]) == 2
    assert "different scene" in capsys.readouterr().err
    assert ckpt.is_file()  # nothing lost


def test_scene_too_big_for_memory_is_refused_up_front(capsys):
    from warpfiber.memory import BYTES_PER_BEAD, estimate_bytes

    big = wf.Scene.from_toml(TINY_MAT).with_overrides({"domain.size_um": [100000.0, 100000.0],
                                                         "fibers.diameter_um": 0.2})
    dev, _ = estimate_bytes(big)
    from warpfiber.mat.config import MatConfig

    cfg = MatConfig.from_scene(big)
    assert dev >= cfg.n_fibers * cfg.n_beads * BYTES_PER_BEAD  # the estimate counts every bead
    with pytest.raises(wf.BadInputError, match="GiB of cpu memory"):  # before allocating its 2.6e11 beads
        wf.run(big, device="cpu")


def test_jet_and_process_memory_is_estimated_and_checked():
    from warpfiber.device import init_warp
    from warpfiber.jet import JetBatch, JetConfig
    from warpfiber.memory import BYTES_PER_JET_SLOT, HOST_BYTES_PER_JET_SLOT, estimate_bytes

    jet = wf.load_scene("ps-jet").with_overrides({"jet.max_beads": 10_000_000})
    dev, host = estimate_bytes(jet)
    assert dev == 10_000_000 * BYTES_PER_JET_SLOT and host == 10_000_000 * HOST_BYTES_PER_JET_SLOT
    # what a batch allocates per slot, with each optional term (the bending with its GPU solver's buffers),
    # is within the estimate and not far under it (the snapshots' host share is not in the batch)
    C = 1024
    for over in ({}, {"jet.viscous_bending": True}, {"jet.probe_height_mm": 5.0, "jet.collect_ms": 1.0}):
        sc = wf.load_scene("ps-cone-jet").with_overrides({**over, "jet.max_beads": C})
        b = JetBatch([JetConfig.from_scene(sc)], "cpu", capacity=C, bending_solver="pcr")
        per_slot = sum(a.capacity for a in b.d.values() if a.size >= C // 2) / C  # (not the per-jet scalars)
        est_dev, est_host = (x / C for x in estimate_bytes(sc))
        assert 0.9 * est_dev < per_slot <= est_dev, over
        assert sum(a.nbytes for a in b.h.values()) / C <= est_host
    proc = wf.load_scene("ps-process")
    pd, ph = estimate_bytes(proc)
    from warpfiber.process import jet_scene_of

    jd, jh = estimate_bytes(jet_scene_of(proc))
    assert pd >= jd > 0 and ph > jh  # the jet's and the mat's
    free = init_warp().get_device("cpu").free_memory
    if not free or host < free:
        pytest.skip("this machine has the memory for a 1e7-bead jet")
    with pytest.raises(wf.BadInputError, match="jet.max_beads"):
        wf.run(jet, device="cpu")


def test_infeasible_explicit_step_is_refused_with_the_reason():
    """The dissertation's κ_d = 3e12 forces an explicit step of 5e-14 s: asked for explicitly, it is
    refused with the reason; the automatic integrator takes the implicit step instead."""
    from warpfiber.mat import MatConfig

    sc = wf.Scene.from_toml(TINY_MAT).with_overrides({"fibers.spring_N_m_kg": 3e20, "fibers.damping_N_s_m_kg": 3e12})
    with pytest.raises(wf.BadInputError, match="damping"):
        wf.run(sc.with_overrides({"solver.integrator": "symplectic"}), device="cpu")
    assert MatConfig.from_scene(sc).integrator == "implicit"


# hard cases on small domains: each runs stably (no NaN, the error word clean, no interpenetration
# beyond the 1 % tolerance, every fibre at rest) — the larger table is tools/stress.py (κ_s 3e20 on
# fibres is there only: stable, but 20+ min even at 60 µm)
HARD = {
    "fast-impact-50m_s": ("ps-mat", {"fibers.velocity_m_s": 50.0}),
    # the 3 µm case scaled to 0.1 µm at equal similarity groups (MatEngine.impact_hint): κ_s ∝ 1/d²,
    # κ_d and the field pull ∝ 1/d
    "thin-0.1um": ("ps-mat", {"fibers.diameter_um": 0.1, "domain.size_um": [3.0, 3.0], "fibers.spring_N_m_kg": 9e19,
                              "fibers.damping_N_s_m_kg": 3e9, "fibers.field_force_N_kg": 3.3e6,
                              "fibers.basis_weight_gsm": 0.03}),
    "thick-10um": ("ps-mat", {"fibers.diameter_um": 10.0, "domain.size_um": [120.0, 120.0],
                              "fibers.basis_weight_gsm": 6.0}),
    "spacers-10x": ("spacer-mat", {"spacers.diameter_um": 30.0, "spacers.basis_weight_gsm": 2.0,
                                   "fibers.basis_weight_gsm": 1.0, "fibers.spring_N_m_kg": 1e14,
                                   "domain.size_um": [150.0, 150.0]}),
}


@pytest.mark.parametrize("name", list(HARD))
def test_hard_mat_cases_run_stably(name):
    scene, ov = HARD[name]
    base = {"domain.size_um": [40.0, 40.0], "fibers.basis_weight_gsm": 1.0, "fibers.spring_N_m_kg": 1e17}
    if scene == "spacer-mat":
        base.pop("fibers.basis_weight_gsm")
    s = wf.run(wf.load_scene(scene).with_overrides({**base, **ov}), device="cpu").summary
    assert s["max_overlap_frac"] <= 0.01
    assert s["n_unsettled"] == 0
    assert np.isfinite(s["thickness_um"]) and s["thickness_um"] > 0


def test_soft_thin_fibre_rebound_is_explained():
    """0.1 µm fibres at the 3 µm fibres' constants rebound (high impact number, low damping, weak
    pull): the run stops (error word: a bead left the domain) and says why and what to change."""
    sc = wf.load_scene("ps-mat").with_overrides({"fibers.diameter_um": 0.1, "domain.size_um": [3.0, 3.0],
                                                 "fibers.spring_N_m_kg": 1e17, "fibers.basis_weight_gsm": 1.0})
    with pytest.raises(wf.SimulationError, match="similarity groups"):
        wf.run(sc, device="cpu")


def test_tall_dust_deposit():
    s = wf.run(wf.load_scene("dust-brick").with_overrides({"dust.basis_weight_gsm": 100.0,
                                                            "domain.size_um": [80.0, 80.0]}), device="cpu").summary
    assert s["max_overlap_frac"] <= 1e-9
    assert s["basis_weight_gsm"] == pytest.approx(100.0, rel=0.02)


def test_resumed_deposit_keeps_the_spacers_reach():
    """A checkpoint restored into a fresh engine holds the spacers' contact reach and grid, as the
    run that wrote it had them (without them a resumed fibre fell through every spacer frozen
    before the checkpoint until the next spacer was dropped)."""
    from warpfiber.mat import MatConfig, MatEngine

    scene = MAT.with_overrides({"spacers.diameter_um": 8.0, "spacers.basis_weight_gsm": 1.0})
    eng = MatEngine(MatConfig.from_scene(scene), "cpu")
    eng.release_spacers(3)
    arrays = eng.deposit.snapshot(eng.deposit.n, eng.deposit.n_sp)
    fresh = MatEngine(MatConfig.from_scene(scene), "cpu")
    fresh.deposit.restore(eng.deposit.n, eng.deposit.n_bodies, eng.deposit.n_sp, arrays)
    a, b = eng.deposit, fresh.deposit
    assert b.n_sp == a.n_sp == 3
    assert b.sp_query == a.sp_query > 0
    assert b.sp_query_dev.numpy()[0] == a.sp_query_dev.numpy()[0]
    np.testing.assert_array_equal(b.height_map_of(0, 3), a.height_map_of(0, 3))
