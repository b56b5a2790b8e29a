#!/bin/bash
# Every GPU case of the open items, in the background; results in /tmp/gpuwork. On the device, after the
# three install calls (README of ../shared/gpu):
#   setsid bash tools/gpu_run_all.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# then collect /tmp/gpuwork/* with `sleep N; cp /tmp/gpuwork/* $OUT/` calls (the machine is released after 30 s
# idle). Updated 2026-12-23 (twelfth session): the spacer sign with position-level friction past the
# finite-size threshold (issue 23 item 6). The two media run side by side on the card (each is latency-bound:
# one fibre's kernels leave the card mostly idle), so their wall times are not timings.
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
for m in spacers fibres-only; do
  timeout 560 python3 tools/spacer_sign.py --size-um 600 --in-flight 16 --device cuda:0 --media $m --seeds 1 2 \
      --out $W/spacer_sign_600um_k16_$m.jsonl > $W/log_600_$m.txt 2>&1 &
done
wait
echo "600 done" >> $W/status.txt
for m in spacers fibres-only; do
  timeout 900 python3 tools/spacer_sign.py --size-um 1000 --in-flight 64 --device cuda:0 --media $m --seeds 1 \
      --out $W/spacer_sign_1mm_k64_$m.jsonl > $W/log_1mm_$m.txt 2>&1 &
done
wait
echo done > $W/DONE
