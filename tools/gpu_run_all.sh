#!/bin/bash
# Every GPU case of the open items, one after another (timings undisturbed), in the background; results in
# /tmp/gpuwork. On the device, after the three install calls (README of ../shared/gpu):
#   setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# then collect /tmp/gpuwork/* with `sleep N; cp /tmp/gpuwork/* $OUT/` calls (the machine is released after 30 s
# idle; at most ~8 files come back per call). Updated 2026-12-22 (tenth session): the sixth run's cases are in
# docs/performance.md, "GPU, sixth run"; this run checks the capsule-filtered contact lists.
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
# issue 23 item 4: the capsule-filtered lists, CPU = GPU and filter on = off; pcl-curly-mat's wall on the GPU
timeout 400 python3 tools/gpu_lists.py --full --out $W/gpu_lists.json > $W/gpu_lists.log 2>&1
echo "lists rc=$?" >> $W/status.txt
echo done > $W/DONE
