"""The 1 mm² calibrated ps-mat (implicit, 64 in flight) on cuda:0: wall time and statistics
(tools/gpu_run_all.sh runs it on this code and on the pre-refactor code in .gpu/old).

    python tools/gpu_flight.py TAG      # writes /tmp/gpuwork/flight_TAG.json
"""
import json, sys, time
import warpfiber as wf
tag = sys.argv[1]
print("warpfiber from", wf.__file__, flush=True)
base = wf.load_scene("ps-mat").with_overrides({"solver.integrator": "implicit", "fibers.spring_N_m_kg": "calibrated-1mm",
                                               "solver.fibers_in_flight": 64})
wf.run(base.with_overrides({"domain.size_um": [120.0, 120.0], "fibers.basis_weight_gsm": 0.5}), device="cuda:0")  # compile
out = {}
for L in (1000.0,):
    t0 = time.perf_counter()
    s = wf.run(base.with_overrides({"domain.size_um": [L, L]}), device="cuda:0").summary
    out[f"{tag}/{L:g}"] = {k: s.get(k) for k in ("engine_s", "steps", "thickness_um", "thickness_caliper_um", "svf",
                                                   "n_fibers", "max_overlap_frac", "n_unsettled", "device")}
    out[f"{tag}/{L:g}"]["wall_s"] = time.perf_counter() - t0
    print(json.dumps(out), flush=True)
import os
os.makedirs("/tmp/gpuwork", exist_ok=True)
import os  # noqa: E402

os.makedirs("/tmp/gpuwork", exist_ok=True)
json.dump(out, open(f"/tmp/gpuwork/flight_{tag}.json", "w"), indent=1)
