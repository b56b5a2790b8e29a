"""Calibrate the PS spring constant: κ_s such that the simulated dimensionless thickness matches
Eq. 2.15, τ = −1.75 d_f + 25, for d_f = 2–6 µm at a given κ_d (dissertation ch. 2.4).

    python tools/calibrate_ps.py --scan --d 2 3 4 6 --ks 1e17 1e18 1e19 --jobs 14 --out scan.jsonl
    python tools/calibrate_ps.py --d 2 3 4 6 --jobs 4 [--write]        # bisection per d_f
    python tools/calibrate_ps.py --from-scan scan.jsonl [--write]        # interpolate a finished scan
    python tools/calibrate_ps.py --d 3 4 5 6 --size-um 1000 --integrator implicit --device cuda:0 \
        --table calibrated-1mm --write                                     # the full-size (Fig. 2.11) table

Each point is a 4 g/m² mat at 20 m/s on a square domain of ``--size-per-d`` fibre diameters (so
every d_f has the same number of fibres, ~57, and the same sample-size error), averaged over
``--seeds`` seeds. τ is measured with the caliper thickness (``thickness_caliper_um``: mean over
10 d_f tiles of the highest point — a micrometer's view, what Eq. 2.15's data measured); the mean
top-surface height τ is recorded too. Points run in parallel processes (``--jobs``); each finished
point is appended to ``--out`` as one JSON line at once, so a killed scan keeps what it finished.
``--from-scan`` reads such lines (any number of scans), and for each (d_f, κ_d) interpolates log κ_s
linearly in τ between the two scanned points that bracket Eq. 2.15's target; a diameter whose scan
does not bracket its target is reported and left out (never extrapolated). With ``--write``
(bisection or --from-scan) the result is stored in warpfiber/mat/ps_calibration.json, the table
that ``fibers.spring_N_m_kg = "calibrated"`` interpolates.
"""

import argparse
import json
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpfiber.mat.calibration import TABLES, tau_experimental  # noqa: E402

BASE = """
[scene]
kind = "mat"
seed = {seed}
[domain]
size_um = [{L}, {L}]
[fibers]
diameter_um = {d}
density_kg_m3 = 1050.0
basis_weight_gsm = 4.0
velocity_m_s = 20.0
spring_N_m_kg = {ks}
damping_N_s_m_kg = {kd}
[solver]
integrator = "{integrator}"
dt_safety = {safety}
"""


def point(d, ks, kd, size_per_d, seed, device="cpu", integrator="symplectic", safety=0.5):
    """One mat; returns its calibration row (τ by caliper and by mean height)."""
    import warpfiber as wf

    t0 = time.perf_counter()
    sc = wf.Scene.from_toml(BASE.format(L=size_per_d * d, d=d, ks=ks, kd=kd, seed=seed, integrator=integrator,
                                        safety=safety))
    s = wf.run(sc, device=device).summary
    w = s["basis_weight_gsm"] * 1e-3
    return {"d_um": d, "kd": kd, "ks": ks, "seed": seed, "size_um": size_per_d * d,
            "tau": s["thickness_caliper_um"] * 1e-6 * 1050.0 / w,
            "tau_mean_height": s["dimensionless_thickness"], "target": tau_experimental(d),
            "n_fibers": s["n_fibers"], "n_unsettled": s["n_unsettled"], "max_overlap_frac": s["max_overlap_frac"],
            "dt_s": s["dt_s"], "steps": s["steps"], "wall_s": time.perf_counter() - t0, "device": s["device"],
            "integrator": integrator, "dt_safety": safety, "integrator_label": s["integrator"]}


def run_points(jobs, points, out: Path, device, integrator="symplectic", safety=0.5):
    rows = []
    if jobs <= 1:
        for p in points:
            rows.append(_log(point(*p, device=device, integrator=integrator, safety=safety), out))
        return rows
    with ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn")) as ex:
        futs = [ex.submit(point, *p, device=device, integrator=integrator, safety=safety) for p in points]
        for f in as_completed(futs):
            rows.append(_log(f.result(), out))
    return rows


def _log(row, out: Path):
    with out.open("a") as fh:
        fh.write(json.dumps(row) + "\n")
    print(f"d={row['d_um']:g} um  ks={row['ks']:.3g}  seed={row['seed']}  tau={row['tau']:.2f} "
          f"(mean-height {row['tau_mean_height']:.2f})  target={row['target']:.2f}  "
          f"unsettled={row['n_unsettled']}  {row['wall_s']:.0f} s", flush=True)
    return row


def mean_tau(rows):
    return sum(r["tau"] for r in rows) / len(rows)


