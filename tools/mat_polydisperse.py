"""What a spread of fibre diameters does to a PS mat (issue 29): thickness, porosity, pores and filtration
of monodisperse, log-normal and bimodal mats of the same length-weighted mean diameter and basis weight,
several seeds each, on the CPU, at the bundled ps-mat's physics (calibrated κ_s per fibre, implicit).

    python tools/mat_polydisperse.py --size-um 300 --seeds 1 2 3 -o docs/data/mat_polydisperse_cpu.jsonl
    python tools/mat_polydisperse.py --table -o docs/data/mat_polydisperse_cpu.jsonl

Each run appends one JSON line (resumable: rows already in the file are skipped): the case, the drawn
diameters' mean / sd / RMS, the caliper thickness and τ, porosity, the pore sizes (local thickness) and
bubble point, and ΔP, MPPS and the figure of merit at MPPS at 5.3 cm/s (the dissertation's ch. 4 face
velocity), the wall time. ``--table`` prints the means ± sd over seeds per case.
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

#: the cases: fibers.diameter_um as a scene gives it (mean 3 µm by length in each)
CASES = {
    "mono-3": 3.0,
    "lognormal-3-0.5": {"mean": 3.0, "sd": 0.5, "min": 2.0, "max": 6.0},
    "lognormal-3-1": {"mean": 3.0, "sd": 1.0, "min": 2.0, "max": 6.0},
    "bimodal-2-4": {"values": [2.0, 4.0], "weights": [1, 1]},
}
KEYS = ("thickness_um", "dimensionless_thickness", "porosity", "fiber_diameter_um", "fiber_diameter_sd_um",
        "fiber_diameter_rms_um", "n_fibers", "basis_weight_gsm", "max_overlap_frac", "engine_s")


def run(case: str, size_um: float, seed: int, voxel_um: float) -> dict:
    sc = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [size_um, size_um], "scene.seed": seed,
                                                 "fibers.diameter_um": CASES[case]})
    t0 = time.perf_counter()
    res = wf.run(sc, device="cpu")
    row = {"case": case, "size_um": size_um, "seed": seed, **{k: res.summary[k] for k in KEYS}}
    rep = wf.filtration(res, velocity_cm_s=5.3, particle_nm=np.geomspace(10, 3000, 200))
    row.update({"pressure_drop_Pa": rep.pressure_drop, "mpps_nm": rep.mpps * 1e9,
                "figure_of_merit_mpps_1_Pa": float(np.interp(rep.mpps, rep.particle, rep.figure_of_merit)),
                "penetration_mpps": float(np.interp(rep.mpps, rep.particle, rep.penetration))})
    an = wf.analyze(res, voxel_um=voxel_um)
    row.update({k: an[k] for k in ("pore_diameter_mean_um", "pore_diameter_median_um", "pore_diameter_d90_um",
                                   "bubble_point_diameter_um")})
    row["wall_s"] = time.perf_counter() - t0
    return row


def table(rows):
    print(f"{'case':<18} {'n':>2} {'d_rms um':>8} {'thick um':>14} {'tau':>12} {'porosity':>15} {'pore mean um':>14} "
          f"{'bubble um':>12} {'dP Pa':>12} {'MPPS nm':>10} {'FOM 1/Pa':>15}")
    for case in CASES:
        r = [x for x in rows if x["case"] == case]
        if not r:
            continue

        def ms(k, f=".3g"):
            v = np.array([x[k] for x in r], float)
            return f"{v.mean():{f}} ± {v.std(ddof=1) if len(v) > 1 else 0:{f}}"
        print(f"{case:<18} {len(r):>2} {np.mean([x['fiber_diameter_rms_um'] for x in r]):>8.3f} "
              f"{ms('thickness_um'):>14} {ms('dimensionless_thickness'):>12} {ms('porosity', '.4f'):>15} "
              f"{ms('pore_diameter_mean_um'):>14} {ms('bubble_point_diameter_um'):>12} {ms('pressure_drop_Pa'):>12} "
              f"{ms('mpps_nm', '.0f'):>10} {ms('figure_of_merit_mpps_1_Pa', '.3g'):>15}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size-um", type=float, default=300.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--voxel-um", type=float, default=0.5, help="analyze's voxel (the 2 µm fibres' diameter / 4)")
    ap.add_argument("-o", "--out", default="mat_polydisperse_cpu.jsonl")
    ap.add_argument("--table", action="store_true", help="only print the table of the rows in --out")
    a = ap.parse_args()
    out = Path(a.out)
    rows = [json.loads(x) for x in out.read_text().splitlines() if x.strip()] if out.is_file() else []
    if not a.table:
        done = {(r["case"], r["size_um"], r["seed"]) for r in rows}
        for seed in a.seeds:
            for case in a.cases:
                if (case, a.size_um, seed) in done:
                    continue
                row = run(case, a.size_um, seed, a.voxel_um)
                rows.append(row)
                with out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                print(f"{case} seed {seed}: thickness {row['thickness_um']:.1f} µm, porosity {row['porosity']:.4f}, "
                      f"ΔP {row['pressure_drop_Pa']:.3g} Pa, FOM {row['figure_of_merit_mpps_1_Pa']:.3g} 1/Pa "
                      f"({row['wall_s']:.0f} s)", flush=True)
    table(rows)


if __name__ == "__main__":
    main()
