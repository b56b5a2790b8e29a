"""Dust: dynamic (time-stepped RK4) vs ballistic (exact first contact) on the same scenes.

    python tools/dust_modes.py                                   # bricks AR 2, 40 g/m², 200 µm, 3 seeds, CPU
    python tools/dust_modes.py --shapes brick dandelion --seeds 5 --flight 1 1024 --device cuda:0 --json out.json

For each shape and seed both modes deposit the same bodies in the same order (same seed), so besides
the statistics over seeds (mean ± sd of SVF, bulk SVF and thickness) the table reports the largest
and median per-body displacement between the two deposits (in d_p) and the wall-time ratio. With
several ``--flight`` values the dynamic mode runs at each concurrency (bodies in flight), which
should change nothing but the number of serial steps.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main():
    import warpfiber as wf
    from warpfiber.dust import spheres_by_body as bodies

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--shapes", nargs="+", default=["brick"])
    p.add_argument("--ar", type=float, default=2.0)
    p.add_argument("--size-um", type=float, default=200.0)
    p.add_argument("--gsm", type=float, default=40.0)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--flight", type=int, nargs="+", default=[1], help="bodies in flight for the dynamic runs")
    p.add_argument("--device", default="cpu")
    p.add_argument("--json")
    a = p.parse_args()
    rows = []
    print(f"{'shape':<15} {'mode':<16} {'SVF':>16} {'bulk SVF':>16} {'thickness µm':>18} {'wall s':>8} "
          f"{'steps':>9} {'max Δ/d':>8} {'med Δ/d':>8}")
    for shape in a.shapes:
        base = wf.load_scene("dust-brick").with_overrides({
            "dust.shape": shape, "dust.aspect_ratio": a.ar, "domain.size_um": [a.size_um, a.size_um],
            "dust.basis_weight_gsm": a.gsm})
        variants = [("ballistic", 1)] + [("dynamic", f) for f in a.flight]
        runs = {v: [] for v in variants}
        for seed in range(1, a.seeds + 1):
            for mode, fl in variants:
                sc = base.with_overrides({"scene.seed": seed, "dust.mode": mode, "solver.bodies_in_flight": fl})
                t0 = time.perf_counter()
                res = wf.run(sc, device=a.device)
                runs[(mode, fl)].append((res, time.perf_counter() - t0))
        ref = runs[("ballistic", 1)]
        for (mode, fl), rs in runs.items():
            s = {k: np.array([r.summary[k] for r, _ in rs]) for k in ("svf", "svf_bulk", "thickness_um", "steps")}
            wall = np.array([w for _, w in rs])
            dmax, dmed = [], []
            for (r, _), (r0, _) in zip(rs, ref):
                dd = bodies(r) - bodies(r0)
                dd[..., :2] -= np.round(dd[..., :2] / (a.size_um * 1e-6)) * a.size_um * 1e-6
                per = np.abs(dd).max(axis=(1, 2)) / (r.summary["mass_diameter_um"] * 1e-6)
                dmax.append(per.max())
                dmed.append(np.median(per))
            row = {"shape": shape, "mode": mode, "bodies_in_flight": fl, "device": rs[0][0].summary["device"],
                   "n_bodies": rs[0][0].summary["n_particles"], "seeds": a.seeds,
                   **{f"{k}_mean": float(v.mean()) for k, v in s.items()},
                   **{f"{k}_sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0 for k, v in s.items()},
                   "wall_s_mean": float(wall.mean()), "max_body_shift_d": float(max(dmax)),
                   "median_body_shift_d": float(np.median(dmed))}
            rows.append(row)
            name = mode if mode == "ballistic" else f"dynamic ×{fl}"
            print(f"{shape:<15} {name:<16} {row['svf_mean']:.4f} ± {row['svf_sd']:.4f} "
                  f"{row['svf_bulk_mean']:.4f} ± {row['svf_bulk_sd']:.4f} {row['thickness_um_mean']:8.2f} ± "
                  f"{row['thickness_um_sd']:6.2f} {row['wall_s_mean']:8.2f} {row['steps_mean']:9.0f} "
                  f"{row['max_body_shift_d']:8.3f} {row['median_body_shift_d']:8.3f}", flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"params": vars(a), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
