"""Memory throughput of the mats' bead-update kernel (``integrate_chains``) against the device's
bandwidth.

    python tools/kernel_bandwidth.py [--device cuda:0] [--beads 4000000] [--reps 200] [--out kernel_bandwidth.json]

Lays out ``--beads`` beads as chains of 333 (the 1 mm² ps-mat's fibres), all active, and times
``--reps`` launches of the explicit Kelvin–Voigt bead update after a warm-up. Bytes per bead are
counted as the compulsory traffic (each array element read or written once: x, v in and out as
vec3d, first, last, chain as int32, rest1, rest2 as float64, the active flag of the chain
negligible) = 4 × 24 + 3 × 4 + 2 × 8 = 124 B; neighbour reads hit the cache. Prints the table and
writes JSON with the fraction of the nominal bandwidth of the named device (from a small table of
datasheet values; pass ``--peak-GBs`` for others).
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from warpfiber.kernels.chain import integrate_chains

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

NOMINAL_GBS = {"H100 80GB HBM3": 3350.0, "H100 PCIe": 2000.0, "H200": 4800.0, "A100-SXM4-80GB": 2039.0}
BYTES_PER_BEAD = 4 * 24 + 3 * 4 + 2 * 8


def main():
    from warpfiber.device import init_warp
    from warpfiber.mat.solver import ChainModel

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--beads", type=int, default=4_000_000)
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--peak-GBs", type=float, default=0.0)
    ap.add_argument("--out", default="kernel_bandwidth.json")
    a = ap.parse_args()
    wp = init_warp()

    m = 333
    n_ch = max(1, a.beads // m)
    n = n_ch * m
    first = np.repeat(np.arange(n_ch) * m, m)
    model = ChainModel(first, first + m - 1, np.full(n, 3e-6), np.full(n, 6e-6), np.full(n, 1.5e-6), a.device)
    x = np.zeros((n, 3))
    x[:, 0] = (np.arange(n) % m) * 3e-6
    x[:, 1] = (np.arange(n) // m) * 10e-6
    xs = [wp.array(x, dtype=wp.vec3d, device=a.device) for _ in range(2)]
    vs = [wp.zeros(n, dtype=wp.vec3d, device=a.device) for _ in range(2)]
    on = wp.ones(n_ch, dtype=wp.int32, device=a.device)
    acc = wp.vec3d(0.0, 0.0, -1.1e5)

    dt_dev = wp.full(1, 1e-11, dtype=wp.float64, device=a.device)
    ks = wp.full(n_ch, 2e19, dtype=wp.float64, device=a.device)  # κ_s per chain

    def launch(i):
        s, t = i % 2, (i + 1) % 2
        wp.launch(integrate_chains, n, inputs=[xs[s], vs[s], model.first, model.last, model.rest1, model.rest2,
                                                 ks, 1e8, acc, dt_dev, model.chain, on],
                  outputs=[xs[t], vs[t]], device=a.device)

    for i in range(10):
        launch(i)
    wp.synchronize_device(a.device)
    with wp.ScopedCapture(device=a.device) as cap:  # replay as a graph: no Python launch overhead
        for i in range(a.reps):
            launch(i)
    wp.capture_launch(cap.graph)
    wp.synchronize_device(a.device)
    t0 = time.perf_counter()
    wp.capture_launch(cap.graph)
    wp.synchronize_device(a.device)
    per = (time.perf_counter() - t0) / a.reps
    gbs = n * BYTES_PER_BEAD / per / 1e9
    name = wp.get_device(a.device).name
    peak = a.peak_GBs or next((v for k, v in NOMINAL_GBS.items() if k in name), 0.0)
    row = {"device": a.device, "device_name": name, "beads": n, "us_per_launch": per * 1e6,
           "bead_updates_per_s": n / per, "bytes_per_bead": BYTES_PER_BEAD, "GB_per_s": gbs,
           "nominal_GB_per_s": peak, "fraction_of_nominal": gbs / peak if peak else None}
    for k, v in row.items():
        print(f"{k:<22} {v}")
    Path(a.out).write_text(json.dumps(row, indent=1))


if __name__ == "__main__":
    main()
