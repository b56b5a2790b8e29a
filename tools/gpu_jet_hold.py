"""ps-jet's stiffness check of every step on a device (issue 24 item 1; docs/jet.md "The step within a frame"):
the bundled ps-jet, alone and as an ensemble batch of members that differ only in the nozzle perturbation's
phase, each with and without `kernels/jet.py hold_for_stiffness` (``JetBatch.stiffness_hold``). Per run: the
flight time, the leading bead's landing speed, the dry diameter, the steps, the frames (each one host sync) and
the wall time, one JSON line each on stdout (and appended to ``--out``). The CPU ensemble at dt_safety 0.5 is in
docs/data/ps_jet_ensemble_stiffness_hold_cpu_2026-12-25.jsonl (the same phases): a device's members must match it
to the chaos's scatter, and its alone run the CPU's 6.87 ms.

    python tools/gpu_jet_hold.py --device cuda:0 [--members 8] [--only alone batch] [--out rows.jsonl]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402

KEYS = ("flight_time_ms", "deposition_velocity_m_s", "fiber_diameter_dry_um", "steps", "n_landed")


def spin(phases: list[float], device: str, hold: bool) -> dict:
    """One batch of ps-jet members (their phases, degrees) to the end of their runs."""
    base = wf.load_scene("ps-jet")
    cfgs = [JetConfig.from_scene(base.with_overrides({"jet.perturbation_phase_deg": p})) for p in phases]
    t0 = time.perf_counter()
    b = JetBatch(cfgs, device, fail_fast=False)
    b.stiffness_hold = hold
    frames = [0]

    def count(_):
        frames[0] += 1

    b.run(count)
    wall = time.perf_counter() - t0
    members = []
    for j, (p, c) in enumerate(zip(phases, cfgs)):
        lg = b.logs[j]
        row = {"phase_deg": p, "error": lg.error[:200]} if lg.error else {"phase_deg": p}
        if lg.first_land is not None:
            s = jet_summary(c, lg, int(b.n[j]))
            row.update({k: s[k] for k in KEYS})
        members.append(row)
    return {"device": device, "jets": len(phases), "stiffness_hold": hold, "frames": frames[0],
            "wall_s": round(wall, 2), "members": members}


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
