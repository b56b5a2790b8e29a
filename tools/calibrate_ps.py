"""Calibrate the PS spring constant: κ_s such that the simulated dimensionless thickness matches
Eq. 2.15, τ = −1.75 d_f + 25, for d_f = 2–6 µm at a given κ_d (dissertation ch. 2.4).

    python tools/calibrate_ps.py --kd 1e8 --d 2 3 4 6 --size-um 150 [--write]

For each d_f: bisection on log10 κ_s (τ rises with κ_s: stiffer fibres span more), each point a
4 g/m² mat at 20 m/s, averaged over --seeds seeds. Prints a table, writes JSON to --out, and with
--write stores the points in warpfiber/mat/ps_calibration.json (the table "calibrated" uses).
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.mat.calibration import TABLE, tau_experimental  # noqa: E402

BASE = """
[scene]
kind = "mat"
seed = 1
[domain]
size_um = [{L}, {L}]
[fibers]
diameter_um = {d}
density_kg_m3 = 1050.0
basis_weight_gsm = 4.0
velocity_m_s = 20.0
spring_N_m_kg = {ks}
damping_N_s_m_kg = {kd}
"""


def tau(d, ks, kd, size, seeds, device):
    vals = []
    for seed in range(seeds):
        sc = wf.Scene.from_toml(BASE.format(L=size, d=d, ks=ks, kd=kd)).with_overrides({"scene.seed": seed + 1})
        vals.append(wf.run(sc, device=device).summary["dimensionless_thickness"])
    return sum(vals) / len(vals)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kd", type=float, default=1e8)
    ap.add_argument("--d", type=float, nargs="+", default=[2.0, 3.0, 4.0, 6.0])
    ap.add_argument("--size-um", type=float, default=150.0)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--lo", type=float, default=10.0, help="log10 κ_s lower bracket")
    ap.add_argument("--hi", type=float, default=20.0, help="log10 κ_s upper bracket")
    ap.add_argument("--iters", type=int, default=6)
    ap.add_argument("--scan", action="store_true", help="only print τ on a grid of κ_s")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="calibration_ps.json")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    rows = []
    for d in a.d:
        target = tau_experimental(d)
        if a.scan:
            for e in range(int(a.lo), int(a.hi) + 1, 2):
                t0 = time.perf_counter()
                t = tau(d, 10.0 ** e, a.kd, a.size_um, a.seeds, a.device)
                print(f"d={d:g} um  ks=1e{e}  tau={t:.2f}  target={target:.2f}  ({time.perf_counter() - t0:.0f} s)",
                      flush=True)
                rows.append({"d_um": d, "kd": a.kd, "ks": 10.0 ** e, "tau": t, "target": target})
            continue
        lo, hi = a.lo, a.hi
        for _ in range(a.iters):
            mid = 0.5 * (lo + hi)
            t = tau(d, 10.0 ** mid, a.kd, a.size_um, a.seeds, a.device)
            print(f"d={d:g} um  log10 ks={mid:.2f}  tau={t:.2f}  target={target:.2f}", flush=True)
            lo, hi = (mid, hi) if t < target else (lo, mid)
        ks = 10.0 ** (0.5 * (lo + hi))
        rows.append({"d_um": d, "kd": a.kd, "ks": ks, "target": target,
                     "tau": tau(d, ks, a.kd, a.size_um, a.seeds, a.device)})
        print(f"d={d:g} um: ks = {ks:.3g}  tau = {rows[-1]['tau']:.2f} (target {target:.2f})", flush=True)
    Path(a.out).write_text(json.dumps({"size_um": a.size_um, "seeds": a.seeds, "points": rows}, indent=1))
    if a.write and not a.scan:
        TABLE.write_text(json.dumps({"source": "tools/calibrate_ps.py", "size_um": a.size_um,
                                     "seeds": a.seeds, "points": rows}, indent=1))
    print(f"{'d_um':>6} {'kd':>10} {'ks':>10} {'tau':>7} {'target':>7}")
    for r in rows:
        print(f"{r['d_um']:6g} {r['kd']:10.3g} {r['ks']:10.3g} {r['tau']:7.2f} {r['target']:7.2f}")


if __name__ == "__main__":
    main()
