# Sourced (not run) by the session 18-19 experiments that fine-tune version 5 (crop/run.sh, contact/run.sh).
# Restores versions 4 and 5 from git (so a later bundle does not change the start), makes version 5's data mix if
# it is missing, and defines:
#   V5           version 5's checkpoint directory
#   V5_MIX       (array) version 5's --data list, repeats as weights
#   V5_FT        (array) the fine-tuning recipe: 1500 steps of batch 64 from V5 at lr 1e-4 (warm-up 100), version
#                5's loss and per-waypoint weights, seed 181, a checkpoint every 250 steps
#   eval_first50 RUN HERE TAG   the policy alone on the benchmark's first 50 easy and 50 medium episodes of
#                scene 0 (HERE/eval_TAG_{easy,medium}_s0.json; each skipped if it exists)
V5=$(bash models/pignav-sim-apt0/eval/version.sh 5)
V4=$(bash models/pignav-sim-apt0/eval/version.sh 4)
bash models/pignav-sim-apt0/eval/context/data_onpolicy.sh $V4   # version 5's data (rollouts of version 4)
V5_MIX=()
for f in neargoal_g neargoal_g neargoal_g neargoal_g neargoal_d neargoal_d onpolicy onpolicy onpolicy \
         collide collide collide; do V5_MIX+=(--data data/ctx_$f); done
V5_MIX+=(--data data/turn_cl --data data/branch_cl)
V5_FT=(--init $V5 --epochs 1 --steps-per-epoch 1500 --batch-size 64 --lr 1e-4 --warmup-steps 100
  --max-goal-frames 16 --loss-weights '{"distance":0.2,"global_path":0.2,"relative_pose":1.0}' --negative-prob 0.2
  --negative-min-distance 3 --negative-max-distance 8 --save-every 250 --seed 181
  --waypoint-weights 5.49,1.5,0.767,0.509,0.389,0.325,0.285,0.26,0.243,0.23)

eval_first50() {
  local run=$1 here=$2 tag=$3 level
  for level in easy medium; do
    [ -f $here/eval_${tag}_${level}_s0.json ] || pignav-demo eval --model $run --scene 0 --level $level \
      --episodes 50 --json $here/eval_${tag}_${level}_s0.json
  done
}
