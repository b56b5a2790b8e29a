#!/bin/bash
# ps-jet's steady stream against the step, as an ensemble on a card (issue 24 item 1; docs/jet.md, "The steady
# stream's step error over 64 members"). Two CPU members per step disagreed by 3 % and the 3 ms window's landed
# fluid swings 0.9-1.75x the pump from member to member, so the step error needs many members. Each step's 64
# members (phases 0, 5.625, ...) run as four batches of 16 in their own processes (a batch's cost is the host's
# per-jet loop, so processes on the host's cores run side by side), all twelve at once; the probe plane 5 mm above
# the collector records the free stream beside the landed one. On the device, after the three install calls:
#   setsid bash tools/gpu_steady_step.sh > /tmp/gpuwork.log 2>&1 < /dev/null &
# Results: /tmp/gpuwork/steady<TAG>_<dt_safety>_<quarter>.jsonl; /tmp/gpuwork/DONE<TAG> at the end. EXTRA: more --set
# overrides for every member (e.g. EXTRA=jet.solid_modulus_Pa=0 TAG=_nosolid); LEVELS: the steps; SCENE (ps-jet) and
# MEMBERS (64, four batches of MEMBERS/4 a step); COUNT (MEMBERS): run only the first COUNT phases of the MEMBERS-phase
# set (so that a finer step pairs with a 64-member run's first phases), as PARTS (4) batches; WARM=0 skips the warm-up
# flight (another run's already compiled the kernels).
W=/tmp/gpuwork; mkdir -p $W
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD
nvidia-smi --query-gpu=name,memory.total --format=csv > $W/gpu.txt 2>&1
lscpu | grep -E "Model name|^CPU\(s\)" >> $W/gpu.txt
# compile the jet kernels once before twelve processes start (a short flight that ends at max_time: its row is an error)
SCENE=${SCENE:-ps-jet}; MEMBERS=${MEMBERS:-64}; COUNT=${COUNT:-$MEMBERS}; PARTS=${PARTS:-4}; Q=$((COUNT / PARTS))
[ "${WARM:-1}" = 0 ] || timeout 300 python3 tools/jet_ensemble.py --scene $SCENE --batch --device cuda:0 --members $MEMBERS --only 0 --dt-safety 0.5 \
    --set jet.probe_height_mm=5 jet.max_time_ms=0.3 > $W/log_warm.txt 2>&1
[ "${WARM:-1}" = 0 ] || echo "warm $(date +%T)" >> $W/progress.txt
for lv in ${LEVELS:-0.5 0.25 0.125}; do
  for q in $(seq 0 $((PARTS - 1))); do
    timeout 1500 python3 tools/jet_ensemble.py --scene $SCENE --batch --device cuda:0 --members $MEMBERS \
        --only $(seq $((q * Q)) $((q * Q + Q - 1))) --dt-safety $lv --set jet.probe_height_mm=5 $EXTRA \
        -o $W/steady${TAG}_${lv}_$q.jsonl > $W/log${TAG}_${lv}_$q.txt 2>&1 &
  done
done
wait
echo "done$TAG $(date +%T)" >> $W/progress.txt
echo done > $W/DONE$TAG
