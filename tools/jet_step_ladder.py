"""A jet's landing against the time step: the same scene at solver.dt_safety 0.5, 0.25, 0.125 (issue 24:
bead count, flight time and landing speed must not depend on the step).

    python tools/jet_step_ladder.py ps-jet [--set key=value ...] [--safety 0.5 0.25 0.125] [-o ladder.json]

Prints one row per step with the largest relative change against the finest, and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402

KEYS = ("n_inserted", "n_beads", "flight_time_ms", "deposition_velocity_m_s", "fiber_diameter_um", "steps",
        "n_landed", "fiber_diameter_dry_median_um", "deposition_velocity_median_m_s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--safety", type=float, nargs="*", default=[0.5, 0.25, 0.125])
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    base = wf.load_scene(a.scene)
    if a.sets:
        base = base.with_overrides(a.sets)
    rows = []
    for s in a.safety:
        t0 = time.perf_counter()
        try:
            res = wf.run(base.with_overrides({"solver.dt_safety": s}), device="cpu").summary
            rows.append({"dt_safety": s, **{k: res.get(k) for k in KEYS}, "wall_s": round(time.perf_counter() - t0, 2)})
        except wf.WarpfiberError as e:
            rows.append({"dt_safety": s, "error": str(e)[:300], "wall_s": round(time.perf_counter() - t0, 2)})
    ref = rows[-1]
    for r in rows:
        if "error" not in r and "error" not in ref:
            r["max_rel_change_vs_finest"] = max(abs(r[k] / ref[k] - 1) for k in KEYS[:5] if ref[k])
        print(json.dumps(r), flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps({"scene": a.scene, "sets": a.sets, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
