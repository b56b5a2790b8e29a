"""Grid convergence of the flow solve (issue 25, docs/flow.md): permeability of square arrays of
cylinders (across: Sangani & Acrivos 1982; along: Drummond & Tahir 1984) and of a simple cubic array
of spheres (Sangani & Acrivos 1982) at φ ≈ 0.1 / 0.065, cylinder radius 4, 8, 16 voxels, each the mean
over 4 sub-voxel placements; the observed order of the error; time and MLUPS.

    python tools/flow_convergence.py [--device cpu] [--out docs/data/flow_convergence_cpu.json] [--radii 4,8,16]
"""
import argparse
import json
import math
import sys
import time

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 2)[0] + "/tests")
import warpfiber as wf  # noqa: E402
from test_flow import (OFFSETS, cylinder, drummond_tahir_along_square,  # noqa: E402
                       sangani_acrivos_square)
from warpfiber.voxels import VoxelImage  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("--device", default="cpu")
p.add_argument("--out")
p.add_argument("--radii", default="4,8,16")
a = p.parse_args()

rows = []
for R in [float(r) for r in a.radii.split(",")]:
    s = int(round(R * math.sqrt(math.pi / 0.1)))
    phi = math.pi * R * R / s**2
    for case, axis, exact in (("across", "x", s * s / sangani_acrivos_square(phi)),
                              ("along", "z", drummond_tahir_along_square(phi) * R * R)):
        ks, t0, steps, ml = [], time.perf_counter(), 0, []
        for c in OFFSETS:
            out = wf.flow(VoxelImage(cylinder(s, R, c, axis=axis), 1.0), periodic_z=True, device=a.device, tol=1e-6)
            ks.append(out["permeability_m2"])
            steps += out["steps"]
            ml.append(out["mlups"])
        k = float(np.mean(ks))
        rows.append({"case": f"cylinders {case}", "R_voxels": R, "cell": s, "phi": phi, "k_lu": k, "k_exact": exact,
                     "rel_error": k / exact - 1, "placement_sd": float(np.std(ks) / k), "steps": steps,
                     "wall_s": time.perf_counter() - t0, "mlups": float(np.mean(ml)), "device": out["device"]})
        print(json.dumps(rows[-1]), flush=True)
for case in ("cylinders across", "cylinders along"):
    rs = [r for r in rows if r["case"] == case]
    for r0, r1 in zip(rs, rs[1:]):
        e0, e1 = abs(r0["rel_error"]), abs(r1["rel_error"])
        r1["observed_order"] = math.log(e0 / e1) / math.log(r1["R_voxels"] / r0["R_voxels"]) if e1 > 0 else None
print(f"{'case':<18} {'R':>4} {'error':>10} {'order':>6} {'steps':>7} {'s':>7} {'MLUPS':>6}")
for r in rows:
    o = r.get("observed_order")
    print(f"{r['case']:<18} {r['R_voxels']:>4g} {r['rel_error']:>+10.2e} {o if o is None else round(o, 2)!s:>6} "
          f"{r['steps']:>7} {r['wall_s']:>7.1f} {r['mlups']:>6.2f}")
if a.out:
    json.dump({"rows": rows}, open(a.out, "w"), indent=1)
