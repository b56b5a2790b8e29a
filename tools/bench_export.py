"""Export at scale: time, file size and peak memory of surface and voxel exports of a large mat.

    python tools/bench_export.py                          # 1 mm², 0.8 µm fibres, 2 g/m² (~4.3 M beads)
    python tools/bench_export.py --size-um 250 --cases raw stl --json out.json

The mat is synthetic: straight fibres across the periodic tile at random in-plane angles and
random heights through ``--thickness-um`` (the dissertation's 28.8 µm for Fig. 3.9's 0.8 µm PCL),
with the bead count and fibre length of a real deposit of that basis weight. The export's cost
depends on the number of capsules and on the voxels, not on how the fibres got there, so a
deposit that would take hours to grow is not needed to measure it. Each case runs in a fresh
process so its peak resident memory (``ru_maxrss``) is its own.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _case(args):
    case, voxel_um, ns, folder, device = args
    import warpfiber as wf
    from warpfiber.bench import synthetic_mat

    res = synthetic_mat(**ns)
    path = Path(folder) / f"bench.{case}"
    t0 = time.perf_counter()
    rep = wf.export(res, path, voxel_um=voxel_um, device=device)
    wall = time.perf_counter() - t0
    size = sum(os.path.getsize(f) for f in rep["files"])
    for f in rep["files"]:
        os.unlink(f)
    return {"case": f"export/{case}", "device": rep["device"], "voxel_um": voxel_um, "voxels": rep["voxels"],
            "n_beads": len(res["beads/radius_m"]), "n_triangles": rep.get("n_triangles"), "file_MB": size / 1e6,
            "wall_s": wall, "throughput": float(np.prod(rep["voxels"])) / wall, "throughput_unit": "voxels/s",
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "voxel_solid_fraction": rep.get("voxel_solid_fraction"), "svf_exact": rep.get("svf_exact")}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--size-um", type=float, default=1000.0)
    p.add_argument("--d-um", type=float, default=0.8)
    p.add_argument("--gsm", type=float, default=2.0)
    p.add_argument("--density", type=float, default=1145.0, help="kg/m³ (PCL)")
    p.add_argument("--thickness-um", type=float, default=28.8)
    p.add_argument("--cases", nargs="+", default=["raw", "xdmf", "stl"], help="formats: raw vti xdmf tiff stl obj ply")
    p.add_argument("--voxel-um", type=float, default=0.0, help="default: d/4")
    p.add_argument("--device", default="cpu")
    p.add_argument("--dir", default=None, help="scratch folder for the files (default: a temp dir)")
    p.add_argument("--json", help="write the rows here")
    a = p.parse_args()
    ns = dict(size_um=a.size_um, d_um=a.d_um, gsm=a.gsm, density=a.density, thickness_um=a.thickness_um)
    voxel = a.voxel_um or a.d_um / 4
    folder = a.dir or tempfile.mkdtemp(prefix="wf-bench-export-")
    rows = []
    ctx = mp.get_context("spawn")
    print(f"{'case':<14} {'device':<8} {'voxels':>20} {'beads':>9} {'triangles':>12} {'file MB':>10} "
          f"{'wall s':>8} {'Mvox/s':>8} {'peak MB':>8}")
    for case in a.cases:
        with ctx.Pool(1) as pool:
            row = pool.apply(_case, ((case, voxel, ns, folder, a.device),))
        rows.append(row)
        tri = row["n_triangles"] if row["n_triangles"] is not None else "-"
        print(f"{row['case']:<14} {row['device']:<8} {'×'.join(map(str, row['voxels'])):>20} {row['n_beads']:>9} "
              f"{tri:>12} {row['file_MB']:>10.1f} {row['wall_s']:>8.1f} {row['throughput'] / 1e6:>8.1f} "
              f"{row['peak_rss_MB']:>8.0f}", flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"params": {**ns, "voxel_um": voxel}, "cases": rows}, indent=1))


if __name__ == "__main__":
    main()
