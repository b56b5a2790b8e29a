#!/bin/bash
# Every GPU case of the open items, in the background; results in /tmp/gpuwork. On the device, after the
# three install calls (README of ../shared/gpu):
#   setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# then collect /tmp/gpuwork/* with `sleep N; cp /tmp/gpuwork/* $OUT/` calls (the machine is released after 30 s
# idle). Updated 2026-12-24 (fourteenth session): the viscous bending's cyclic-reduction solve against the sweep
# on the card (tools/gpu_bend.py), then ps-cone-jet with viscous bending over its 10 ms window at 50 and 25 µm
# insertion (issue 24 items 2 and 4: does the bending resistance make the whipping converge?), both at once
# (GPU_LEVELS="50" for one; GPU_SKIP_CHECK=1 skips the solve check). A 1 mm start-up column
# (GPU_START_UM, the scene's is 2 mm): the same stream within 0.5 % (d) and 3.6 % (v) at 100-200 µm on the CPU,
# in 2.4x fewer steps, since the 2 mm column's crumpled top holds the step down (docs/jet.md). The 2026-12-24 run
# was lost (the machine was taken back): run this first next time. Since the fifteenth session each level is a
# batch of four identical jets with probe planes 2, 5, 10 and 20 mm above the collector (the stream's mass-weighted
# speed and diameter there; the planes only record, so the four are one jet). The 25 µm run of 2026-12-24 (16th
# session) was lost after 1,150 s when the machine was taken back: since then each run appends progress lines
# (cone_bend_L.jsonl.progress.jsonl, every GPU_PROGRESS s) for the polling calls to copy.
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
[ -n "$GPU_SKIP_CHECK" ] || timeout 300 python3 tools/gpu_bend.py --device cuda:0 --out $W/bend_solve.json > $W/log_bend.txt 2>&1
echo "bend done" >> $W/status.txt
for L in ${GPU_LEVELS:-50 25}; do
  timeout 1700 python3 tools/jet_convergence.py --scene ps-cone-jet --levels $L:8000 --integrators symplectic \
    --set jet.collect_ms=10 jet.viscous_bending=true jet.initial_length_um=${GPU_START_UM:-1000} --device cuda:0 --max-wall ${GPU_MAX_WALL:-1500} \
    --probe-mm 2 5 10 20 --progress ${GPU_PROGRESS:-60} \
    --out $W/cone_bend_$L.jsonl > $W/log_cone_$L.txt 2>&1 &
done
wait
echo done > $W/DONE
