# Sourced (not run) by the camera experiments (run.sh, run_onpolicy.sh, run_contact.sh, run_contact2.sh,
# run_contact_direct.sh): the fine-tuning recipe they share (version 5's loss and per-waypoint weights, batch 64,
# lr 1e-4, warm-up 100 steps, goals up to 16 frames ahead, a checkpoint every 250 steps, no look-alike negatives).
#   cam_finetune OUT INIT SEED STEPS DATA_ARGS...   trains OUT from INIT unless OUT/done exists (resumes a killed
#                                                   run), touches OUT/done at the end and copies the log to LOG
#                                                   when LOG is set
#   cam_onpolicy MODEL OUT ARGS...                  pignav-demo onpolicy rollouts of MODEL into OUT (scene 0, 16
#                                                   frames, 2 workers, the clearance-keeping expert) unless OUT is
#                                                   complete; a killed run's partial folder is redone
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
