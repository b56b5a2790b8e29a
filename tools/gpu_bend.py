"""The viscous bending's two solves on a device: (1) cyclic reduction against the serial sweep on the same
system (curved 3-D jets of even and odd lengths, a landed bead), (2) ps-cone-jet with viscous bending at
100 µm insertion for 1 ms with each solve, wall time and steps. Prints a table and writes JSON.

    python tools/gpu_bend.py [--device cuda:0] [--out bend_solve.json]
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig  # noqa: E402


def bending_solves(cfgs, device, h, seed=11):
    """One bending step (JetBatch.bending_term) by each solver on the same curved 3-D jets of ``cfgs``
    (random 100 µm segments, random velocities, the first jet's leading bead landed) at step ``h`` (s):
    returns (v before (J, C, 3) m/s, {"sweep": v after, "pcr": v after})."""
    got = {}
    for solver in ("sweep", "pcr"):
        b = JetBatch(cfgs, device, bending_solver=solver)
        r = np.random.default_rng(seed)
        for j in range(len(cfgs)):
            n = int(b.n[j])
            st = r.normal(size=(n, 3)) * 0.5 + [0.0, 0.0, 1.0]
            st = st / np.linalg.norm(st, axis=1)[:, None] * 1e-4
            b.h["x"][j, :n] = b.nozzle[j] - np.cumsum(st[::-1], axis=0)[::-1]
            b.h["v"][j, :n] = r.normal(size=(n, 3))
        b.h["frozen"][0, 0] = 2
        b.upload()
        b.d["dt"].assign(np.full(len(cfgs), h))
        v0 = b.d["v"].numpy().copy()
        b.bending_term()
        got[solver] = b.d["v"].numpy().copy()
    return v0, got


def system_check(device):
    sc = wf.load_scene("ps-cone-jet")
    lengths = (64, 37, 8)
    cfgs = [JetConfig.from_scene(sc.with_overrides({"jet.viscous_bending": True, "jet.insert_length_um": 100.0,
                                                    "jet.initial_length_um": 100.0 * n})) for n in lengths]
    rows = []
    for h in (1e-7, 1e-4):
        v0, got = bending_solves(cfgs, device, h, seed=3)
        scale = float(np.abs(v0).max())
        rows.append({"h_s": h, "beads": list(lengths), "max_diff_rel": float(np.abs(got["pcr"] - got["sweep"]).max()) / scale,
                     "change_rel": float(np.abs(got["sweep"] - v0).max()) / scale})
    return rows


def timing(device, t_end=1e-3):
    sc = wf.load_scene("ps-cone-jet").with_overrides({"jet.viscous_bending": True, "jet.insert_length_um": 100.0})
    rows = []
    for solver in ("pcr", "sweep"):
        b = JetBatch([JetConfig.from_scene(sc)], device, bending_solver=solver)
        t0 = time.perf_counter()
        b.run_until(t_end)
        rows.append({"solver": solver, "wall_s": time.perf_counter() - t0, "steps": b.logs[0].steps,
                     "beads": int(b.n[0]), "tip_z_cm": float(b.h["x"][0, 0, 2] * 100), "error": b.logs[0].error})
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--out", default="bend_solve.json")
    a = ap.parse_args()
    out = {"device": a.device, "system": system_check(a.device)}
    for r in out["system"]:
        print(f"h {r['h_s']:.0e} s  beads {r['beads']}  |pcr - sweep| / |v| = {r['max_diff_rel']:.2e}  (the solve changed v by {r['change_rel']:.2e})")
    Path(a.out).write_text(json.dumps(out, indent=1))
    out["timing"] = timing(a.device)
    for r in out["timing"]:
        print(f"{r['solver']:6s} {r['wall_s']:8.2f} s  {r['steps']} steps  {r['beads']} beads  tip {r['tip_z_cm']:.4f} cm {r['error']}")
    Path(a.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
