"""ps-jet's stiffness check of every step on a device (issue 24 item 1; docs/jet.md "The step within a frame"):
the bundled ps-jet, alone and as an ensemble batch of members that differ only in the nozzle perturbation's
phase, each with and without `kernels/jet.py hold_for_stiffness` (``JetBatch.stiffness_hold``). Per run: the
frames (each one host sync), the wall time and each member's row as `tools/jet_ensemble.py` writes it (flight
time, landing speeds, dry diameter, steps), one JSON line each on stdout (and appended to ``--out``). The CPU
ensemble at dt_safety 0.5 is in docs/data/ps_jet_ensemble_stiffness_hold_cpu_2026-12-25.jsonl (the same phases):
a device's members must match it to the chaos's scatter, and its alone run the CPU's 6.87 ms.

    python tools/gpu_jet_hold.py --device cuda:0 [--members 8] [--only alone batch] [--out rows.jsonl]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from jet_ensemble import run_batch  # noqa: E402  (tools/)


def spin(phases: list[float], device: str, hold: bool) -> dict:
    """One batch of ps-jet members (their phases, degrees) to the end of their runs, at the bundled step."""
    scene = wf.load_scene("ps-jet")
    rows = run_batch(scene, phases, scene["solver"]["dt_safety"], device, stiffness_hold=hold)
    return {"device": device, "jets": len(phases), "stiffness_hold": hold, "frames": rows[0]["frames"],
            "wall_s": round(rows[0]["wall_s"] * len(phases), 2), "members": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--only", nargs="+", default=["alone", "batch"], choices=["alone", "batch"])
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    phases = [360.0 * k / a.members for k in range(a.members)]
    cases = ([([0.0], h) for h in (True, False)] if "alone" in a.only else []) + \
            ([(phases, h) for h in (True, False)] if "batch" in a.only else [])
    for ph, hold in cases:
        row = spin(ph, a.device, hold)
        line = json.dumps(row)
        print(line, flush=True)
        if a.out:
            with open(a.out, "a") as f:
                f.write(line + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
