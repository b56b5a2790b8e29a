"""CPU vs GPU on the same scene, and GPU throughput of the mat engine.

    python tools/gpu_check.py [--size-um 100] [--full-um 1000] [--out gpu_check.json]

Runs a small mat on cpu and cuda:0 (same seed) and prints both summaries side by side: the
algorithm is the same, but float rounding differs (FMA contraction, atomic order in the
statistics), so deposits agree statistically, not bit for bit. Then times larger mats on cuda:0.
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402

KEYS = ("thickness_um", "svf", "dimensionless_thickness", "basis_weight_gsm", "n_fibers", "n_beads",
        "max_overlap_frac", "steps", "wall_s", "engine_s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size-um", type=float, default=100.0)
    ap.add_argument("--full-um", type=float, nargs="*", default=[300.0, 1000.0])
    ap.add_argument("--ks", type=float, default=1e17)
    ap.add_argument("--out", default="gpu_check.json")
    a = ap.parse_args()
    rows = {}
    base = wf.load_scene("ps-mat").with_overrides({"fibers.spring_N_m_kg": a.ks})
    small = base.with_overrides({"domain.size_um": [a.size_um, a.size_um]})
    tiny = base.with_overrides({"domain.size_um": [30.0, 30.0], "fibers.basis_weight_gsm": 0.5})
    for dev in ("cpu", "cuda:0"):
        wf.run(tiny, device=dev)  # compile and load the kernels before timing
        s = wf.run(small, device=dev).summary
        rows[f"small/{dev}"] = {k: s[k] for k in KEYS} | {"device": s["device"]}
        print(dev, json.dumps(rows[f"small/{dev}"]), flush=True)
    from warpfiber.mat.bending import BendingTest
    for dev in ("cpu", "cuda:0"):
        r = BendingTest(420e-9, 10e-6, 5e18, 8e6, 1145.0, device=dev).deflect(0.2e-6)
        rows[f"bending/{dev}"] = {"force_N": r.force, "steps": r.steps}
        print("bending", dev, rows[f"bending/{dev}"], flush=True)
    for L in a.full_um:
        sc = base.with_overrides({"domain.size_um": [L, L]})
        t0 = time.perf_counter()
        s = wf.run(sc, device="cuda:0").summary
        s["bead_steps_per_s"] = s["steps"] * s["n_beads"] / s["n_fibers"] / s["engine_s"]
        rows[f"mat{L:g}/cuda:0"] = {k: s[k] for k in KEYS + ("bead_steps_per_s", "device")}
        print(L, json.dumps(rows[f"mat{L:g}/cuda:0"]), f"{time.perf_counter() - t0:.1f}s", flush=True)
    Path(a.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
