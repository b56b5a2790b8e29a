#!/bin/bash
# Every GPU case of the open items, in the background; results in /tmp/gpuwork. On the device, after the
# three install calls (README of ../shared/gpu):
#   setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# then collect /tmp/gpuwork/* with `sleep N; cp /tmp/gpuwork/* $OUT/` calls (the machine is released after 30 s
# idle). Updated 2026-12-23 (thirteenth session): the contact kernel's thread layouts (one bead a thread on a
# GPU, all on a CPU) and a curl's band left out of its list, checked on the card (tools/gpu_band.py); then the
# quick bench on the card (its rows are kept section by section if the time runs out).
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
timeout 420 python3 tools/gpu_band.py --device cuda:0 --out $W/gpu_band.json > $W/log_band.txt 2>&1
echo "band done" >> $W/status.txt
timeout 600 python3 -m warpfiber bench --quick --device cuda:0 -o $W/bench_quick_cuda.json > $W/log_bench.txt 2>&1
echo done > $W/DONE
