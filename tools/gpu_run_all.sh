#!/bin/bash
# Every GPU case of the open items, one after another (timings undisturbed), in the background; results in
# /tmp/gpuwork. On the device, after the three install calls (README of ../shared/gpu):
#   setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# then collect /tmp/gpuwork/* with `sleep N; cp /tmp/gpuwork/* $OUT/` calls (the machine is released after 30 s
# idle; at most ~8 files come back per call). Updated 2026-12-22 after the first GPU start in eight sessions:
# what that run measured is in docs/performance.md, "GPU, fifth run"; this is what it left.
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
# issue 25: the 1 mm² × 100 µm box at 0.75 µm (236 M nodes, 38 GB) with the (19, nodes) populations; the 256³
# bandwidth again; issue 24 item 6: 256 batched jets with the host's per-frame work cut; the Coulomb kernel;
# issue 26: render and flow CPU = GPU parity
timeout 420 python3 tools/gpu_parity2.py --device cuda:0 --big --out $W/gpu2.json > $W/gpu2.log 2>&1
echo "gpu2 rc=$?" >> $W/status.txt
# issue 24 item 2: does the cone jet's whipping keep growing past 50 µm? (50 µm on the H100: 79 s, envelope
# 1.39 cm; 25 µm did not finish in 500 s: 11.5 of ~15.6 ms)
timeout 1000 python3 tools/jet_convergence.py --scene ps-cone-jet --levels 25:8000 --integrators symplectic \
    --device cuda:0 --set jet.collect_ms=10 --max-wall 950 --out $W/cone25_gpu.jsonl > $W/cone25.log 2>&1
echo "cone25 rc=$?" >> $W/status.txt
# (2026-12-22, sixth run) render and the full bench were measured in the fifth run; they come last, if time is left
# issue 26: the 4.35 M-bead top view (the host's part was cut from 3.14 to 2.32 s on a CPU core since)
timeout 200 python3 tools/render_bench.py --device cuda:0 --out $W/render_bench_gpu.json > $W/render.log 2>&1
echo "render rc=$?" >> $W/status.txt
# every bench row on the GPU (the rows' errors against their references; throughput)
timeout 600 python3 -m warpfiber bench --device cuda:0 --json -o $W/bench_gpu.json > $W/bench.log 2>&1
echo "bench rc=$?" >> $W/status.txt
echo done > $W/DONE
