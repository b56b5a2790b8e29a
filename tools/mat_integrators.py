"""Mat engine: integrators, time steps and fibres in flight, speed against error.

    python tools/mat_integrators.py                                   # ps-mat, calibrated κ_s, 60 µm, 3 seeds, CPU
    python tools/mat_integrators.py --size-um 100 --seeds 5 --variants symplectic@0.5 implicit@0.5 implicit@0.25@0.6
    python tools/mat_integrators.py --variants implicit@0.25@0.6 --in-flight 1 8 32 --device cuda:0

Each variant (integrator @ dt_safety [@ implicit θ; 1 = backward Euler when left out, so the
recorded runs of docs/performance.md keep their meaning] [@ solver.dt_growth, 1 = a fixed step when
left out, likewise]) deposits the same scene at each seed. The deposit is chaotic
(a grazing contact decided the other way changes every fibre after it), so variants are compared by
their statistics over seeds: mean ± sd of thickness (height-map mean and caliper), SVF, steps and
wall time, and the difference of the means from the reference variant (the first) in units of its
standard error. A variant whose difference is within ~2 standard errors is as accurate as the
sampling can tell. ``--in-flight K …`` runs each variant at each ``solver.fibers_in_flight`` K
(labelled ``variant×K``): what concurrency does to the statistics, against strictly one fibre at a
time when the first K is 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

KEYS = ("thickness_um", "thickness_caliper_um", "svf", "steps", "settle_steps_mean", "n_unsettled",
        "max_overlap_frac")


def main():
    import warpfiber as wf

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="ps-mat")
    p.add_argument("--size-um", type=float, default=60.0)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--set", nargs="*", default=[], help="extra KEY=VALUE overrides")
    p.add_argument("--variants", nargs="+", default=["symplectic@0.5", "implicit@0.5", "implicit@0.25"])
    p.add_argument("--in-flight", type=int, nargs="+", default=[1], help="solver.fibers_in_flight values")
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", default="mat_integrators.json")
    a = p.parse_args()
    from warpfiber.scene import parse_set

    base = wf.load_scene(a.scene).with_overrides(
        {"domain.size_um": [a.size_um, a.size_um], **dict(parse_set(s) for s in a.set)})
    runs = {}
    labels = []
    for spec in a.variants:
        for k in a.in_flight:
            v = spec if a.in_flight == [1] else f"{spec}×{k}"
            labels.append(v)
            parts = spec.split("@")
            integ, saf, theta, grow = parts + ["symplectic", "0.5", "1.0", "1"][len(parts):]
            runs[v] = []
            for seed in range(1, a.seeds + 1):
                sc = base.with_overrides({"scene.seed": seed, "solver.integrator": integ, "solver.fibers_in_flight": k,
                                          "solver.dt_safety": float(saf), "solver.implicit_theta": float(theta),
                                          "solver.dt_growth": int(grow)})
                t0 = time.perf_counter()
                s = wf.run(sc, device=a.device).summary
                runs[v].append({**{k: s[k] for k in KEYS}, "dt_s": s["dt_s"], "dt_max_s": s["dt_max_s"], "wall_s": time.perf_counter() - t0})
                print(v, seed, json.dumps(runs[v][-1]), flush=True)
    ref = labels[0]
    rows = []
    hdr = (f"{'variant':<20} {'dt s':>9} {'thickness µm':>16} {'caliper µm':>16} {'SVF':>16} {'steps':>10} "
           f"{'wall s':>8} {'speed-up':>8} {'Δthick/se':>9} {'ΔSVF/se':>8}")
    print(hdr)
    mr = {k: np.array([r[k] for r in runs[ref]]) for k in ("thickness_um", "svf", "wall_s")}
    for v, rs in runs.items():
        col = {k: np.array([r[k] for r in rs], float) for k in rs[0]}
        row = {"variant": v, "dt_s": col["dt_s"][0], "seeds": len(rs)}
        for k in col:
            row[k] = float(col[k].mean())
            row[k + "_sd"] = float(col[k].std(ddof=1)) if len(rs) > 1 else float("nan")
        for k in ("thickness_um", "svf"):  # difference of means over its standard error
            se = math.sqrt((np.var(mr[k], ddof=1) + np.var(col[k], ddof=1)) / len(rs)) if len(rs) > 1 else float("nan")
            row[f"d_{k}_over_se"] = float((col[k].mean() - mr[k].mean()) / se) if se > 0 else 0.0
        row["speedup"] = float(mr["wall_s"].mean() / col["wall_s"].mean())
        rows.append(row)
        pm = lambda k, f: f"{row[k]:{f}} ± {row[k + '_sd']:{f}}"  # noqa: E731
        print(f"{v:<20} {row['dt_s']:>9.2e} {pm('thickness_um', '6.2f'):>16} {pm('thickness_caliper_um', '6.2f'):>16} "
              f"{pm('svf', '.4f'):>16} {row['steps']:>10.0f} {row['wall_s']:>8.1f} {row['speedup']:>8.1f} "
              f"{row['d_thickness_um_over_se']:>9.2f} {row['d_svf_over_se']:>8.2f}")
    import warp as wp

    out = {"scene": a.scene, "size_um": a.size_um, "device": a.device,
           "device_name": wp.get_device(a.device).name if a.device != "cpu" else "cpu (one core)",
           "overrides": a.set, "rows": rows, "runs": runs}
    tmp = Path(a.json + ".tmp")
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(a.json)


if __name__ == "__main__":
    main()
