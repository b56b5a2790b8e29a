"""jetspin-pvp (JETSPIN v1.21's example 3 in SI) under refinement of the insertion spacing Δ, with this
project's free top or JETSPIN's closure (issue 24 item 2): the first arrival and the steady stream's mean
speed and radius over the beads landed 22-32 ms after the start, beside JETSPIN v1.21 run at 200 µm
(tools/jetspin_peer.py runs it at every spacing), and the leading bead's travel at the times tools/jetspin_peer.py
reports it.

    python tools/jet_jetspin.py [--closure jetspin|free] [--spacings 200 100 50] [--set KEY=VALUE ...]
        [--window MS MS] [-o out.jsonl]

``--set`` changes the case (e.g. ``jet.charge_density_C_L=0.00727``, the charge bound: docs/jet.md, "Within
the charge bound"); ``--window`` the steady stream's window (ms after the start).

One JSON line per spacing (printed and appended to -o); one CPU core per process.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import jetspin_peer  # noqa: E402  (the peer's tip times)

# JETSPIN v1.21, serial, on example 3 at its 200 µm (tools/jetspin_peer.py, run on this project's development
# machine 2026-12-24; docs/data/jetspin_peer_cpu_2026-12-24.jsonl): the leading bead at the collector at 10.33 ms,
# the first removed bead's speed, and the mass-flux-weighted stream of the 22-32 ms prints. Issue 24's first-arrival
# figures (10.3 ms, 21.7 m/s) are these.
JETSPIN = {"first_arrival_ms": 10.327, "first_speed_m_s": 21.699, "stream_speed_m_s": 19.833, "stream_radius_um": 3.442}
# The log shipped with the example (shared/peers/jetspin/examples/input-3/log.txt: v1.20 on 24 MPI ranks), steady
# from 0.02 s on; the serial v1.21 run above differs from it by -5.2 % in speed and -11.5 % in radius (150 beads in
# flight there, 112 here)
JETSPIN_SHIPPED_LOG = {"stream_speed_m_s": 20.93, "stream_radius_um": 3.889}
# Its start-up (the same build, example 3 to 0.2 ms printed every 2 µs; docs/data/jetspin_startup_cpu_2026-12-24.json):
# the one free bead, pushed off the nozzle's charge, passes 1.5 Δ (where the first new bead is placed) at 63.2 µs
# and 2 Δ (where that bead is released) at 93.0 µs
JETSPIN_STARTUP = {"first_insertion_us": 63.2, "first_release_us": 93.0}
WINDOW = (0.022, 0.032)  # s


def tip_travel(scene, times_ms=jetspin_peer.TIP_MS) -> dict:
    """The leading bead's distance from the nozzle (cm) at ``times_ms``, interpolated between frames (JETSPIN's
    printed ``x``, tools/jetspin_peer.py), from a run of ``scene`` to the last of them."""
    from warpfiber.jet import JetBatch, JetConfig

    cfg = JetConfig.from_scene(scene)
    rec = [(0.0, max(cfg.initial_length, cfg.insert_length))]  # the column hanging at t = 0

    class Tip:
        def before_host(self, b, ended):
            pass

        def after_host(self, b, ended):
            n = int(b.n[0])
            rec.append((float(b.t[0]), cfg.distance - float(b.d["x"].numpy()[0, :n, 2].min())))

    b = JetBatch([cfg], "cpu")
    b.observers.append(Tip())
    b.run_until(max(times_ms) * 1e-3)
    t, z = np.array(rec).T
    return {f"{tm:g}": float(np.interp(tm * 1e-3, t, z) * 100) for tm in times_ms}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--closure", default="jetspin", choices=("jetspin", "free"))
    ap.add_argument("--spacings", type=float, nargs="*", default=[200.0, 100.0, 50.0], help="µm")
    ap.add_argument("--set", nargs="*", default=[], help="scene overrides, values as TOML (like the CLI's --set)")
    ap.add_argument("--window", type=float, nargs=2, default=[1e3 * w for w in WINDOW], help="ms")
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    window = (1e-3 * a.window[0], 1e-3 * a.window[1])
    base = wf.load_scene("jetspin-pvp").with_overrides({"jet.top_closure": a.closure,
                                                        "jet.collect_ms": a.window[1]})
    if a.set:
        base = base.with_overrides(list(a.set))
    for d in a.spacings:
        sc = base.with_overrides({"jet.insert_length_um": d, "jet.initial_length_um": max(d, 200.0)})
        t0 = time.perf_counter()
        row = {"closure": a.closure, "spacing_um": d, "set": list(a.set), "window_ms": list(a.window)}
        try:
            res = wf.run(sc, device="cpu")
            s = res.summary
            t = res["jet/deposits/time_s"]
            v = np.linalg.norm(res["jet/deposits/velocity_m_s"], axis=1)
            r = res["jet/deposits/radius_m"]
            m = (t >= window[0]) & (t < window[1])
            row.update({"first_arrival_ms": s["flight_time_ms"], "first_speed_m_s": s["deposition_velocity_m_s"],
                        "stream_n": int(m.sum()), "stream_speed_m_s": float(v[m].mean()),
                        "stream_radius_um": float(r[m].mean() * 1e6), "n_inserted": s["n_inserted"],
                        "n_beads_max": s["n_beads_max"], "feed_ratio": s["feed_ratio"],
                        "simulated_ms": s["simulated_ms"]})
            row["vs_jetspin"] = {k: row[k] / JETSPIN[k] - 1 for k in JETSPIN}
            row["wall_s"] = round(time.perf_counter() - t0, 1)  # the run alone, not the tip's second run below
            t1 = time.perf_counter()
            row["tip_cm"] = tip_travel(sc)  # (a second run to 8 ms: wf.run takes no frame observers)
            row["tip_wall_s"] = round(time.perf_counter() - t1, 1)
            # with jet.probe_height_mm: the fluid-weighted stream through the plane (docs/jet.md, "The stream above
            # the collector"), from the leading bead's landing on
            row.update({k: s[k] for k in ("probe_speed_m_s", "probe_diameter_um", "probe_mass_ratio",
                                          "probe_stream_crossings") if k in s})
        except wf.WarpfiberError as e:
            row["error"] = str(e)[:300]
            row["wall_s"] = round(time.perf_counter() - t0, 1)
        print(json.dumps(row), flush=True)
        if a.out:
            with open(a.out, "a") as fh:
                fh.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
