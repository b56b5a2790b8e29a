"""The thirteenth session's contact-kernel changes on a GPU (one bead a thread there, all of them on a CPU; a
curl's own band left out of its list and proven out of reach each step):

    python tools/gpu_band.py [--device cuda:0] [--out gpu_band.json]

1. An explicit ps-mat (100 µm, κ_s 1e17, serial) on the CPU and on the device: the contact kernel's two thread
   layouts, which earlier GPU runs found bit-identical for this mat (docs/performance.md, "GPU, fifth run").
2. A quarter-scale curly mat on the device with the band listed and left out (MobileContactList.band 0 / 2):
   identical positions, the reruns counted, the engine times.
Prints one line per case and writes JSON.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warpfiber as wf  # noqa: E402
from warpfiber.bench import CURLY  # noqa: E402
from warpfiber.device import device_name  # noqa: E402
from warpfiber.mat import MatConfig, MatEngine  # noqa: E402
from warpfiber.mat import solver as S  # noqa: E402


def mat(scene, device):
    eng = MatEngine(MatConfig.from_scene(scene), device)
    t = time.perf_counter()
    eng.run()
    return eng, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--out", default="gpu_band.json")
    a = ap.parse_args()
    out = {}
    ps = wf.load_scene("ps-mat").with_overrides({"domain.size_um": [100.0, 100.0], "fibers.basis_weight_gsm": 2.0,
                                                 "fibers.spring_N_m_kg": 1e17, "solver.integrator": "symplectic"})
    (cpu, t_cpu), (gpu, t_gpu) = mat(ps, "cpu"), mat(ps, a.device)
    xc, xg = cpu.deposit.numpy()["x"], gpu.deposit.numpy()["x"]
    out["explicit_ps_mat"] = {"steps_cpu": cpu.solver.steps, "steps_gpu": gpu.solver.steps, "cpu_s": t_cpu, "gpu_s": t_gpu,
                              "identical": bool(xc.shape == xg.shape and np.array_equal(xc, xg)),
                              "max_diff_m": float(np.abs(xc - xg).max()) if xc.shape == xg.shape else None,
                              "beads_per_thread_gpu": gpu.solver.beads_per_thread}
    print("explicit ps-mat", out["explicit_ps_mat"], flush=True)
    text = CURLY.replace("{w}", "0.3").replace("{search}", "grid")
    runs = {}
    for band in (0, 2):
        S.MobileContactList.band = band
        runs[band] = mat(wf.Scene.from_toml(text), a.device)
    S.MobileContactList.band = 2
    x0, x2 = runs[0][0].deposit.numpy()["x"], runs[2][0].deposit.numpy()["x"]
    out["curl_band"] = {"steps": [runs[b][0].solver.steps for b in (0, 2)], "seconds": [runs[b][1] for b in (0, 2)],
                        "reruns": runs[2][0].solver.band_reruns,
                        "identical": bool(x0.shape == x2.shape and np.array_equal(x0, x2))}
    print("curl band", out["curl_band"], flush=True)
    out["device"] = device_name(a.device)
    Path(a.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
