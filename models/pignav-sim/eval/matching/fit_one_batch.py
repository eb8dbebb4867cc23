"""Session 30: is the trainer's model able to learn the turns at all? One fixed batch of 64 training turns
(data/rot20, no augmentation), the tiny early-fusion ViT from random weights, AdamW at lr 1e-3 without weight decay,
session 28's loss, 300 steps on that batch alone: loss, relative-pose term and the correlation of the predicted sine of
the yaw with the target every 50 steps.

    python models/pignav-sim/eval/matching/fit_one_batch.py OUT_JSON
"""

import json
import sys

import numpy as np
import torch

from pignav_sdk import PigNavConfig
from pignav_sdk.modeling.pignav import PigNavModel
from pignav_sdk.train.dataset import NavDataset
from pignav_sdk.train.losses import pignav_loss
from pignav_sdk.train.trainer import adamw, attention_backend

WEIGHTS = {"distance": 0.2, "global_path": 0.2, "relative_pose": 1.0}


def main(out: str) -> None:
    torch.manual_seed(0)
    cfg = PigNavConfig(size="tiny", image_size=64, patch_size=8, depth=4)
    ds = NavDataset(["data/rot20"], image_size=64, split="train", max_goal_frames=8, progress=False,
                    preprocess=cfg.preprocess)  # fmt: skip
    b = ds.batch(np.arange(0, 64 * 37, 37), np.random.default_rng(1), augment=False)
    rp = b.targets["relative_pose"].numpy()
    model = PigNavModel(cfg)
    opt = adamw(model, 1e-3, 0.0)
    rows = []
    for step in range(301):
        with attention_backend(torch.device("cpu")):
            pred = model(b.obs, b.goal)
            loss, terms = pignav_loss(pred, b.targets, WEIGHTS)
            opt.zero_grad()
            loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        if step % 50 == 0:
            sin = pred["relative_pose"].detach()[:, 3].numpy()
            rows.append({"step": step, "loss": round(float(loss), 4), "relative_pose": round(terms["relative_pose"], 4),
                         "sin_corr": round(float(np.corrcoef(sin, rp[:, 3])[0, 1]), 3)})  # fmt: skip
            print(rows[-1], flush=True)
    result = {"batch": 64, "steps": rows}
    print(json.dumps(result, indent=1))
    with open(out, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
