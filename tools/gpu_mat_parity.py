"""The same small mats on the CPU and a GPU, side by side (summary keys and wall time): a change to the contact
kernel or the lists must leave the card's mats as close to the CPU's as before (the algorithm is the same;
rounding differs, FMA contraction and atomic order in the statistics, so the deposits agree statistically).

    python tools/gpu_mat_parity.py [--device cuda:0] [--out gpu_mat_parity.json]
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402

CASES = {  # small enough for a minute each on a CPU core
    "pcl-curly-mat": ("pcl-curly-mat", {"fibers.length_um": 150.0, "fibers.basis_weight_gsm": 0.3}),
    "ps-mat": ("ps-mat", {"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 1.0}),
    "spacer-mat": ("spacer-mat", {"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 1.0,
                                  "spacers.basis_weight_gsm": 0.5}),
    "ps-mat-in-flight-4": ("ps-mat", {"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 1.0,
                                      "solver.fibers_in_flight": 4}),
}
KEYS = ("steps", "thickness_um", "porosity", "n_fibers", "max_overlap_frac", "wall_s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--cases", nargs="*", default=list(CASES))
    ap.add_argument("--out", default="gpu_mat_parity.json")
    a = ap.parse_args()
    rows = []
    for name in a.cases:
        scene, over = CASES[name]
        row = {"case": name, "overrides": over}
        for dev in ("cpu", a.device):
            t0 = time.perf_counter()
            s = wf.run(wf.load_scene(scene).with_overrides(over), device=dev).summary
            row[dev] = {k: s.get(k) for k in KEYS} | {"total_s": time.perf_counter() - t0}
        rows.append(row)
        print(json.dumps(row), flush=True)
        Path(a.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
