"""The capillary force on a straight column: does a tension that weakens as a segment stretches (``jet.capillary =
"surface-energy"``) make alternating segment lengths grow? (docs/jet.md, "The capillary force".)

    python tools/jet_capillary_column.py [--ms 2] [--out jet_capillary_column.json]

A 10 mm column of 20 segments of 500 µm (radius 100 µm, α 0.07 N/m) with 1 µm of axial noise, no field to speak of
(1 V, 1e-6 C/m³), a fixed 20 ns step, for each capillary form and two fluids (θ 10 µs, μ 0.01 Pa·s; θ 1 ms, μ 1 Pa·s;
G = 1 kPa against α/(2a) = 350 Pa). Prints and writes, at each report time, the mean neighbour-to-neighbour
difference of the segment lengths over their mean, away from the free end (the alternation; the end retracts as a
liquid thread's does), the mean length, and the segment lengths. A
fix for the surface-energy form's grid-scale instability should keep the alternation near its start (0.25 %), as
Reneker's form does (it exerts no force on a straight column).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from warpfiber.jet import JetBatch, JetConfig  # noqa: E402

BASE = dict(voltage=1.0, distance=0.05, flow_rate=0.0, nozzle_radius=1e-4, cp0=0.2, density=1000.0,
            charge_density=1e-6, surface_tension=0.07, perturbation_frequency=0.0, perturbation_amplitude=0.0,
            gravity=0.0, evaporation=False, vapor_diffusivity=1e-5, vapor_excess=3e-4, air_nu=1.5e-5, air_density=0.0,
            viscosity_B=7.0, viscosity_m=0.1, solid_fraction=0.9, insert_length=5e-4, max_segment=float("inf"),
            coulomb_softening=0.0, collect_time=0.0, max_time=1.0, max_beads=1000, snapshot_interval=0.0,
            insertion=False, initial_length=10e-3, dt_fixed=2e-8)
FLUIDS = ((1e-5, 0.01), (1e-3, 1.0))  # (θ s, μ Pa·s)
SKIP_END = 5  # segments at the free end left out of the alternation (the end retracts: 4 collapse in 2 ms)


def lengths(b):
    x = b.h["x"][0, :int(b.n[0])]
    return np.linalg.norm(np.diff(np.vstack([x, b.nozzle[0][None]]), axis=0), axis=1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ms", type=float, default=2.0, help="simulated time, ms")
    ap.add_argument("--out", default="jet_capillary_column.json")
    a = ap.parse_args()
    rows = []
    for cap in ("surface-energy", "reneker"):
        for theta, mu in FLUIDS:
            b = JetBatch([JetConfig(**BASE, relaxation_time=theta, viscosity=mu, capillary=cap)], "cpu")
            n = int(b.n[0])
            b.h["x"][0, :n, 2] += np.random.default_rng(0).normal(scale=1e-6, size=n)
            b.upload()
            for t_end in np.array([0.25, 0.5, 1.0]) * a.ms * 1e-3:
                while b.t[0] < t_end and b.frame():
                    pass
                l = lengths(b)
                mid = l[SKIP_END:]  # the lowest segments retract (the free end): left out
                row = {"capillary": cap, "theta_s": theta, "viscosity_Pa_s": mu, "t_ms": float(b.t[0]) * 1e3,
                       "alternation": float(np.abs(np.diff(mid)).mean() / mid.mean()),
                       "mean_length_um": float(l.mean() * 1e6),
                       "lengths_um": np.round(l * 1e6, 1).tolist()}
                rows.append(row)
                print(f"{cap:15s} θ {theta:g} s μ {mu:g} Pa·s  t {row['t_ms']:.2f} ms  alternation {row['alternation']:.2e}"
                      f"  mean l {row['mean_length_um']:.0f} µm", flush=True)
    Path(a.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
