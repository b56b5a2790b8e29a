#!/bin/bash
# Curly PCL mats (pcl-curly-mat's physics) at 200 µm with several curls in flight on a GPU, in the background;
# results in /tmp/gpuwork (collect as gpu_run_all.sh says), to set beside the CPU's serial and in-flight mats of
# the same seeds (docs/calibration.md, "Curls in flight"): is the in-flight mat's excess thickness a property of
# the density in flight (the same on a CPU) and how does it scale with it?
#   bash tools/gpu_curly.sh [K:SEED ...]     (default: 2:1 4:2 2:2)
# Rows in tools/finite_size.py's form, one file per K (resumable: a row already there is skipped).
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
cases=${@:-2:1 4:2 2:2}
for c in $cases; do
    k=${c%%:*}; s=${c##*:}
    python3 tools/finite_size.py --scene pcl-curly-mat --sizes 200 --seeds 1 --first-seed "$s" --device cuda:0 \
        --set solver.fibers_in_flight="$k" -o $W/curly_k${k}_gpu.jsonl > $W/log_curly_k${k}_s${s}.txt 2>&1
done
echo done > $W/DONE
