#!/bin/bash
# The seventeenth session's GPU cases, in the background; results in /tmp/gpuwork (collect as gpu_run_all.sh says):
# the contact kernel's reach bound on the card (small mats CPU vs GPU, tools/gpu_mat_parity.py), what each mat term
# costs there (tools/mat_term_costs.py on the bundled curl), and batched jets as Coulomb pairs per second
# (tools/jet_batch_bench.py, issue 24 item 6).
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
timeout 600 python3 tools/gpu_mat_parity.py --device cuda:0 --out $W/mat_parity.json > $W/log_parity.txt 2>&1
echo "parity done" >> $W/status.txt
timeout 400 python3 tools/jet_batch_bench.py --device cuda:0 --jets 1 16 64 256 --ms 12 -o $W/jet_batch.json > $W/log_batch.txt 2>&1
echo "batch done" >> $W/status.txt
timeout 500 python3 tools/mat_term_costs.py --device cuda:0 --pre 20 --fibres 2 --out $W/term_costs_cuda.json > $W/log_terms.txt 2>&1
echo done > $W/DONE
