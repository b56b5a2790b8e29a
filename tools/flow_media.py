"""Structure-resolved pressure drop on this project's media against the cell-model formulas (issue 25,
docs/flow.md): each medium at several voxel sizes, one JSON line per solve.

    python tools/flow_media.py --out docs/data/flow_media_cpu.jsonl [--device cuda:0] [--cases ps,spacer,dust]
                               [--size-um 60] [--spacer-size-um 150]

Cases: ``ps`` (ps-mat, 3 µm), ``spacer`` (spacer-mat and the same fibres without spacers: the Fig. 4.7
question), ``dust`` (dust-brick), ``pcl`` (pcl-curly-mat, 0.8 µm: GPU-sized).
"""
import argparse
import json
import time

import warpfiber as wf
from warpfiber.filtration import FiltrationModel, filtration

p = argparse.ArgumentParser()
p.add_argument("--out", required=True)
p.add_argument("--device", default="cpu")
p.add_argument("--cases", default="ps,spacer,dust")
p.add_argument("--size-um", type=float, default=60.0)
p.add_argument("--spacer-size-um", type=float, default=150.0)
p.add_argument("--ps-voxels", default="1.0,0.75,0.5")
p.add_argument("--spacer-voxels", default="1.0,0.75")
p.add_argument("--dust-voxels", default="1.5,1.0")
p.add_argument("--pcl-voxels", default="0.2,0.133")
a = p.parse_args()


def formulas(res):
    if res.summary.get("kind") != "mat":
        return {}
    return {m: filtration(res, 10.0, "300", model=FiltrationModel(m)).pressure_drop for m in
            ("kuwabara", "davies", "pich", "ksf")}


def solve(tag, res, voxels, note=""):
    base = formulas(res)
    for v in voxels:
        t0 = time.perf_counter()
        out = wf.flow(res, voxel_um=v, device=a.device, tol=1e-5)
        row = {"case": tag, "note": note, "voxel_um": v, "dP_flow_Pa": out["pressure_drop_Pa"],
               "permeability_m2": out["permeability_m2"], "svf_voxels": out["svf"], "steps": out["steps"],
               "mlups": out["mlups"], "wall_s": time.perf_counter() - t0, "device": out["device"],
               "nodes": out["voxels"], "converged": out["converged"], "residual": out["residual"],
               "thickness_um": res.summary.get("thickness_um"), "svf_fibers": res.summary.get("svf_fibers"),
               "svf": res.summary.get("svf"), "basis_weight_gsm": res.summary.get("basis_weight_gsm"),
               "knudsen_number": out["knudsen_number"], **{f"dP_{m}_Pa": x for m, x in base.items()}}
        print(json.dumps(row), flush=True)
        with open(a.out, "a") as f:
            f.write(json.dumps(row) + "\n")


cases = a.cases.split(",")


def vox(text):
    return [float(v) for v in text.split(",")]


L = a.size_um
if "ps" in cases:
    res = wf.run(wf.load_scene("ps-mat").with_overrides({"domain.size_um": [L, L]}), device=a.device)
    solve("ps-mat", res, vox(a.ps_voxels), f"{L:g} µm tile, 4 g/m², seed 1")
if "spacer" in cases:
    S = a.spacer_size_um
    sp = wf.load_scene("spacer-mat").with_overrides({"domain.size_um": [S, S]})
    res = wf.run(sp, device=a.device)
    solve("spacer-mat", res, vox(a.spacer_voxels), f"{S:g} µm tile, 7 + 1 g/m² spacers")
    bare = wf.run(sp.with_overrides({"spacers.basis_weight_gsm": 0.0}), device=a.device)
    solve("spacer-mat fibres only", bare, vox(a.spacer_voxels), f"{S:g} µm tile, 7 g/m², no spacers")
if "dust" in cases:
    res = wf.run(wf.load_scene("dust-brick").with_overrides({"domain.size_um": [100.0, 100.0]}), device=a.device)
    solve("dust-brick", res, vox(a.dust_voxels), "100 µm tile, 40 g/m²")
if "pcl" in cases:
    res = wf.run(wf.load_scene("pcl-curly-mat"), device=a.device)
    solve("pcl-curly-mat", res, vox(a.pcl_voxels), "100 µm tile, 2 g/m²")
