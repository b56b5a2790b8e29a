"""When a jet's landed stream is steady (docs/jet.md, "The steady stream"): run a jet scene with a long
``jet.collect_ms`` and cut its landings into windows after the first landing. Per window: the share of the landed
fluid that hung at t = 0 (the start-up column), the fluid fed after t = 0 over what the nozzle gave in the window's
time (1 for a steady stream), and the medians of the landing speed, wet radius and polymer fraction. Prints a table
and appends one JSON line a run to ``--out``.

    python tools/jet_windows.py [--scene ps-jet] [--collect-ms 20] [--edges 0 0.5 2 5 10 15 20]
        [--set KEY=VALUE ...] [--device cpu] [--out rows.jsonl]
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
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402
from warpfiber.scene import parse_sets  # noqa: E402


def windows(lg, edges_ms) -> list[dict]:
    """The landings of ``lg`` (a finished JetLog) in windows [edges[i], edges[i+1]) ms after the first landing."""
    t = (np.array(lg.landed_t) - lg.first_land["t"]) * 1e3
    a, cp = np.array(lg.landed_a), np.array(lg.landed_cp)
    v = np.linalg.norm(np.array(lg.landed_v), axis=1)
    vol0, fed = np.array(lg.landed_vol0), np.array(lg.landed_id) >= lg.n_initial
    rows = []
    for lo, hi in zip(edges_ms[:-1], edges_ms[1:]):
        m = (t >= lo) & (t < hi)
        if m.sum() < 2:
            continue
        rows.append({"window_ms": [lo, hi], "n": int(m.sum()),
                     "column_share": float(1.0 - vol0[m & fed].sum() / vol0[m].sum()),
                     "mass_ratio": float(vol0[m & fed].sum() / (lg.fed_rate * (hi - lo) * 1e-3)),
                     "speed_median_m_s": float(np.median(v[m])), "radius_median_um": float(1e6 * np.median(a[m])),
                     "cp_median": float(np.median(cp[m]))})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="ps-jet")
    ap.add_argument("--collect-ms", type=float, default=20.0)
    ap.add_argument("--edges", type=float, nargs="+", default=[0, 0.5, 2, 5, 10, 15, 20])
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    over = parse_sets(a.set)
    sc = wf.load_scene(a.scene).with_overrides({**over, "jet.collect_ms": a.collect_ms, "jet.stream_start": "landing"})
    cfg = JetConfig.from_scene(sc)
    t0 = time.perf_counter()
    b = JetBatch([cfg], a.device)
    b.run()
    lg = b.logs[0]
    if lg.first_land is None:
        print("the jet did not land", file=sys.stderr)
        return 1
    s = jet_summary(cfg, lg, int(b.n[0]))
    rows = windows(lg, a.edges)
    print(f"{a.scene} {over}: flight {s['flight_time_ms']:.3f} ms, {len(lg.landed_t)} landed, "
          f"{time.perf_counter() - t0:.0f} s")
    print(f"{'window (ms)':>12} {'n':>5} {'column':>7} {'mass ratio':>10} {'v (m/s)':>8} {'a (µm)':>7} {'c_p':>5}")
    for r in rows:
        lo, hi = r["window_ms"]
        print(f"{lo:>5g}-{hi:<6g} {r['n']:>5d} {r['column_share']:>7.2f} {r['mass_ratio']:>10.2f} "
              f"{r['speed_median_m_s']:>8.2f} {r['radius_median_um']:>7.3f} {r['cp_median']:>5.2f}")
    if a.out:
        with open(a.out, "a") as f:
            f.write(json.dumps({"scene": a.scene, "set": over, "collect_ms": a.collect_ms,
                                "flight_time_ms": s["flight_time_ms"], "n_landed": len(lg.landed_t),
                                "wall_s": round(time.perf_counter() - t0, 1), "windows": rows}) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
