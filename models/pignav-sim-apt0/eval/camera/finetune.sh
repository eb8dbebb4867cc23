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
#   need_r2v6_data                                  exits unless run_round2_v6.sh's data folders are complete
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
need_r2v6_data() {
  local d
  for d in cam_rear contact_rear3 contact_rear3_first r2v6_collide r2v6_onpolicy r2v6_neargoal_d; do
    [ -f data/$d/dataset.json ] ||
      { echo "missing data/$d: run bash models/pignav-sim-apt0/eval/camera/run_round2_v6.sh first" >&2; exit 2; }
  done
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
