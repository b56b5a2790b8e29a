"""Hard cases: each runs stably (no NaN, overlap within tolerance) or stops with a clear reason.

    python tools/stress.py [--size-scale 1] [--only NAME ...] [--json stress.json]

Prints a table (case, what was asked, outcome, max_overlap_frac, the step, wall time) for
docs/reliability.md. "refused" and "error" rows show the message the user gets (exit 2 / 1):
those are the intended outcome where a case cannot run, never a silent result.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

MAT = {"fibers.spring_N_m_kg": 1e17, "fibers.basis_weight_gsm": 1.0}
CASES = [
    # name, bundled scene, overrides, what it tests
    ("stiff-springs", "ps-mat", {**MAT, "fibers.spring_N_m_kg": 3e20, "domain.size_um": [60.0, 60.0]},
     "κ_s 3e20 (dust's value) on fibres: automatic step from the stiffness"),
    ("stiff-damping", "ps-mat", {**MAT, "fibers.spring_N_m_kg": 3e20, "fibers.damping_N_s_m_kg": 3e12,
                                 "domain.size_um": [60.0, 60.0]}, "κ_d 3e12: infeasible explicit step, refused"),
    ("fast-impact", "ps-mat", {**MAT, "fibers.velocity_m_s": 50.0, "domain.size_um": [60.0, 60.0]},
     "50 m/s deposition"),
    ("thin-fibres", "ps-mat", {**MAT, "fibers.diameter_um": 0.1, "domain.size_um": [6.0, 6.0],
                               "fibers.basis_weight_gsm": 0.05}, "0.1 µm fibres at the 3 µm constants"),
    ("thin-fibres-scaled", "ps-mat", {**MAT, "fibers.diameter_um": 0.1, "domain.size_um": [6.0, 6.0],
                                      "fibers.basis_weight_gsm": 0.05, "fibers.spring_N_m_kg": 9e19,
                                      "fibers.damping_N_s_m_kg": 3e9, "fibers.field_force_N_kg": 3.3e6},
     "0.1 µm fibres, constants scaled to the 3 µm similarity groups"),
    ("thick-fibres", "ps-mat", {**MAT, "fibers.diameter_um": 10.0, "domain.size_um": [200.0, 200.0],
                                "fibers.basis_weight_gsm": 6.0}, "10 µm fibres"),
    ("tight-curls", "pcl-curly-mat", {"fibers.curl.R_um": 20.0, "fibers.curl.r_um": 8.0, "fibers.curl.a_um": 12.0,
                                      "domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 0.1},
     "curly fibres with tight loops (R 20, r 8, a 12 µm)"),
    ("big-spacers", "spacer-mat", {"spacers.diameter_um": 30.0, "spacers.basis_weight_gsm": 2.0,
                                   "fibers.basis_weight_gsm": 2.0, "fibers.spring_N_m_kg": 1e14,
                                   "solver.integrator": "symplectic", "domain.size_um": [120.0, 120.0]},
     "spacers 10× the fibre diameter"),
    ("in-flight-64", "ps-mat", {"domain.size_um": [200.0, 200.0], "solver.integrator": "implicit",
                                "solver.fibers_in_flight": 64},
     "64 calibrated fibres in flight at once, 200 µm (older fibres coming down onto younger ones)"),
    ("tall-dust", "dust-brick", {"dust.basis_weight_gsm": 100.0, "domain.size_um": [200.0, 200.0]},
     "100 g/m² of bricks (ballistic)"),
    ("tall-dust-dynamic", "dust-dandelion", {"dust.basis_weight_gsm": 100.0, "domain.size_um": [100.0, 100.0],
                                             "dust.mode": "dynamic"}, "100 g/m² of dandelions, time-stepped"),
    ("dust-stiff-bonds", "dust-brick", {"dust.mode": "dynamic", "dust.spring_N_m_kg": 3e20,
                                        "dust.damping_N_s_m_kg": 3e12, "dust.basis_weight_gsm": 0.5,
                                        "dust.velocity_m_s": 500.0, "domain.size_um": [60.0, 60.0]},
     "dynamic dust with κ_s 3e20, κ_d 3e12 (dt 5e-14 s; 500 m/s so the fall takes 1e5, not 1e7, steps)"),
    ("jet-25kV-5cm", "ps-jet", {"jet.voltage_kV": 25.0, "jet.distance_cm": 5.0}, "ps-jet at 25 kV and 5 cm"),
    # the same hard mats with the linearly implicit integrator (step bound by the contacts)
    ("stiff-springs-imp", "ps-mat", {**MAT, "fibers.spring_N_m_kg": 3e20, "domain.size_um": [60.0, 60.0],
                                     "solver.integrator": "implicit"}, "κ_s 3e20, implicit"),
    ("stiff-damping-imp", "ps-mat", {**MAT, "fibers.spring_N_m_kg": 3e20, "fibers.damping_N_s_m_kg": 3e12,
                                     "domain.size_um": [60.0, 60.0], "solver.integrator": "implicit"},
     "κ_s 3e20, κ_d 3e12, implicit (the damping is implicit too)"),
    ("tight-curls-imp", "pcl-curly-mat", {"fibers.curl.R_um": 20.0, "fibers.curl.r_um": 8.0,
                                          "fibers.curl.a_um": 12.0, "domain.size_um": [100.0, 100.0],
                                          "fibers.basis_weight_gsm": 0.1, "solver.integrator": "implicit"},
     "tight curls, implicit"),
    ("fast-impact-imp", "ps-mat", {**MAT, "fibers.velocity_m_s": 50.0, "domain.size_um": [60.0, 60.0],
                                   "solver.integrator": "implicit"}, "50 m/s deposition, implicit"),
]


def run_case(name, scene, overrides, scale):
    import warpfiber as wf

    ov = dict(overrides)
    if "domain.size_um" in ov:
        ov["domain.size_um"] = [v * scale for v in ov["domain.size_um"]]
    t0 = time.perf_counter()
    try:
        sc = wf.load_scene(scene).with_overrides(ov)
        s = wf.run(sc, device="cpu").summary
    except wf.BadInputError as e:
        return {"outcome": "refused (exit 2)", "message": str(e), "wall_s": time.perf_counter() - t0}
    except wf.SimulationError as e:
        return {"outcome": "error (exit 1)", "message": str(e), "wall_s": time.perf_counter() - t0}
    if sc["scene"]["kind"] == "jet":
        ok = all(math.isfinite(s[k]) and s[k] > 0 for k in ("fiber_diameter_um", "deposition_velocity_m_s"))
        return {"outcome": "ok" if ok else "BAD", "dt_s": None, "wall_s": time.perf_counter() - t0,
                "message": f"d_f {s['fiber_diameter_um']:.3g} µm, {s['deposition_velocity_m_s']:.3g} m/s, "
                           f"flight {s['flight_time_ms']:.3g} ms, {s['n_beads']} beads"}
    ok = s["max_overlap_frac"] <= 0.01
    return {"outcome": "ok" if ok else "OVERLAP", "max_overlap_frac": s["max_overlap_frac"],
            "dt_s": s.get("dt_s") or s.get("dt_max_s"), "n_unsettled": s.get("n_unsettled"),
            "thickness_um": s["thickness_um"], "svf": s["svf"], "wall_s": time.perf_counter() - t0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size-scale", type=float, default=1.0, help="multiply every domain size")
    ap.add_argument("--only", nargs="+")
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    print(f"{'case':<18} {'outcome':<18} {'overlap':>9} {'dt s':>9} {'wall s':>7}  what / message")
    for name, scene, ov, what in CASES:
        if a.only and name not in a.only:
            continue
        r = {"case": name, "what": what, **run_case(name, scene, ov, a.size_scale)}
        rows.append(r)
        ovl = f"{r['max_overlap_frac']:.1e}" if "max_overlap_frac" in r else "-"
        dt = f"{r['dt_s']:.2e}" if r.get("dt_s") else "-"
        print(f"{name:<18} {r['outcome']:<18} {ovl:>9} {dt:>9} {r.get('wall_s', 0):7.1f}  "
              f"{what}{(' — ' + r['message'][:300]) if 'message' in r else ''}", flush=True)
        if a.json:
            Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
