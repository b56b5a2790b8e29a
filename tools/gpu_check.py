"""CPU vs GPU on the same scenes, and GPU throughput (mat engine, dynamic dust, export, jets).

    python tools/gpu_check.py [--sections mat dust export jet flight] [--size-um 100] [--full-um 1000] [--out gpu_check.json]
    python tools/gpu_check.py --sections flight --flight-um 1000 --flight 64 256   # fibres in flight on the GPU

Runs a small mat on cpu and cuda:0 (same seed) and prints both summaries side by side: the
algorithm is the same, but float rounding differs (FMA contraction, atomic order in the
statistics), so deposits agree statistically, not bit for bit. Then times larger mats on cuda:0.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.dust import spheres_by_body as bodies  # noqa: E402

KEYS = ("thickness_um", "svf", "dimensionless_thickness", "basis_weight_gsm", "n_fibers", "n_beads",
        "max_overlap_frac", "steps", "wall_s", "engine_s")


def dust_section(rows, size_um, gpu_serial=True):
    """Dynamic dust: CPU (one in flight) vs GPU (1024 in flight; and one, unless ``gpu_serial`` is
    off: latency-bound and slow), ballistic CPU vs GPU, same bodies."""
    base = wf.load_scene("dust-brick").with_overrides({"domain.size_um": [size_um, size_um]})
    out = {}
    combos = [("ballistic", "cpu", 1), ("ballistic", "cuda:0", 1), ("dynamic", "cpu", 1),
              ("dynamic", "cuda:0", 1), ("dynamic", "cuda:0", 1024)]
    for mode, dev, fl in combos if gpu_serial else [c for c in combos if c != ("dynamic", "cuda:0", 1)]:
        t0 = time.perf_counter()
        res = wf.run(base.with_overrides({"dust.mode": mode, "solver.bodies_in_flight": fl}), device=dev)
        out[(mode, dev, fl)] = res
        s = res.summary
        rows[f"dust{size_um:g}/{mode}/{dev}/x{fl}"] = r = {
            "wall_s": time.perf_counter() - t0, "steps": s["steps"], "n_particles": s["n_particles"],
            "thickness_um": s["thickness_um"], "svf": s["svf"], "svf_bulk": s["svf_bulk"],
            "max_overlap_frac": s["max_overlap_frac"], "device": s["device"]}
        print("dust", mode, dev, fl, json.dumps(r), flush=True)
    ref = bodies(out[("ballistic", "cpu", 1)])
    for key, res in out.items():
        dd = bodies(res) - ref
        dd[..., :2] -= np.round(dd[..., :2] / (size_um * 1e-6)) * size_um * 1e-6
        rows[f"dust{size_um:g}/{key[0]}/{key[1]}/x{key[2]}"]["max_body_shift_vs_cpu_ballistic_d"] = float(
            np.abs(dd).max() / 6e-6)
        print("  shift vs cpu ballistic", key, float(np.abs(dd).max() / 6e-6), flush=True)


def flight_section(rows, sizes, in_flight, devices):
    """The calibrated ps-mat (implicit, dt_safety 0.5, θ 0.6) with K fibres in flight on each
    device: wall time, serial steps, bead-steps/s, thickness and SVF (the statistics of K against
    one at a time: tools/mat_integrators.py --in-flight)."""
    base = wf.load_scene("ps-mat").with_overrides({"solver.integrator": "implicit"})
    for L in sizes:
        for dev in devices:
            for k in in_flight:
                sc = base.with_overrides({"domain.size_um": [L, L], "solver.fibers_in_flight": k})
                t0 = time.perf_counter()
                s = wf.run(sc, device=dev).summary
                rows[f"flight{L:g}/{dev}/x{k}"] = r = {
                    "wall_s": time.perf_counter() - t0, "engine_s": s["engine_s"], "steps": s["steps"],
                    "bead_steps_per_s": s["bead_steps"] / s["engine_s"], "thickness_um": s["thickness_um"],
                    "svf": s["svf"], "n_fibers": s["n_fibers"], "max_overlap_frac": s["max_overlap_frac"],
                    "n_unsettled": s["n_unsettled"], "device": s["device"]}
                print("flight", L, dev, k, json.dumps(r), flush=True)


def jet_cpu_vs_device(cfg, dev="cuda:0", frames=40):
    """(same bead count, t on the CPU (s), t on ``dev`` (s), max position difference (m) or None): one jet of
    ``cfg`` stepped ``frames`` frames on the CPU and on ``dev``."""
    from warpfiber.jet import JetBatch

    out = {}
    for d in ("cpu", dev):
        b = JetBatch([cfg], d)
        for _ in range(frames):
            b.frame()
        out[d] = (b.h["x"][0, : b.n[0]].copy(), float(b.t[0]))
    (xc, tc), (xg, tg) = out["cpu"], out[dev]
    same = xc.shape == xg.shape
    return bool(same), tc, tg, (float(abs(xc - xg).max()) if same else None)


def jet_section(rows):
    """A jet on cpu and cuda:0 before the bending instability (no perturbation, 40 frames: the same
    arithmetic up to FMA contraction), then a batch of 64 ps-jets on the GPU vs one at a time."""
    from warpfiber.bench import _jet_rows
    from warpfiber.jet import JetConfig

    sc = wf.load_scene("ps-jet").with_overrides({"jet.insert_length_um": 200.0, "jet.max_segment_um": 8000.0,
                                                 "jet.perturbation_amplitude_um": 0.0})
    same, tc, tg, dx = jet_cpu_vs_device(JetConfig.from_scene(sc))
    rows["jet/cpu_vs_gpu"] = {"same_bead_count": same, "t_cpu": tc, "t_gpu": tg, "max_dx_m": dx}
    print("jet cpu vs gpu", rows["jet/cpu_vs_gpu"], flush=True)
    for r in _jet_rows("cuda:0", "cuda:0", False):
        rows[f"{r['case']}/{r['variant']}"] = r
        print(r["case"], r["variant"], round(r["wall_s"], 2), f"{r['throughput']:.3g}", r["throughput_unit"],
              f"{r['error']:.3g}", flush=True)


def export_section(rows, tmp, full_um):
    """The distance field is order-independent (atomic min): CPU and GPU volumes must be identical."""
    from warpfiber.bench import synthetic_mat

    res = synthetic_mat(150.0, 0.8, 2.0, 1145.0, 28.8)
    files = {}
    for dev in ("cpu", "cuda:0"):
        wf.export(res, Path(tmp) / f"warm_{dev.replace(':', '')}.raw", device=dev)
        t0 = time.perf_counter()
        rep = wf.export(res, Path(tmp) / f"e_{dev.replace(':', '')}.raw", device=dev)
        files[dev] = Path(rep["files"][0]).read_bytes()
        rows[f"export150/{dev}"] = {"wall_s": time.perf_counter() - t0, "voxels": rep["voxels"],
                                    "voxel_solid_fraction": rep["voxel_solid_fraction"]}
        print("export", dev, rows[f"export150/{dev}"], flush=True)
    rows["export150/identical"] = files["cpu"] == files["cuda:0"]
    print("export cpu == gpu:", rows["export150/identical"], flush=True)
    for L in full_um:
        big = synthetic_mat(L, 0.8, 2.0, 1145.0, 28.8)
        t0 = time.perf_counter()
        rep = wf.export(big, Path(tmp) / "big.raw", device="cuda:0")
        rows[f"export{L:g}/cuda:0"] = {"wall_s": time.perf_counter() - t0, "voxels": rep["voxels"],
                                       "n_beads": len(big["beads/radius_m"])}
        print("export big", rows[f"export{L:g}/cuda:0"], flush=True)
        Path(rep["files"][0]).unlink()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size-um", type=float, default=100.0)
    ap.add_argument("--full-um", type=float, nargs="*", default=[300.0, 1000.0])
    ap.add_argument("--ks", type=float, default=1e17)
    ap.add_argument("--sections", nargs="+", default=["mat", "dust", "export", "jet"],
                    help="mat dust export jet flight")
    ap.add_argument("--dust-um", type=float, default=150.0)
    ap.add_argument("--no-dust-gpu-serial", action="store_true", help="skip dynamic dust one at a time on the GPU")
    ap.add_argument("--export-um", type=float, nargs="*", default=[1000.0])
    ap.add_argument("--flight-um", type=float, nargs="*", default=[200.0], help="flight section: domain sizes")
    ap.add_argument("--flight", type=int, nargs="*", default=[1, 16, 64], help="flight section: fibres in flight")
    ap.add_argument("--flight-devices", nargs="*", default=["cuda:0"])
    ap.add_argument("--out", default="gpu_check.json")
    a = ap.parse_args()
    rows = {}
    try:
        if "jet" in a.sections:
            jet_section(rows)
        if "flight" in a.sections:
            flight_section(rows, a.flight_um, a.flight, a.flight_devices)
        if "dust" in a.sections:
            dust_section(rows, a.dust_um, not a.no_dust_gpu_serial)
        if "export" in a.sections:
            import tempfile

            with tempfile.TemporaryDirectory() as tmp:
                export_section(rows, tmp, a.export_um)
    finally:
        Path(a.out).write_text(json.dumps(rows, indent=1))
    if "mat" not in a.sections:
        return
    base = wf.load_scene("ps-mat").with_overrides({"fibers.spring_N_m_kg": a.ks})
    small = base.with_overrides({"domain.size_um": [a.size_um, a.size_um]})
    tiny = base.with_overrides({"domain.size_um": [30.0, 30.0], "fibers.basis_weight_gsm": 0.5})
    for dev in ("cpu", "cuda:0"):
        wf.run(tiny, device=dev)  # compile and load the kernels before timing
        s = wf.run(small, device=dev).summary
        rows[f"small/{dev}"] = {k: s[k] for k in KEYS} | {"device": s["device"]}
        print(dev, json.dumps(rows[f"small/{dev}"]), flush=True)
    # polydisperse (issue 29): slots of different bead counts, κ_s per chain, PCR superblocks per slot on the GPU;
    # equal diameters must give the monodisperse GPU mat bit for bit, two diameters agree with the CPU statistically
    pd = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 2.0,
                                                 "solver.fibers_in_flight": 4})
    mono = wf.run(pd, device="cuda:0")
    same = wf.run(pd.with_overrides({"fibers.diameter_um": {"values": [3.0]}}), device="cuda:0")
    rows["polydisperse/equal-is-mono/cuda:0"] = bool(np.array_equal(mono["beads/position_m"], same["beads/position_m"]))
    for dev in ("cpu", "cuda:0"):
        s = wf.run(pd.with_overrides({"fibers.diameter_um": {"values": [2.0, 4.0]}}), device=dev).summary
        rows[f"polydisperse/{dev}"] = {k: s[k] for k in KEYS + ("fiber_diameter_sd_um",)} | {"device": s["device"]}
        print("polydisperse", dev, json.dumps(rows[f"polydisperse/{dev}"]), flush=True)
    from warpfiber.mat.bending import BendingTest
    for dev in ("cpu", "cuda:0"):
        r = BendingTest(420e-9, 10e-6, 5e18, 8e6, 1145.0, device=dev).deflect(0.2e-6)
        rows[f"bending/{dev}"] = {"force_N": r.force, "steps": r.steps}
        print("bending", dev, rows[f"bending/{dev}"], flush=True)
    for L in a.full_um:
        sc = base.with_overrides({"domain.size_um": [L, L]})
        t0 = time.perf_counter()
        s = wf.run(sc, device="cuda:0").summary
        s["bead_steps_per_s"] = s["steps"] * s["n_beads"] / s["n_fibers"] / s["engine_s"]
        rows[f"mat{L:g}/cuda:0"] = {k: s[k] for k in KEYS + ("bead_steps_per_s", "device")}
        print(L, json.dumps(rows[f"mat{L:g}/cuda:0"]), f"{time.perf_counter() - t0:.1f}s", flush=True)
    Path(a.out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
