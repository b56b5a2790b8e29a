"""Resolution and time-step convergence of a jet's outputs (fibre diameter, deposition speed,
flight time, envelope): the same scene at coarser and finer insertion length / refinement length,
both integrators and two step safeties. Prints a table, appends JSON lines.

    python tools/jet_convergence.py [--scene ps-jet] [--levels 200:8000 100:4000 50:2000]
        [--safety 0.5 0.25] [--integrators rk4 symplectic] [--set KEY=VALUE ...] [--out docs/data/jet_convergence.jsonl]
        [--max-wall 1200] [--probe-mm 2 5 10] [--progress 60]

A level ``I:S`` is jet.insert_length_um = I, jet.max_segment_um = S (µm). Each run is capped at
``--max-wall`` seconds (reported as not finished). ``--probe-mm`` runs one jet per probe plane height
(jet.probe_height_mm) in one batch: the plane only records, so the jets are the same jet (on a GPU the
batch costs about what one jet does; on a CPU each jet costs its own), one row each. ``--progress S`` appends, every S seconds of wall time, where the batch has got to and the
summary of what has landed or crossed so far to ``<out>.progress.jsonl`` (a run on a lent machine that is
taken back still leaves its progress behind).
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.errors import SimulationError  # noqa: E402
from warpfiber.jet import JetBatch, JetConfig, jet_summary  # noqa: E402

KEYS = ("fiber_diameter_um", "deposition_velocity_m_s", "flight_time_ms", "envelope_diameter_cm",
        "fiber_diameter_median_um", "fiber_diameter_dry_median_um", "polymer_fraction_median",
        "deposition_velocity_median_m_s", "n_landed", "n_beads_max", "steps", "deposit_spread_cm", "fragment_fraction", "stream_flux_ratio", "stream_mass_ratio")


def one(scenes, max_wall, device, progress=None, progress_s=60.0):
    """One row per scene of ``scenes``, all run in one batch; every ``progress_s`` seconds a partial row per
    scene is appended to the file ``progress`` (if given)."""
    cfgs = [JetConfig.from_scene(sc) for sc in scenes]
    b = JetBatch(cfgs, device)
    t0 = time.perf_counter()
    t_last = t0

    def report():  # the summary of the log so far, one line per jet
        with open(progress, "a") as f:
            for j, cfg in enumerate(cfgs):
                row = {"wall_s": time.perf_counter() - t0, "simulated_ms": b.t[j] * 1e3, "n_beads": int(b.n[j]),
                       "probe_height_mm": cfg.probe_height * 1e3, "insert_length_um": cfg.insert_length * 1e6,
                       "steps": int(b.logs[j].steps), "dt_s": float(b.dt[j])}  # (a collapsing step shows here)
                if b.logs[j].first_land is None:  # (the summary starts at the first landing)
                    row["summary"] = "nothing landed yet"
                else:
                    s = jet_summary(cfg, b.logs[j], int(b.n[j]))
                    row.update({k: v for k, v in s.items() if k in KEYS or k.startswith("probe_")})
                f.write(json.dumps(row) + "\n")

    def unfinished(**extra):  # where the jet got to
        return [{"finished": False, **extra, "wall_s": time.perf_counter() - t0, "simulated_ms": b.t[0] * 1e3,
                 "tip_z_cm": float(b.h["x"][0, 0, 2] * 1e2), "n_beads": int(b.n[0])}] * len(cfgs)

    try:
        while b.frame():
            now = time.perf_counter()
            if progress and now - t_last > progress_s:
                report()
                t_last = now
            if now - t0 > max_wall:
                return unfinished()
    except SimulationError as e:  # a failed run is a result of the ladder too
        return unfinished(failed=str(e))
    rows = []
    for j, cfg in enumerate(cfgs):
        s = jet_summary(cfg, b.logs[j], int(b.n[j]))
        rows.append({"finished": True, "wall_s": time.perf_counter() - t0, **{k: s.get(k, float("nan")) for k in KEYS},
                     **{k: v for k, v in s.items() if k.startswith("probe_")}})  # the stream through the plane
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="ps-jet")
    ap.add_argument("--levels", nargs="+", default=["200:8000", "100:4000", "50:2000"])
    ap.add_argument("--safety", type=float, nargs="+", default=[0.5])
    ap.add_argument("--integrators", nargs="+", default=["rk4"])
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--max-wall", type=float, default=1200.0)
    ap.add_argument("--out", default="docs/data/jet_convergence.jsonl")
    ap.add_argument("--probe-mm", type=float, nargs="*", default=[])
    ap.add_argument("--progress", type=float, default=0.0, help="seconds between progress lines (0: none)")
    a = ap.parse_args()
    base = wf.load_scene(a.scene)
    if a.set:
        base = base.with_overrides(list(a.set))  # values read as TOML, like the CLI's --set
    print(f"{'level':>12} {'integrator':>10} {'safety':>6} " + " ".join(f"{k[:12]:>12}" for k in KEYS) + "   wall_s")
    for lev in a.levels:
        ins, seg = (float(v) for v in lev.split(":"))
        for integ in a.integrators:
            for saf in a.safety:
                sc = base.with_overrides({"jet.insert_length_um": ins, "jet.max_segment_um": seg,
                                          "solver.integrator": integ, "solver.dt_safety": saf})
                scs = [sc.with_overrides({"jet.probe_height_mm": h}) for h in a.probe_mm] or [sc]
                for sc, r in zip(scs, one(scs, a.max_wall, a.device, a.out + ".progress.jsonl" if a.progress else None, a.progress)):
                    row = {"scene": a.scene, "set": a.set, "insert_length_um": ins, "max_segment_um": seg,
                           "integrator": integ, "dt_safety": saf, "device": a.device, **r,
                           "jet": dict(sc["jet"])}  # every jet key as run: a scene edited later cannot blur the row
                    with open(a.out, "a") as f:
                        f.write(json.dumps(row) + "\n")
                    vals = " ".join(f"{r.get(k, float('nan')):>12.5g}" for k in KEYS) if r["finished"] else \
                        f"  {'failed' if 'failed' in r else 'not finished'}: {r['simulated_ms']:.3g} ms simulated, " \
                        f"tip at {r['tip_z_cm']:.3g} cm"
                    probe = f"  probe {r['probe_height_mm']:g} mm: {r.get('probe_speed_m_s', float('nan')):.4g} m/s, " \
                        f"{r.get('probe_diameter_dry_um', float('nan')):.4g} um" if "probe_height_mm" in r else ""
                    print(f"{lev:>12} {integ:>10} {saf:>6g} {vals}   {r['wall_s']:.1f}{probe}", flush=True)


if __name__ == "__main__":
    main()
