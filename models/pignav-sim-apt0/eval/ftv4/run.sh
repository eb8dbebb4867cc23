#!/usr/bin/env bash
# Session 37: the paper's "FT" model as issue #4 defines it: the many-scene pignav-sim (version 4, which has never
# seen scene 0) fine-tuned on the demo apartment. pignav-sim-apt0 version 6 descends from pignav-sim version 1
# through six rounds of scene-0 training (hours); this asks what one short fine-tune of version 4 gives. Data, all
# scene 0 through the rear-mounted 120 degree camera both models use: version 6's expert drives (data/cam_rear, its
# command) and N contact starts (datagen --contact-prob 1, as data/contact_rear with fewer drives), their first
# frames weighted as version 4's were. Then 1500 steps from INIT (default models/pignav-sim) with version 4's loss
# and options (lr 1e-4, pose weights 1,2,25,25, per-waypoint weights), and the card's closed-loop benchmark in
# scene 0 (50 episodes a level, policy alone) into eval/ftv4/eval_TAG_s0.json. Resumable: finished datasets and
# runs are kept, a half-made dataset is finished (--resume), training goes on from its last checkpoint.
# Run from the repository root:   bash models/pignav-sim-apt0/eval/ftv4/run.sh
# Session 38's arms: the default (TAG=ftv4); INIT=runs/pignav-sim-v1 TAG=ftv1 (pignav-sim version 1, the start of
# apt0 version 6: mkdir -p runs/pignav-sim-v1; for f in config.json model.safetensors; do git show
# fecba5a:models/pignav-sim/$f > runs/pignav-sim-v1/$f; done); FROM=runs/ftv4 TAG=ftv4x EPOCHS=6 (ftv4 resumed to
# 3000 steps: the cosine is re-planned from step 1500, so the learning rate rises back to about half its peak).
# Session 39: INIT=none TAG=ftrand, the same run from random weights with version 4's architecture (width 192,
# 4 blocks, 64 px, patch 8, the pair goal embedding): the control for what pre-training gives. SEED=... TAG=... for
# another training seed (default 191).
set -euo pipefail
source models/pignav-sim-apt0/eval/ftv4/recipe.sh   # HERE, N, FIRST, C, t, rep, MIX, finetune
INIT=${INIT:-models/pignav-sim}
TAG=${TAG:-ftv4}
EPOCHS=${EPOCHS:-3}   # of 500 steps
FROM=${FROM:-}       # a finished run to go on from (copied to runs/TAG, then resumed)
SEED=${SEED:-191}     # training seed (batches, augmentation, a new model's weights)
CAM="--camera-hfov 120 --camera-forward -0.35"
G="pignav-demo datagen --scene 0 --workers 2 --quiet --resume $CAM"
[ -f data/cam_rear/dataset.json ] || { t cam_rear; $G --trajectories 400 --seed 171 --clearance-weight 3 \
  --recovery-prob 0.5 --max-length 8 --max-frames 40 --out data/cam_rear; }
[ -f $C/dataset.json ] || { t $C; $G --trajectories $N --out $C --seed 191 --clearance-weight 3 \
  --contact-prob 1 --contact-gap 0.05 --recovery-prob 0 --max-length 8 --max-frames 10; }
[ -f ${C}_first/dataset.json ] || python models/pignav-sim-apt0/eval/first_frames_view.py $C ${C}_first
if [ "$INIT" = none ]; then START="--size tiny --depth 4 --image-size 64 --patch-size 8 --goal-embed pair"
else START="--init $INIT"; fi
RUN=runs/$TAG
[ -n "$FROM" ] && [ ! -d $RUN ] && { cp -r $FROM $RUN; rm -f $RUN/done; }
finetune $TAG $EPOCHS $SEED $MIX $START
