"""Second GPU pass of 2026-12-22 (issues 24 item 6, 25, 26): what the first pass left unmeasured. One JSON
file, one section after another, each section's failure recorded, not fatal.

    python tools/gpu_parity2.py [--device cuda:0] [--out gpu2.json] [--lbm-n 256] [--big]

- ``lbm``: D3Q19 stream-collide on an (n, n, n) box of random spheres (SVF ~0.1): MLUPS and the fraction
  of the card's nominal bandwidth at 152 B a node (19 float32 read + 19 written + the node's flag);
  ``--big`` adds a 1 mm² × 100 µm mat-sized box at 0.75 µm (1333 × 1333 × 133 nodes, ~38 GB).
- ``flow_parity``: a simple cubic sphere array solved to steady state on the CPU and on the device.
- ``render_parity``: the same small mat rendered (top and oblique) on the CPU and on the device, pixel by pixel.
- ``coulomb``: the jet's ``rates`` kernel alone on a batch of 256 jets × 1024 beads (pairs per second of the
  kernel, no host work), and ``jet_batch``: 256 jetspin-pvp jets to 12 ms end to end.
- ``jet_parity`` (not run by default): jetspin-pvp on the CPU and the device, 40 frames, then to its first landing.
"""
import argparse
import json
import math
import sys
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import warpfiber as wf  # noqa: E402

NOMINAL_GBS = {"H100 80GB HBM3": 3350.0, "H200": 4800.0, "H100 PCIe": 2000.0}


def spheres_box(n, phi=0.1, r=6.0, seed=1):
    rng = np.random.default_rng(seed)
    k = int(phi * n**3 / (4 / 3 * math.pi * r**3))
    c = rng.uniform(0, n, (k, 3))
    solid = np.zeros((n, n, n), bool)
    g = np.arange(n)
    for cz, cy, cx in c:  # periodic
        lo = [int(math.floor(v - r)) for v in (cz, cy, cx)]
        idx = [np.arange(l, l + int(2 * r) + 2) for l in lo]
        dz, dy, dx = [(ii - v)[:, None, None] if a == 0 else ((ii - v)[None, :, None] if a == 1 else (ii - v)[None, None, :])
                      for a, (ii, v) in enumerate(zip(idx, (cz, cy, cx)))]
        m = dz**2 + dy**2 + dx**2 <= r * r
        solid[np.ix_(idx[0] % n, idx[1] % n, idx[2] % n)] |= m
    del g
    return solid


def lbm_section(dev, n, big, out):
    import warp as wp
    from warpfiber.flow.lbm import LBM

    name = wp.get_device(dev).name
    nominal = next((v for k, v in NOMINAL_GBS.items() if k in name), None)
    shapes = [(n, n, n)] + ([(133, 1333, 1333)] if big else [])
    for shape in shapes:
        if shape == (n, n, n):
            solid = spheres_box(n)
        else:
            solid = np.zeros(shape, bool)
            solid[:, ::8, :] = True  # plates across y every 8 nodes: a stand-in solid, the cost is the same
        t0 = time.perf_counter()
        lbm = LBM(solid, dev)
        alloc = time.perf_counter() - t0
        lbm.step(1e-6, 5)
        wp.synchronize_device(dev)
        reps = 100 if lbm.n < 5e7 else 20
        t0 = time.perf_counter()
        lbm.step(1e-6, reps)
        wp.synchronize_device(dev)
        dt = time.perf_counter() - t0
        mlups = lbm.n * reps / dt / 1e6
        row = {"shape": shape, "nodes": lbm.n, "svf": float(solid.mean()), "steps": reps, "wall_s": dt,
               "alloc_s": alloc, "mlups": mlups, "bytes_per_node": 153, "GB_per_s": mlups * 1e6 * 153 / 1e9,
               "device": name}
        if nominal:
            row["fraction_of_nominal"] = row["GB_per_s"] / nominal
        out.setdefault("lbm", []).append(row)
        print("lbm", json.dumps(row), flush=True)
        del lbm


def flow_parity_section(dev, out):
    from warpfiber.voxels import VoxelImage

    rows = {}
    s, R = 32, 8.0  # a simple cubic array of spheres, one per periodic cell, off-centre by a fraction of a voxel
    g = np.arange(s) + 0.5
    Z, Y, X = np.meshgrid(g, g, g, indexing="ij")
    img = VoxelImage(np.sqrt((X - s / 2 - 0.3) ** 2 + (Y - s / 2 - 0.1) ** 2 + (Z - s / 2 - 0.2) ** 2) <= R, 1.0)
    for d in ("cpu", dev):
        r = wf.flow(img, periodic_z=True, device=d, tol=1e-6)
        rows[d] = {k: r[k] for k in ("permeability_m2", "steps", "residual", "mlups", "wall_s")}
    rows["rel_diff_k"] = rows[dev]["permeability_m2"] / rows["cpu"]["permeability_m2"] - 1
    out["flow_parity"] = rows
    print("flow parity", json.dumps(rows), flush=True)


