#!/bin/bash
# Every GPU case of the open items, in the background; results in /tmp/gpuwork. On the device, after the
# three install calls (README of ../shared/gpu):
#   setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# then poll with back-to-back `run` calls (the card is given back 30 s after a call ends, and the work with it) that
# print the JSON lines (only about one file of $OUT comes back: cat them instead). Written 2026-12-25 (twenty-sixth
# session) for the next lease, in this order:
#   1. tools/gpu_jet_hold.py: ps-jet alone and as a batch of 8, with and without the stiffness check, after the
#      frame's readbacks went through pinned mirrors (JetBatch._fetch). Before it, on an H100: 25.3 / 11.6 s alone,
#      31.5 / 24.5 s for the batch (docs/jet.md, "The step within a frame").
#   2. ps-jet's ensemble as one batch a step, 64 members at dt_safety 0.5 / 0.25 / 0.125 (tools/jet_ensemble.py
#      --batch): the leading bead's landing speed scatters 6-8 % a member, so 8 members could not resolve issue 24
#      item 1's 1 % in it; 64 can (se ~0.8 %).
#   3. The spacer sign's second point at 1 mm² (docs/filtration.md): 20 µm at 2 g/m² seeds
#      2-3, side by side with 2 (five runs on a card take ~2.5x as long as two: keep it to three).
# GPU_SKIP=1,2 skips those parts.
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
skip=",${GPU_SKIP},"
# 0. the jet batch's card path against the CPU (the pinned readbacks), as a test
timeout 300 python3 -m pytest -q tests/test_jet.py -k gpu_batch > $W/log_test_gpu.txt 2>&1
[[ $skip == *,1,* ]] || timeout 600 python3 tools/gpu_jet_hold.py --device cuda:0 --out $W/jet_hold.jsonl > $W/log_jet_hold.txt 2>&1
echo "jet hold done $(date +%T)" >> $W/progress.txt
[[ $skip == *,2,* ]] || timeout 1500 python3 tools/jet_ensemble.py --batch --device cuda:0 --members 64 \
    --dt-safety 0.5 0.25 0.125 -o $W/ps_jet_ens64.jsonl > $W/log_ens.txt 2>&1 &
[[ $skip == *,3,* ]] || GPU_NO_DONE=1 bash tools/gpu_spacer.sh spacers:2::2:20 spacers:3::2:20 &
wait
echo done > $W/DONE