def from_scan(paths):
    """Calibration points from scan rows: per (d_f, κ_d), log κ_s interpolated between the
    scanned points bracketing the target τ; returns (points, unbracketed diameters with why)."""
    import math

    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    groups = {}
    for r in rows:
        groups.setdefault((r["d_um"], r["kd"]), {}).setdefault(r["ks"], []).append(r)
    points, missing = [], []
    for (d, kd), by_ks in sorted(groups.items()):
        target = tau_experimental(d)
        curve = sorted((ks, mean_tau(rs), rs) for ks, rs in by_ks.items())
        found = None
        for (k0, t0, r0), (k1, t1, r1) in zip(curve, curve[1:]):
            if (t0 - target) * (t1 - target) <= 0 and t0 != t1:
                w = (target - t0) / (t1 - t0)
                found = {"d_um": d, "kd": kd, "ks": 10 ** ((1 - w) * math.log10(k0) + w * math.log10(k1)),
                         "target": target, "bracket_ks": [k0, k1], "bracket_tau": [t0, t1],
                         "size_um": r0[0]["size_um"], "seeds": len(r0), "thickness": "caliper",
                         "integrator": r0[0].get("integrator", "symplectic"),
                         "dt_safety": r0[0].get("dt_safety", 0.5)}
                break
        if found:
            points.append(found)
        else:
            taus = ", ".join(f"{ks:.0e}: {t:.2f}" for ks, t, _ in curve)
            missing.append((d, kd, f"target τ = {target:.2f} not bracketed by the scan ({taus})"))
    return points, missing


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kd", type=float, default=1e8)
    ap.add_argument("--d", type=float, nargs="+", default=[2.0, 3.0, 4.0, 6.0])
    ap.add_argument("--ks", type=float, nargs="+", default=[1e16, 1e17, 1e18, 1e19], help="scan grid")
    ap.add_argument("--size-per-d", type=float, default=33.0, help="domain side / d_f")
    ap.add_argument("--size-um", type=float, default=0.0,
                    help="a fixed domain side for every d_f, µm (e.g. 1000: Fig. 2.11's); overrides --size-per-d")
    ap.add_argument("--table", default="calibrated", choices=sorted(TABLES),
                    help="which bundled table --write replaces (calibrated = calibrated-1mm: 1 mm² domains; calibrated-33df)")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--lo", type=float, default=16.0, help="log10 κ_s lower bracket (bisection)")
    ap.add_argument("--hi", type=float, default=20.0, help="log10 κ_s upper bracket (bisection)")
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--scan", action="store_true", help="τ on the --ks grid instead of bisection")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="calibration_ps.jsonl")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--integrator", default="symplectic", choices=("symplectic", "implicit"))
    ap.add_argument("--dt-safety", type=float, default=0.5)
    ap.add_argument("--from-scan", nargs="+", default=None, metavar="JSONL")
    a = ap.parse_args()
    TABLE = TABLES[a.table]

    def spd(d):  # domain side / d_f of a point
        return a.size_um / d if a.size_um else a.size_per_d

    if a.from_scan:
        pts, missing = from_scan(a.from_scan)
        print(f"{'d_um':>6} {'kd':>9} {'ks':>10} {'target':>7}  bracket")
        for p in pts:
            print(f"{p['d_um']:6g} {p['kd']:9.3g} {p['ks']:10.3g} {p['target']:7.2f}  "
                  f"κ_s {p['bracket_ks'][0]:.0e}–{p['bracket_ks'][1]:.0e}: τ {p['bracket_tau'][0]:.2f}–{p['bracket_tau'][1]:.2f}")
        for d, kd, why in missing:
            print(f"{d:6g} {kd:9.3g}   not calibrated: {why}")
        if a.write and pts:
            TABLE.write_text(json.dumps({"source": "tools/calibrate_ps.py --from-scan", "thickness": "caliper",
                                         "points": pts, "not_calibrated": [
                                             {"d_um": d, "kd": kd, "why": w} for d, kd, w in missing]}, indent=1))
            print(f"wrote {TABLE}")
        return
    out = Path(a.out)
    seeds = range(1, a.seeds + 1)
    if a.scan:
        rows = run_points(a.jobs, [(d, ks, a.kd, spd(d), s) for d in a.d for ks in a.ks for s in seeds],
                          out, a.device, a.integrator, a.dt_safety)
        rows.sort(key=lambda r: (r["d_um"], r["ks"], r["seed"]))
    else:
        # bisection on log10 κ_s, all diameters (and seeds) of one iteration in parallel
        br = {d: [a.lo, a.hi] for d in a.d}
        for _ in range(a.iters):
            pts = [(d, 10.0 ** (0.5 * sum(br[d])), a.kd, spd(d), s) for d in a.d for s in seeds]
            res = run_points(a.jobs, pts, out, a.device, a.integrator, a.dt_safety)
            for d in a.d:
                t = mean_tau([r for r in res if r["d_um"] == d])
                mid = 0.5 * sum(br[d])
                br[d] = [mid, br[d][1]] if t < tau_experimental(d) else [br[d][0], mid]
        final = run_points(a.jobs, [(d, 10.0 ** (0.5 * sum(br[d])), a.kd, spd(d), s)
                                    for d in a.d for s in seeds], out, a.device, a.integrator, a.dt_safety)
        rows = []
        for d in a.d:
            rs = [r for r in final if r["d_um"] == d]
            rows.append(rs[0] | {"tau": mean_tau(rs), "seeds": len(rs)})
        if a.write:
            TABLE.write_text(json.dumps({"source": "tools/calibrate_ps.py", "size_per_d": a.size_per_d,
                                         "size_um": a.size_um or None,
                                         "seeds": a.seeds, "thickness": "caliper", "points": rows}, indent=1))
    print(f"{'d_um':>6} {'kd':>9} {'ks':>9} {'seed':>4} {'tau':>7} {'tau_mean':>8} {'target':>7} {'wall_s':>7}")
    for r in rows:
        print(f"{r['d_um']:6g} {r['kd']:9.3g} {r['ks']:9.3g} {r['seed']:4d} {r['tau']:7.2f} "
              f"{r['tau_mean_height']:8.2f} {r['target']:7.2f} {r['wall_s']:7.0f}")


if __name__ == "__main__":
    main()
