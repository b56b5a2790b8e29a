#!/bin/bash
# Prepared 2026-12-17 for issue 28 / issue 27 GPU parity; never run (no device started). On the device, after the
# three install calls: setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &  then collect
# /tmp/gpuwork/*.json. The pre-refactor code goes in .gpu/old: git archive 05a99ed warpfiber kernels scenes | tar -x -C .gpu/old
# every GPU case, one after another (timings undisturbed), in the background; results in /tmp/gpuwork
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
timeout 420 python3 tools/gpu_check.py --sections mat dust export jet --size-um 100 --full-um --dust-um 150 \
    --no-dust-gpu-serial --export-um 300 --out $W/gpu_check_new.json > $W/gpu_check_new.log 2>&1
echo "gpu_check rc=$?" >> $W/status.txt
timeout 300 python3 tools/gpu_flight.py new > $W/flight_new.log 2>&1
echo "flight new rc=$?" >> $W/status.txt
PYTHONPATH=/tmp/site:$PWD/.gpu/old timeout 300 python3 tools/gpu_flight.py old > $W/flight_old.log 2>&1
echo "flight old rc=$?" >> $W/status.txt
# issue 25: the flow solve on the GPU (MLUPS, CPU parity on the small arrays, the media study incl. PCL)
timeout 300 python3 tools/flow_convergence.py --device cuda:0 --radii 4,8,16,32 --out $W/flow_convergence_gpu.json > $W/flow_conv.log 2>&1
echo "flow conv rc=$?" >> $W/status.txt
timeout 900 python3 tools/flow_media.py --device cuda:0 --cases ps,spacer,dust --size-um 200 --spacer-size-um 300 --out $W/flow_media_gpu.jsonl > $W/flow_media.log 2>&1
echo "flow media rc=$?" >> $W/status.txt
# issue 26: the 4.35 M-bead top view at 2048² on the GPU
timeout 300 python3 tools/render_bench.py --device cuda:0 --out $W/render_bench_gpu.json > $W/render.log 2>&1
echo "render rc=$?" >> $W/status.txt
# issue 24 item 6: batched jets as Coulomb pairs per second (JETSPIN's published GPU rate ~8e9 pairs/s, A30)
timeout 400 python3 tools/jet_batch_bench.py --device cuda:0 --jets 1 16 64 256 --ms 12 -o $W/jet_batch_gpu.json > $W/jet_batch.log 2>&1
echo "jet batch rc=$?" >> $W/status.txt
# issue 24 item 2: does the cone jet's whipping keep growing past 50 µm? (10 ms window, dried segments left whole;
# CPU: 200 / 100 / 50 µm envelope 0.44 / 0.74 / 1.38 cm, docs/jet.md "What threw the 50 µm jet back")
timeout 900 python3 tools/jet_convergence.py --scene ps-cone-jet --levels 50:8000 25:8000 --integrators symplectic \
    --device cuda:0 --set jet.collect_ms=10 --max-wall 800 --out $W/cone_fine_gpu.jsonl > $W/cone_fine.log 2>&1
echo "cone fine rc=$?" >> $W/status.txt
echo done > $W/DONE