def render_parity_section(dev, out):
    from warpfiber.bench import synthetic_mat
    from warpfiber.render import render

    res = synthetic_mat(120.0, 3.0, 4.0, 1200.0, 78.0)
    rows = {}
    for view in ("top", "oblique"):
        imgs = {d: np.asarray(render(res, view=view, width=256, device=d)) for d in ("cpu", dev)}
        a, b = imgs["cpu"].astype(int), imgs[dev].astype(int)
        diff = np.abs(a - b).max(axis=-1)
        rows[view] = {"identical": bool((diff == 0).all()), "pixels_differing": int((diff > 0).sum()),
                      "pixels": int(diff.size), "max_channel_diff": int(diff.max()),
                      "coverage_cpu": float((a[..., 3] > 0).mean()), "coverage_dev": float((b[..., 3] > 0).mean())}
    out["render_parity"] = rows
    print("render parity", json.dumps(rows), flush=True)


def coulomb_section(dev, out):
    import warp as wp
    from warpfiber.jet import JetBatch, JetConfig

    base = wf.load_scene("jetspin-pvp")
    J, C = 256, 1024
    cfgs = [JetConfig.from_scene(base) for _ in range(J)]
    b = JetBatch(cfgs, dev, capacity=C, fail_fast=False)
    rng = np.random.default_rng(3)
    for j in range(J):  # a filled batch: C beads each along a jittered column
        b.h["x"][j, :C] = np.c_[rng.normal(0, 1e-3, C), rng.normal(0, 1e-3, C), np.linspace(0.01, 0.2, C)]
        b.h["vol"][j, :C] = b.h["vol0"][j, :C] = 1e-13
        b.h["G"][j, :C], b.h["theta"][j, :C] = cfgs[j].modulus, cfgs[j].relaxation_time
    b.n[:] = C
    b.upload()
    b.d["dt"].fill_(1e-9)
    b.rate_stage(0.0, "z", "k0")
    wp.synchronize_device(dev)
    reps = 20
    t0 = time.perf_counter()
    for _ in range(reps):
        b.rate_stage(0.0, "z", "k0")
    wp.synchronize_device(dev)
    dt = time.perf_counter() - t0
    row = {"jets": J, "beads_per_jet": C, "launches": reps, "wall_s": dt, "pairs_per_s": J * C * C * reps / dt,
           "us_per_launch": dt / reps * 1e6}
    out["coulomb_kernel"] = row
    print("coulomb", json.dumps(row), flush=True)


def jet_parity_section(dev, out):
    """jetspin-pvp as bundled (JETSPIN's closure, its linear Coulomb regularisation, the closure's travel bound) on
    the CPU and on the device: 40 frames with the perturbation off (the same arithmetic up to FMA contraction), then
    the device alone to its first landing (CPU: 10.342 ms, 21.73 m/s, docs/jet.md "JETSPIN run here")."""
    from gpu_check import jet_cpu_vs_device  # (tools/, this script's folder)
    from warpfiber.jet import JetBatch, JetConfig

    sc = wf.load_scene("jetspin-pvp")
    same, tc, tg, dx = jet_cpu_vs_device(JetConfig.from_scene(sc.with_overrides({"jet.perturbation_amplitude_um": 0.0})),
                                         dev, frames=40)
    row = {"frames": 40, "same_bead_count": same, "t_cpu": tc, "t_dev": tg, "max_dx_m": dx}
    b = JetBatch([JetConfig.from_scene(sc)], dev)
    t0 = time.perf_counter()
    while b.logs[0].first_land is None and b.t[0] < 0.02:
        b.frame()
    lg = b.logs[0]
    row.update(first_arrival_ms=lg.first_land["t"] * 1e3 if lg.first_land else None,
               first_speed_m_s=float(np.linalg.norm(lg.landed_v[0])) if lg.landed_v else None,
               inserted=lg.inserted, steps=lg.steps, wall_to_first_s=time.perf_counter() - t0)
    out["jet_parity"] = row
    print("jet parity", json.dumps(row), flush=True)


def jet_batch_section(dev, out):
    import subprocess

    p = subprocess.run([sys.executable, str(Path(__file__).parent / "jet_batch_bench.py"), "--device", dev, "--jets",
                        "1", "64", "256", "--ms", "12"], capture_output=True, text=True, timeout=240)
    out["jet_batch"] = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    print("jet batch", p.stdout[-2000:], p.stderr[-500:], flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--out", default="gpu2.json")
    ap.add_argument("--lbm-n", type=int, default=256)
    ap.add_argument("--big", action="store_true")
    ap.add_argument("--sections", nargs="*", default=["lbm", "jet_batch", "coulomb", "render_parity", "flow_parity"])
    a = ap.parse_args()
    out = {"device": a.device}
    for s in a.sections:
        t0 = time.perf_counter()
        try:
            {"lbm": lambda: lbm_section(a.device, a.lbm_n, a.big, out),
             "flow_parity": lambda: flow_parity_section(a.device, out),
             "render_parity": lambda: render_parity_section(a.device, out),
             "coulomb": lambda: coulomb_section(a.device, out),
             "jet_batch": lambda: jet_batch_section(a.device, out),
             "jet_parity": lambda: jet_parity_section(a.device, out)}[s]()
        except Exception as e:  # noqa: BLE001  (a section's failure is a result too)
            out.setdefault("failed", {})[s] = f"{type(e).__name__}: {e}"
            traceback.print_exc()
        out.setdefault("section_s", {})[s] = time.perf_counter() - t0
        Path(a.out).write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
