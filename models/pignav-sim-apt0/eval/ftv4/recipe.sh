# Sourced by run.sh and run_onpolicy.sh: the scene-0 mix both train on and the fine-tune both run (version 4's loss
# and options, 500 steps an epoch), then the card's closed-loop benchmark in scene 0.
HERE=models/pignav-sim-apt0/eval/ftv4
N=${N:-2500}          # contact starts (version 6's data/contact_rear had 5000)
FIRST=${FIRST:-8}     # copies of their first frames
C=data/contact_rear_$N
t() { echo "$(date -u +%H:%M:%S) $*"; }
rep() { for _ in $(seq "$2"); do printf -- "--data %s " "$1"; done; }
MIX="$(rep data/cam_rear 2) $(rep $C 2) $(rep ${C}_first $FIRST)"
# finetune TAG EPOCHS SEED ARGS...: pignav train into runs/TAG on ARGS (data and start), resumed from its last
# checkpoint if it has one and skipped once done; its log copied to HERE/log_TAG.jsonl; the benchmark into
# HERE/eval_TAG_s0.json.
finetune() {
  local tag=$1 epochs=$2 seed=$3 run=runs/$1 resume=""
  shift 3
  [ -f $run/last/trainer_state.json ] && resume="--resume"
  t "train $run"
  [ -f $run/done ] || { pignav train "$@" --out $run --epochs $epochs --steps-per-epoch 500 --batch-size 64 \
    --lr 1e-4 --warmup-steps 100 --max-goal-frames 16 \
    --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
    --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 --pose-weights 1,2,25,25 \
    --save-every 250 --seed $seed $resume && touch $run/done; }
  cp $run/log.jsonl $HERE/log_$tag.jsonl
  t eval
  pignav-demo eval --model $run/last --scene 0 --level all --episodes 50 --json $HERE/eval_${tag}_s0.json
  t DONE
}
