"""jetspin-pvp (JETSPIN v1.21's example 3 in SI) under refinement of the insertion spacing Δ, with this
project's free top or JETSPIN's closure (issue 24 item 2): the first arrival and the steady stream's mean
speed and radius over the beads landed 22-32 ms after the start, beside JETSPIN's own log (200 µm).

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

# JETSPIN's example-3 log (shared/peers/jetspin/examples/input-3/log.txt), steady from 0.02 s on; first
# arrival as issue 24 reports it
JETSPIN = {"first_arrival_ms": 10.3, "first_speed_m_s": 21.7, "stream_speed_m_s": 20.93, "stream_radius_um": 3.889}
WINDOW = (0.022, 0.032)  # s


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
