"""Where a mat step's time goes: graph replay vs each kernel vs host work, on one device.

    python tools/profile_mat.py [--scene ps-mat] [--device cuda:0] [--size-um 100] [--ks 1e17] [--pre 20]
                                [--out profile_mat.json]

Deposits ``--pre`` fibres of the scene (default ps-mat) (so the contact search has a deposit to search), places the
next fibre and then times, synchronized, on that fibre: ``advance(check_every)`` (one replayed
graph plus the frame's three readbacks), the same number of bare launches of each kernel of a step
(``integrate_chains``, ``project_contacts`` with the hash grid, and with the grid skipped so only
its substrate/spacer part runs), the readbacks alone, and a host profile (cProfile) of a whole fibre's
``deposit_fiber``. Prints a table (µs per step) and writes JSON.
"""

import argparse
import cProfile
import io
import json
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.mat import MatConfig, MatEngine  # noqa: E402
from warpfiber.kernels.contact import project_contacts


def timed(fn, n, wp, device):
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / n * 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="ps-mat")
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--size-um", type=float, default=100.0)
    ap.add_argument("--ks", type=float, default=None, help="κ_s (N/(m·kg); default: 1e17 for ps-mat, else the scene's)")
    ap.add_argument("--pre", type=int, default=20)
    ap.add_argument("--in-flight", type=int, default=1, help="fibres placed in flight together for the timing")
    ap.add_argument("--integrator", default=None, help="default: symplectic for ps-mat, else the scene's")
    ap.add_argument("--implicit-solver", default="auto", choices=("auto", "sweep", "pcr"))
    ap.add_argument("--out", default="profile_mat.json")
    a = ap.parse_args()
    import warp as wp


    ps = a.scene == "ps-mat"  # the profile of earlier sessions: explicit, κ_s 1e17
    over = {"domain.size_um": [a.size_um, a.size_um], "solver.fibers_in_flight": a.in_flight,
            "solver.implicit_solver": a.implicit_solver}
    if a.ks is not None or ps:
        over["fibers.spring_N_m_kg"] = a.ks if a.ks is not None else 1e17
    if a.integrator is not None or ps:
        over["solver.integrator"] = a.integrator or "symplectic"
    sc = wf.load_scene(a.scene).with_overrides(over)
    cfg = MatConfig.from_scene(sc)
    eng = MatEngine(cfg, a.device)
    for _ in range(a.pre):
        eng.deposit_one()
    s = eng.solver
    n = eng.step.frame_steps
    for slot in range(eng.slots):
        eng.place(slot, eng.shape(cfg, eng.rng))
    s.advance(n, cfg.dt)  # capture, at the base step (deposit_one may have left a grown one)
    rows = {"device": a.device, "n_beads": eng.model.n, "n_frozen": eng.deposit.n, "frame_steps": n,
            "in_flight": eng.slots, "integrator": cfg.integrator, "implicit_solver": s.implicit_solver}
    rows["advance_us_per_step"] = min(timed(lambda: s.advance(n), n, wp, a.device) for _ in range(3))

    m, st, t, d = s.model, s.state, s.stage, s.deposit

    def chain():
        for _ in range(n):
            s.chain_term()

    def contact():
        for _ in range(n):
            s.contact_term()

    def contact_nogrid():
        sc_ = s.mobile_contacts
        nbr, cnt = (sc_.nbr, sc_.cnt) if sc_ is not None else (s.no_nbr, s.no_cnt)
        zero = wp.zeros(1, dtype=wp.int32, device=a.device)
        per = s.beads_per_thread
        for _ in range(n):  # use_grid 0 with n_frozen 0: the substrate/spacer part alone
            wp.launch(project_contacts, (m.n + per - 1) // per,
                      inputs=[t.x, t.v, m.first, m.last, m.radius, d.view(zero), d.spheres_view(), s.no_list, 0, s.z_max,
                              s.friction, nbr, cnt, m.chain, s.chain_on, s.chain_seq, s.x_start, s.mu_x, per, m.n, 0],
                      outputs=[st.x, st.v, s.stats_pen, s.err, s.band_hit], device=a.device)

    def readback():
        for _ in range(3):
            float(s.stats_speed.numpy()[0])

    rows["launch_chain_us"] = min(timed(chain, n, wp, a.device) for _ in range(2))
    rows["launch_contact_grid_us"] = min(timed(contact, n, wp, a.device) for _ in range(2))
    rows["launch_contact_nogrid_us"] = min(timed(contact_nogrid, n, wp, a.device) for _ in range(2))
    rows["readbacks_us_per_frame"] = min(timed(readback, 1, wp, a.device) for _ in range(5))
    if s.mobile_contacts is not None:  # the mobile contact list, built once per frame
        mc = s.mobile_contacts
        rows["list_rebuild_us_per_frame"] = min(
            timed(lambda: mc.rebuild(st.x, st.x.numpy(), s.chain_on), 1, wp, a.device) for _ in range(3))
        rows["list_entries_per_bead"] = float(mc.cnt.numpy().mean())
    # candidates a bead sees: count with a host query of the frozen wrapped points
    w = d.w.numpy()[: d.n]
    x = st.x.numpy()
    q = x.copy()
    q[:, 0] %= d.lx
    q[:, 1] %= d.ly
    dd = w[None, :, :] - q[:, None, :]
    dd[..., 0] -= d.lx * (dd[..., 0] / d.lx).round()
    dd[..., 1] -= d.ly * (dd[..., 1] / d.ly).round()
    r2 = (dd * dd).sum(-1)
    rows["candidates_per_bead_in_radius"] = float((r2 <= d.query_radius**2).sum(1).mean())
    rows["frozen_in_27_cells_per_bead"] = float((abs(dd) <= 1.5 * d.cell).all(-1).sum(1).mean())
    eng.flight.on[:] = False  # drop the timed fibre, then profile a whole new one
    s.set_active(eng.flight.on)
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    eng.deposit_one()
    pr.disable()
    fibre_s = time.perf_counter() - t0
    rows["one_fibre_s"] = fibre_s
    rows["one_fibre_steps"] = eng.settle_steps[-1]
    rows["one_fibre_us_per_step"] = fibre_s / eng.settle_steps[-1] * 1e6
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
    rows["host_profile"] = buf.getvalue()
    for k, v in rows.items():
        if k != "host_profile":
            print(f"{k:34s} {v:.4g}" if isinstance(v, float) else f"{k:34s} {v}")
    print(rows["host_profile"])
    Path(a.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
