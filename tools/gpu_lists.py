"""The capsule-filtered contact lists on a GPU: CPU vs GPU and filter on vs off, same scenes, and the
curly PCL mat's wall time on the GPU.

    python tools/gpu_lists.py --out gpu_lists.json [--full]

Cases: the bench's quarter-scale curl (0.3 g/m²) and pcl-curly-mat at 0.3 g/m², each on the CPU and
on cuda:0 with the filters on, and on cuda:0 with them off; the largest bead-position difference of
each pair / d_f (0 = bit for bit), steps and caliper. ``--full``: pcl-curly-mat as bundled on cuda:0,
one fibre in flight and 16 (``--gpu cpu --gsm 0.05``: a quick try of the script on a CPU). Writes the JSON after every case (a stopped run keeps what it measured).
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.bench import CURLY  # noqa: E402
from warpfiber.mat.solver import FrozenContactList, MobileContactList  # noqa: E402


def run(scene, device, filt=True):
    MobileContactList.capsule_filter = FrozenContactList.capsule_filter = filt
    try:
        t0 = time.perf_counter()
        r = wf.run(scene, device=device)
        return r["beads/position_m"], r.summary, time.perf_counter() - t0
    finally:
        MobileContactList.capsule_filter = FrozenContactList.capsule_filter = True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="gpu_lists.json")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--gpu", default="cuda:0", help="the device compared with the CPU")
    ap.add_argument("--gsm", type=float, default=0.3, help="basis weight of the two small cases, g/m²")
    a = ap.parse_args()
    rows = {}

    def save():
        Path(a.out).write_text(json.dumps(rows, indent=1))

    w = a.gsm
    cases = {f"quarter-curl-{w:g}gsm": wf.Scene.from_toml(CURLY.replace("{w}", str(w)).replace("{search}", "grid")),
             f"pcl-curly-mat-{w:g}gsm": wf.load_scene("pcl-curly-mat").with_overrides({"fibers.basis_weight_gsm": w})}
    for name, sc in cases.items():
        got = {}
        for key, dev, filt in (("cpu", "cpu", True), ("gpu", a.gpu, True), ("gpu-nofilter", a.gpu, False)):
            x, s, wall = run(sc, dev, filt)
            got[key] = x
            d_f = s["fiber_diameter_um"] * 1e-6
            rows[f"{name}/{key}"] = {"steps": s["steps"], "caliper_um": s["thickness_um"], "engine_s": s["engine_s"],
                                     "wall_s": wall, "device": s["device"]}
            print(name, key, rows[f"{name}/{key}"], flush=True)
            save()
        for a_, b_ in (("cpu", "gpu"), ("gpu", "gpu-nofilter")):
            x, y = got[a_], got[b_]
            rows[f"{name}/{a_}-vs-{b_}"] = float(np.abs(x - y).max() / d_f) if x.shape == y.shape else "shapes differ"
            print(name, a_, "vs", b_, rows[f"{name}/{a_}-vs-{b_}"], flush=True)
        save()
    if a.full:
        for fl in (1, 16):  # a case that fails is recorded and the next one runs
            sc = wf.load_scene("pcl-curly-mat").with_overrides({"solver.fibers_in_flight": fl})
            try:
                _, s, wall = run(sc, a.gpu)
            except wf.SimulationError as e:
                rows[f"pcl-curly-mat/{a.gpu}/x{fl}"] = {"error": str(e)[:300]}
                print("full", fl, "failed:", e, flush=True)
                save()
                continue
            rows[f"pcl-curly-mat/{a.gpu}/x{fl}"] = {k: s[k] for k in ("thickness_um", "porosity", "steps", "engine_s",
                                                                      "n_fibers", "max_overlap_frac", "device")}
            print("full", fl, rows[f"pcl-curly-mat/{a.gpu}/x{fl}"], flush=True)
            save()


if __name__ == "__main__":
    main()
