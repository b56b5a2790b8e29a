"""The energy budget of a jet (warpfiber/jet/energy.py EnergyAudit): where the energy the stream lands with
comes from, at each insertion length. Prints a table (J per kg fed after t = 0), appends one JSON line a run.

    python tools/jet_energy.py [--scene ps-cone-jet] [--levels 200:8000 100:4000] [--set KEY=VALUE ...]
        [--device cpu] [--out docs/data/jet_energy.jsonl] [--series 50]

A level ``I:S`` is jet.insert_length_um = I, jet.max_segment_um = S (µm). ``--series N`` keeps the
cumulative terms every N frames in the JSON line (``series``).
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402
from warpfiber.jet.energy import TERMS, EnergyAudit  # noqa: E402

COLS = TERMS + ("landed_kinetic", "dissipated_estimate", "residual")


def run(scene, device, series_every=0):
    cfg = JetConfig.from_scene(scene)
    b = JetBatch([cfg], device)
    audit = EnergyAudit(b)
    series = []
    t0 = time.perf_counter()
    while b.frame():
        if series_every and audit.frames[0] % series_every == 0:
            series.append({"t_ms": float(b.t[0]) * 1e3, "n": int(b.n[0]),
                           **{k: audit.totals[0][k] for k in TERMS + ("landed_kinetic", "landed_mass")}})
    wall = time.perf_counter() - t0
    rep = audit.report(0)
    s = jet_summary(cfg, b.logs[0], int(b.n[0]))
    return rep, s, wall, series


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="ps-cone-jet")
    ap.add_argument("--levels", nargs="+", default=["200:8000", "100:4000"])
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="docs/data/jet_energy.jsonl")
    ap.add_argument("--series", type=int, default=0)
    a = ap.parse_args()
    base = wf.load_scene(a.scene)
    if a.set:
        base = base.with_overrides(list(a.set))
    print("J per kg of solution fed after t = 0 (the start column's energy is E_start); the field's work rho_q V0/rho "
          "and the landed beads' rms speed for scale")
    print(f"{'level':>10} " + " ".join(f"{k[:11]:>11}" for k in COLS) + f" {'field_work':>11} {'landed_v_rms':>12} {'wall_s':>7}")
    for lev in a.levels:
        ins, seg = (float(v) for v in lev.split(":"))
        sc = base.with_overrides({"jet.insert_length_um": ins, "jet.max_segment_um": seg})
        rep, s, wall, series = run(sc, a.device, a.series)
        mass = rep["fed_mass"] or float("nan")
        print(f"{lev:>10} " + " ".join(f"{rep[k] / mass:>11.4g}" for k in COLS)
              + f" {rep['field_work_J_kg']:>11.4g} {rep.get('landed_speed_rms_m_s', float('nan')):>12.4g} {wall:>7.1f}",
              flush=True)
        row = {"scene": a.scene, "set": a.set, "insert_length_um": ins, "max_segment_um": seg, "device": a.device,
               "wall_s": wall, **{k: v for k, v in rep.items() if k != "now"}, "energies_now": rep["now"],
               "summary": {k: v for k, v in s.items() if isinstance(v, (int, float, str, bool))},
               "jet": dict(sc["jet"]), "series": series}
        with open(a.out, "a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
