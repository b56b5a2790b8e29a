"""Single-fibre three-point bending of the bead chain (dissertation Figs. 3.7–3.8).

    python tools/bending_pcl.py                              # F–δ of a 420 nm PCL fibre, κ_s = 5e18
    python tools/bending_pcl.py --ks 1e19 --kd 8e6 --deflections-um 0.1 0.2 0.5 1
    python tools/bending_pcl.py --target-slope 0.3 --at-um 0.5   # inverse: κ_s for a slope (N/m)
    python tools/bending_pcl.py --youngs-GPa 1.0 --at-um 0.5     # inverse: κ_s matching a beam

420 nm fibre, supports 10 µm apart (clamped: "fixed between two rigid supports"), mid-span
displacement control. Prints F, δ and the secant slope F/δ; the last column is the slope of an
Euler–Bernoulli beam of modulus --youngs-GPa for comparison (192 E I / L³ clamped, 48 E I / L³
pinned). Writes JSON to --out. At rest κ_d plays no role and F ∝ κ_s (see warpfiber/mat/bending.py).
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpfiber.mat.bending import BendingTest  # noqa: E402


def beam_slope(E, d, span, supports):
    inertia = math.pi * d ** 4 / 64
    return (192.0 if supports == "clamped" else 48.0) * E * inertia / span ** 3


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--diameter-nm", type=float, default=420.0)
    ap.add_argument("--span-um", type=float, default=10.0)
    ap.add_argument("--ks", type=float, default=5e18, help="N/(m·kg) (the reference for the inverse)")
    ap.add_argument("--kd", type=float, default=8e6, help="N·s/(m·kg)")
    ap.add_argument("--density", type=float, default=1145.0, help="kg/m³ (PCL)")
    ap.add_argument("--supports", choices=["clamped", "pinned"], default="clamped")
    ap.add_argument("--deflections-um", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.5, 1.0])
    ap.add_argument("--youngs-GPa", type=float, default=None, help="beam modulus to compare with / match")
    ap.add_argument("--target-slope", type=float, default=None, help="N/m: find κ_s giving this F/δ")
    ap.add_argument("--at-um", type=float, default=0.5, help="deflection at which the slope is matched")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="bending_pcl.json")
    a = ap.parse_args()
    d, span = a.diameter_nm * 1e-9, a.span_um * 1e-6
    t0 = time.perf_counter()
    test = BendingTest(d, span, a.ks, a.kd, a.density, a.supports, device=a.device)
    rows = [{"deflection_um": r.deflection * 1e6, "force_nN": r.force * 1e9, "slope_N_m": r.slope, "steps": r.steps}
            for r in test.curve([x * 1e-6 for x in a.deflections_um])]
    beam = beam_slope(a.youngs_GPa * 1e9, d, span, a.supports) if a.youngs_GPa else None
    print(f"{a.diameter_nm:g} nm fibre, {a.span_um:g} µm {a.supports} span, {test.n_seg} segments, "
          f"κ_s = {a.ks:.3g} s⁻², κ_d = {a.kd:.3g} s⁻¹, dt = {test.dt:.3g} s")
    print(f"{'δ (µm)':>8} {'F (nN)':>11} {'F/δ (N/m)':>11}" + (f" {'beam (N/m)':>11}" if beam else ""))
    for r in rows:
        print(f"{r['deflection_um']:8.3g} {r['force_nN']:11.4g} {r['slope_N_m']:11.4g}"
              + (f" {beam:11.4g}" if beam else ""))
    # log-log slope between the first two points: 3 for the bead chain's cubic response
    if len(rows) > 1:
        p = math.log(rows[1]["force_nN"] / rows[0]["force_nN"]) / math.log(rows[1]["deflection_um"]
                                                                             / rows[0]["deflection_um"])
        print(f"F ∝ δ^{p:.2f} at small δ (a beam gives δ^1)")
    out = {"diameter_m": d, "span_m": span, "ks": a.ks, "kd": a.kd, "supports": a.supports, "dt_s": test.dt,
           "curve": rows, "beam_slope_N_m": beam}
    target = a.target_slope if a.target_slope is not None else beam
    if target is not None:
        ref = test.deflect(a.at_um * 1e-6)
        ks = a.ks * target / ref.slope
        check = BendingTest(d, span, ks, a.kd, a.density, a.supports, device=a.device).deflect(a.at_um * 1e-6)
        print(f"inverse: κ_s = {ks:.4g} s⁻² gives F/δ = {check.slope:.4g} N/m at δ = {a.at_um:g} µm "
              f"(target {target:.4g})")
        out["inverse"] = {"target_slope_N_m": target, "at_m": a.at_um * 1e-6, "ks": ks, "check_slope_N_m": check.slope}
    out["wall_s"] = time.perf_counter() - t0
    Path(a.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
