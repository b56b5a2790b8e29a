"""How a mat depends on when a fibre counts as at rest: ``solver.rest_speed_frac`` × seeds, paired.

    python tools/mat_rest_study.py --scene pcl-curly-mat --fracs 1e-2 3e-3 1e-3 3e-4 --seeds 1 2 3 \\
        --jobs 2 --dir rest_runs --out rest_study.json

Runs ``warpfiber run SCENE --set scene.seed=S --set solver.rest_speed_frac=F --json`` for every pair
(``--jobs`` at once; a run whose JSON is already in ``--dir`` is not run again), then prints, per
fraction, the caliper thickness, porosity, steps and wall time as mean ± sd over the seeds, and the
paired change of the caliper against the smallest fraction (the most settled mats) with its standard
error, and writes all of it as JSON.
"""

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

KEYS = ("thickness_um", "porosity", "thickness_mean_um", "steps", "wall_s", "settle_steps_mean", "max_overlap_frac",
        "n_unsettled")


def run_one(scene, seed, frac, d: Path, sets):
    out = d / f"s{seed}_f{frac:g}.json"
    if out.exists() and out.stat().st_size > 0:
        return out
    cmd = [sys.executable, "-m", "warpfiber", "run", scene, "--set", f"scene.seed={seed}",
           "--set", f"solver.rest_speed_frac={frac:g}", "-o", str(d / f"s{seed}_f{frac:g}.h5"), "--json"]
    for s in sets:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr[-2000:]}")
    tmp = out.with_suffix(".tmp")
    tmp.write_text(p.stdout)
    tmp.replace(out)
    return out


def summarise(d: Path, fracs, seeds) -> dict:
    runs = {(s, f): json.loads((d / f"s{s}_f{f:g}.json").read_text()) for s in seeds for f in fracs}
    ref = min(fracs)
    table = []
    for f in sorted(fracs, reverse=True):
        row = {"rest_speed_frac": f}
        for k in KEYS:
            v = np.array([runs[s, f][k] for s in seeds], float)
            row[k] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0, "each": v.tolist()}
        dif = np.array([runs[s, f]["thickness_um"] / runs[s, ref]["thickness_um"] - 1 for s in seeds])
        row["caliper_vs_smallest"] = {"mean": float(dif.mean()),
                                      "se": float(dif.std(ddof=1) / np.sqrt(len(dif))) if len(dif) > 1 else 0.0,
                                      "each": dif.tolist()}
        table.append(row)
    return {"rows": table, "reference_frac": ref, "seeds": list(seeds)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="pcl-curly-mat")
    ap.add_argument("--fracs", type=float, nargs="+", default=[1e-2, 3e-3, 1e-3, 3e-4])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--set", dest="sets", action="append", default=[], help="more scene keys, as for warpfiber run")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--dir", default="rest_runs")
    ap.add_argument("--out", default="rest_study.json")
    a = ap.parse_args()
    d = Path(a.dir)
    d.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(a.jobs) as ex:
        list(ex.map(lambda sf: run_one(a.scene, sf[0], sf[1], d, a.sets), [(s, f) for f in a.fracs for s in a.seeds]))
    res = {"scene": a.scene, "sets": a.sets, **summarise(d, a.fracs, a.seeds)}
    print(f"{'rest_speed_frac':>15} {'caliper µm':>14} {'porosity':>14} {'Δcaliper vs ' + format(res['reference_frac'], 'g'):>20} "
          f"{'steps':>16} {'wall s':>12}")
    for r in res["rows"]:
        c, p, dc, st, w = r["thickness_um"], r["porosity"], r["caliper_vs_smallest"], r["steps"], r["wall_s"]
        print(f"{r['rest_speed_frac']:>15g} {c['mean']:>8.2f} ± {c['sd']:<4.2f} {p['mean']:>8.4f} ± {p['sd']:<5.4f} "
              f"{100 * dc['mean']:>+12.1f} ± {100 * dc['se']:<4.1f} % {st['mean']:>16,.0f} {w['mean']:>12.1f}")
    tmp = Path(a.out).with_suffix(".tmp")
    tmp.write_text(json.dumps(res, indent=1))
    tmp.replace(a.out)


if __name__ == "__main__":
    main()
