#!/bin/bash
# The mat's contact lists on a GPU, in the background; results in /tmp/gpuwork (collect as gpu_run_all.sh says):
# small mats CPU vs GPU (tools/gpu_mat_parity.py: the reach bound, the frozen list's rows built again in the step
# and built whole only when the deposit changes), and what each mat term costs there, with the plain step without
# those as a mode (tools/mat_term_costs.py on the bundled curl).
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
timeout 500 python3 tools/mat_term_costs.py --device cuda:0 --pre 10 --fibres 2 --out $W/term_costs_cuda.json > $W/log_terms.txt 2>&1
echo "terms done" >> $W/status.txt
timeout 600 python3 tools/gpu_mat_parity.py --device cuda:0 --out $W/mat_parity.json > $W/log_parity.txt 2>&1
echo done > $W/DONE
