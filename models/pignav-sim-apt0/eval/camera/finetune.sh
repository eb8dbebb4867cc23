# Sourced (not run) by the camera experiments (run.sh, run_onpolicy.sh, run_contact.sh, run_contact2.sh,
# run_contact_direct.sh): the fine-tuning recipe they share (version 5's loss and per-waypoint weights, batch 64,
# lr 1e-4, warm-up 100 steps, goals up to 16 frames ahead, a checkpoint every 250 steps, no look-alike negatives).
#   cam_finetune OUT INIT SEED STEPS DATA_ARGS...   trains OUT from INIT unless OUT/done exists (resumes a killed
#                                                   run), touches OUT/done at the end and copies the log to LOG
#                                                   when LOG is set
#   cam_onpolicy MODEL OUT ARGS...                  pignav-demo onpolicy rollouts of MODEL into OUT (scene 0, 16
#                                                   frames, 2 workers, the clearance-keeping expert) unless OUT is
#                                                   complete; a killed run's partial folder is redone
#   need_v6 SCRIPT                                  exits unless models/pignav-sim-apt0 is version 6 (the scripts
#                                                   that start from it)
#   r2v6_mix                                        sets R2V6_DATA, round 2's training data (run_round2_v6.sh)
#   r2v6_data                                       makes round 2's data folders (run_round2_v6.sh) that are not
#                                                   complete: version 6's rollouts (13 min on the 2-core AMD), the
#                                                   rear camera's expert data and contact starts (9 min)
#   alone_vs_v6 MODEL DIR                           the policy alone on the benchmark's first 50 episodes a level
#                                                   (DIR/eval_apt0_s0.json unless it exists), compared episode by
#                                                   episode with version 6 (DIR/compare_v6_eval_apt0_s0.json)
cam_finetune() {
  local out=$1 init=$2 seed=$3 steps=$4
  shift 4
  if [ ! -f "$out/done" ]; then
    local resume=()
    [ -f "$out/last/trainer_state.json" ] && resume=(--resume)
    pignav train "$@" --init "$init" --out "$out" --epochs 1 --steps-per-epoch "$steps" --batch-size 64 --lr 1e-4 \
      --warmup-steps 100 --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' \
      --save-every 250 --seed "$seed" --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23 \
      "${resume[@]}"
    touch "$out/done"
  fi
  if [ -n "${LOG:-}" ]; then cp "$out/log.jsonl" "$LOG"; fi
}
cam_onpolicy() {
  local model=$1 out=$2
  shift 2
  [ -f "$out/dataset.json" ] && return 0
  rm -rf "$out"
  pignav-demo onpolicy --model "$model" --scene 0 --max-frames 16 --workers 2 --quiet --clearance-weight 3 \
    --preferred-clearance 0.3 --out "$out" "$@"
}
need_v6() {
  grep -q edd3cb3192038ced81d4e598b5e2ade9a4d50cd8083d7c18e7d10b62f29e29f1 models/pignav-sim-apt0/config.json ||
    { echo "$1 starts from version 6 (sha256 edd3cb31...); models/pignav-sim-apt0 is another version" >&2; exit 2; }
}
r2v6_data() {
  local cam="--camera-hfov 120 --camera-forward -0.35" m=models/pignav-sim-apt0 r=data/r2v6 e=data/cam_rear
  local c=data/contact_rear3
  need_v6 r2v6_data
  cam_onpolicy $m ${r}_collide --rollouts 300 --handovers 4 --handover-at collision --resume-after 3 --seed 301
  cam_onpolicy $m ${r}_onpolicy --rollouts 180 --handovers 4 --min-steps 2 --max-steps 40 --seed 302
  cam_onpolicy $m ${r}_neargoal_d --rollouts 120 --handovers 6 --handover-at near-goal --min-length 2 \
    --max-length 6 --max-steps 60 --seed 304
  [ -f $e/dataset.json ] || { rm -rf $e; pignav-demo datagen --scene 0 --trajectories 400 --seed 171 \
    --clearance-weight 3 --recovery-prob 0.5 --max-length 8 --max-frames 40 --workers 2 --quiet $cam --out $e; }
  if [ ! -f $c/dataset.json ]; then
    rm -rf $c
    pignav-demo datagen --scene 0 --trajectories 2000 --out $c --workers 2 --seed 193 --quiet $cam \
      --clearance-weight 3 --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10
  fi
  [ -f ${c}_first/dataset.json ] || python models/pignav-sim-apt0/eval/first_frames_view.py $c ${c}_first
}
r2v6_mix() {
  local f i
  R2V6_DATA=(--data data/cam_rear --data data/contact_rear3)
  for f in collide collide collide onpolicy onpolicy neargoal_d neargoal_d; do R2V6_DATA+=(--data data/r2v6_$f); done
  for i in 1 2 3 4; do R2V6_DATA+=(--data data/contact_rear3_first); done
}
alone_vs_v6() {
  local model=$1 dir=$2
  mkdir -p "$dir"
  [ -f "$dir/eval_apt0_s0.json" ] || pignav-demo eval --model "$model" --scene 0 --level all --episodes 50 --quiet \
    --json "$dir/eval_apt0_s0.json"
  python -m pignav_demo.diagnose --compare models/pignav-sim-apt0/eval/v6/eval_apt0_s0.json "$dir/eval_apt0_s0.json" \
    --json "$dir/compare_v6_eval_apt0_s0.json"
}
