"""Batched jets as Coulomb pairs per second (issue 24 item 6; JETSPIN's published GPU rate is ~8e9 pairs/s
on an A30): J copies of jetspin-pvp (voltages spread over ±5 %) in one JetBatch for a fixed flight time (the first
frame, which compiles and captures, left out of the timing).

    python tools/jet_batch_bench.py [--device cuda:0] [--jets 1 16 64 256] [--ms 6] [-o out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig  # noqa: E402


def spin(cfgs, device, t_end):
    b = JetBatch(cfgs, device, fail_fast=False)
    b.frame()  # compile and capture outside the timing
    t0 = time.perf_counter()
    pairs0 = sum(lg.pairs for lg in b.logs)
    b.run_until(t_end)
    wall = time.perf_counter() - t0
    pairs = sum(lg.pairs for lg in b.logs) - pairs0
    return b, wall, pairs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--jets", type=int, nargs="*", default=[1, 16, 64])
    ap.add_argument("--ms", type=float, default=6.0, help="flight time per jet, ms")
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    base = wf.load_scene("jetspin-pvp")
    rows = []
    for J in a.jets:
        cfgs = [JetConfig.from_scene(base.with_overrides({"jet.voltage_kV": 9.0 * (1 + 0.05 * (2 * k / max(1, J - 1) - 1))}))
                if J > 1 else JetConfig.from_scene(base) for k in range(J)]
        b, wall, pairs = spin(cfgs, a.device, a.ms * 1e-3)
        row = {"device": a.device, "jets": J, "flight_ms": a.ms, "wall_s": wall, "coulomb_pairs": pairs,
               "pairs_per_s": pairs / wall, "jets_per_s": J / wall,
               "failed": sum(1 for lg in b.logs if lg.error), "max_beads": int(b.n.max())}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
