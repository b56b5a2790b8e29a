#!/bin/bash
# Issue 23 item 5 on a GPU, in the background; results in /tmp/gpuwork (collect as gpu_run_all.sh says): the curly
# PCL mat (pcl-curly-mat's physics) at 500 µm with 16 curls in flight, to set beside the CPU's serial 500 µm mat
# (docs/calibration.md, "Fig. 3.9c: the finite-size check"): 16 in flight on 0.25 mm² is the density of 64 on 1 mm².
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
timeout 900 python3 tools/finite_size.py --scene pcl-curly-mat --sizes 500 --seeds 1 --device cuda:0 --progress \
    --set solver.fibers_in_flight=16 -o $W/curly_fs_gpu.jsonl > $W/log_curly.txt 2>&1
echo done > $W/DONE
