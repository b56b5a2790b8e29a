#!/bin/bash
# Curly PCL mats (pcl-curly-mat's physics) at 200 µm with several curls in flight on a GPU, in the background;
# results in /tmp/gpuwork (collect as gpu_run_all.sh says), to set beside the CPU's serial and in-flight mats of
# the same seeds (docs/calibration.md, "Curls in flight"): is the in-flight mat's excess thickness a property of
# the density in flight (the same on a CPU) and how does it scale with it?
#   bash tools/gpu_curly.sh [K:SEED ...]     (default: 2:1 4:2 2:2)
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
cases=${@:-2:1 4:2 2:2}
for c in $cases; do
    k=${c%%:*}; s=${c##*:}
    python3 - "$k" "$s" > $W/log_curly_k${k}_s${s}.txt 2>&1 <<'PY'
import json, subprocess, sys, time
k, s = sys.argv[1], sys.argv[2]
t0 = time.time()
p = subprocess.run(["python3", "-m", "warpfiber", "run", "pcl-curly-mat", "--device", "cuda:0", "--json", "--quiet",
                    "--set", "domain.size_um=[200,200]", "--set", f"solver.fibers_in_flight={k}",
                    "--set", f"scene.seed={s}", "-o", f"/tmp/gpuwork/curly_k{k}_s{s}.h5"], capture_output=True, text=True)
line = [l for l in p.stdout.splitlines() if l.startswith("{")]
rec = {"k": int(k), "seed": int(s), "rc": p.returncode, "wall_total_s": time.time() - t0}
rec.update(json.loads(line[-1]) if line else {"stderr": p.stderr[-3000:]})
open("/tmp/gpuwork/curly_flight_gpu.jsonl", "a").write(json.dumps(rec) + "\n")
PY
done
echo done > $W/DONE
