#!/bin/bash
# The spacer sign at the dissertation's 1 mm² on a GPU (issue 23 item 6; docs/filtration.md): the bundled
# spacer-mat (its step growing to 4×) and a fibres-only mat of the same 8 g/m², 64 fibres in flight, paired by
# seed, all four runs side by side on one card after one small warm-up run compiles the kernels. Results in
# /tmp/gpuwork (collect as gpu_run_all.sh says); tools/spacer_sign.py --table on the .jsonl files pairs them.
#   bash tools/gpu_spacer.sh [CASE ...]     (default: 1 2; GPU_SKIP_WARMUP=1: each run compiles for itself)
# A CASE is a SEED (both media at the scene's step) or MEDIUM:SEED:GROWTH[:GSM:UM] (one medium, solver.dt_growth =
# GROWTH, empty for the scene's; spacers of GSM g/m² and UM µm among 8 - GSM g/m² of fibres), e.g. spacers:2:8
# fibres-only:2:8 spacers:4:4 spacers:2::2:40. Each run logs its progress (fibres, steps, fibres frozen unsettled).
# Poll it with back-to-back run calls: the card is given back 30 s after a call ends, and the work with it.
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
seeds=${@:-1 2}
t0=$(date +%s)
[ -n "$GPU_SKIP_WARMUP" ] || python3 -m warpfiber run spacer-mat --device cuda:0 --quiet --json -o $W/warmup.h5 \
    --set 'domain.size_um=[150,150]' --set solver.fibers_in_flight=4 --set fibers.basis_weight_gsm=0.5 \
    --set spacers.basis_weight_gsm=0.2 > $W/log_warmup.txt 2>&1
echo "warm-up $(( $(date +%s) - t0 )) s" >> $W/progress.txt
pids=""
for c in $seeds; do
    IFS=: read -r m s g w u <<< "$c"
    if [ -z "$s" ]; then s=$m; media="spacers fibres-only"; else media=$m; fi
    for m in $media; do
        extra=""; tag="${m}_s${s}"
        [ -n "$g" ] && { extra="--set solver.dt_growth=$g"; tag="${tag}_g${g}"; }
        [ -n "$w" ] && { extra="$extra --spacer-gsm $w --spacer-um ${u:-20}"; tag="${tag}_w${w}_d${u:-20}"; }
        python3 tools/spacer_sign.py --size-um 1000 --in-flight 64 --device cuda:0 --media $m --seeds $s $extra --progress \
            --out $W/spacer_sign_1mm_${tag}.jsonl > $W/log_${tag}.txt 2>&1 &
        pids="$pids $!"
    done
done
wait $pids
echo "all $(( $(date +%s) - t0 )) s" >> $W/progress.txt
[ -n "$GPU_NO_DONE" ] || echo done > $W/DONE  # (GPU_NO_DONE: a caller that runs more writes it)
