"""Session 31: does a convolutional stem let the tiny ViT learn the turn-in-place pretext that its one-layer patch
embedding does not (session 30)? The same model (64 px, 8 x 8 px tokens, width 192, depth 4, early fusion) with its
patch embedding replaced by a stem of three 3x3 stride-2 convolutions (BatchNorm, ReLU) and a 1x1 projection to the
width (Xiao et al. 2021, "Early convolutions help transformers see better"), against the plain patch embedding, in
one loop: AdamW lr 3e-4, warm-up 100, batch 64, data/rot20 with the trainer's augmentation, session 28's loss.
Every EVAL steps: the yaw between observation and goal read from the relative-pose head on held-out turns
(data/rot_unseen, fixed goals), beside predicting 0.

With GOALS=far, every pair is one of a turn's first three frames against its last (10-60 deg apart, as
yaw_error.py tests), instead of the trainer's goal up to 8 frames ahead (any frame of the turn, so a third of the
pairs are one frame against itself and the median held-out yaw is 5.6 deg: a shift of 3 px, under half a token).

    python models/pignav-sim/eval/matching/stem_probe.py ARM STEPS OUT_JSON [GOALS [SAVE_DIR]]

ARM: patch (the paper's embedding) | conv (a conv stem per image) | stack (the goal's tokens from a conv stem over goal
and observation stacked: what became PigNavConfig(goal_embed="pair"); this file keeps the module it ran with).
GOALS: near (the trainer's) | far. SAVE_DIR (stack only): the trained model as a checkpoint of the SDK's
PigNavConfig(goal_embed="pair") (the same tensors under the same names), to initialise `pignav train --init` with.
"""

import json
import sys
import time

import numpy as np
import torch
from torch import nn

from pignav_sdk import PigNavConfig
from pignav_sdk.modeling.pignav import PigNavModel
from pignav_sdk.train.dataset import NavDataset
from pignav_sdk.train.losses import pignav_loss
from pignav_sdk.train.trainer import _lr_factor, adamw, attention_backend

WEIGHTS = {"distance": 0.2, "global_path": 0.2, "relative_pose": 1.0}
EVAL = 100


class ConvStem(nn.Module):
    """(B, 3, 64, 64) -> (B, 64, width): three 3x3 stride-2 conv-BN-ReLU, then a 1x1 projection."""

    def __init__(self, width: int, channels=(48, 96, 192), in_channels: int = 3) -> None:
        super().__init__()
        layers, c_in = [], in_channels
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3, 2, 1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True)]
            c_in = c
        self.stem = nn.Sequential(*layers)
        self.proj = nn.Conv2d(c_in, width, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.stem(x)).flatten(2).transpose(1, 2)


class StackedGoal(PigNavModel):
    """The goal's tokens from a conv stem over the goal and the observation stacked as six channels (ViNT's goal
    encoder takes the pair so), the observation's from the usual patch embedding; one encoder over both."""

    def __init__(self, config: PigNavConfig) -> None:
        super().__init__(config)
        self.pair_embed = ConvStem(config.width, in_channels=6)

    def forward_early(self, obs, goal, context=None):
        pair = self.pair_embed(torch.cat([goal, obs], dim=1)) + self.pos_embed[:, 1:] + self.type_embed[1]
        return self.encode(torch.cat([self.embed_observation(obs, context), pair], dim=1))


def yaw_eval(model, b) -> dict:
    model.eval()
    with torch.no_grad(), attention_backend(torch.device("cpu")):
        rp = model(b.obs, b.goal)["relative_pose"].numpy()
    model.train()
    t = b.targets["relative_pose"].numpy()
    pred, true = np.degrees(np.arctan2(rp[:, 3], rp[:, 2])), np.degrees(np.arctan2(t[:, 3], t[:, 2]))
    err = np.abs((pred - true + 180) % 360 - 180)
    return {"median_abs_error_deg": round(float(np.median(err)), 2),
            "predict_zero_deg": round(float(np.median(np.abs(true))), 2),
            "right_sign": round(float((np.sign(pred) == np.sign(true)).mean()), 3),
            "corr": round(float(np.corrcoef(pred, true)[0, 1]), 3) if pred.std() > 1e-6 else None,
            "pred_std_deg": round(float(pred.std()), 2)}  # fmt: skip


def far_goals(ds: NavDataset) -> None:
    """Make `ds` sample a turn's first three frames as observations, always against the turn's last frame."""
    firsts = np.flatnonzero(ds.index[:, 1] <= 2)
    ds.index = ds.index[firsts]

    def pick_goal(i: int, rng: np.random.Generator) -> tuple[int, int, int]:
        traj_id, t = (int(v) for v in ds.index[i])
        return traj_id, t, len(ds.trajectories[traj_id]) - 1

    ds.pick_goal = pick_goal


def main(arm: str, steps: int, out: str, goals: str = "near", save: str | None = None) -> None:
    torch.manual_seed(0)
    torch.set_num_threads(2)
    cfg = PigNavConfig(size="tiny", image_size=64, patch_size=8, depth=4)
    ds = NavDataset(["data/rot20"], image_size=64, split="train", max_goal_frames=8, progress=False,
                    preprocess=cfg.preprocess)  # fmt: skip
    test = NavDataset(["data/rot_unseen"], image_size=64, split="all", max_goal_frames=8, progress=False,
                      preprocess=cfg.preprocess)  # fmt: skip
    if goals == "far":
        far_goals(ds)
        far_goals(test)
    tb = test.batch(np.arange(len(test))[:: max(1, len(test) // 512)], np.random.default_rng(7))
    model = StackedGoal(cfg) if arm == "stack" else PigNavModel(cfg)
    if arm == "conv":
        model.patch_embed = ConvStem(cfg.width)
    n_params = sum(p.numel() for p in model.parameters())
    opt = adamw(model, 3e-4, 0.05)
    rng = np.random.default_rng(305)
    rows, t0 = [], time.time()
    for step in range(1, steps + 1):
        for g in opt.param_groups:
            g["lr"] = 3e-4 * _lr_factor(step, 100, steps)
        b = ds.batch(rng.integers(0, len(ds), 64), rng, augment=True)
        with attention_backend(torch.device("cpu")):
            pred = model(b.obs, b.goal)
            loss, terms = pignav_loss(pred, b.targets, WEIGHTS)
            opt.zero_grad()
            loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        if step % EVAL == 0:
            rows.append({"step": step, "wall_s": round(time.time() - t0, 1), "loss": round(float(loss.detach()), 4),
                         "relative_pose": round(terms["relative_pose"], 4), **yaw_eval(model, tb)})  # fmt: skip
            print(rows[-1], flush=True)
    result = {"arm": arm, "goals": goals, "parameters": n_params, "steps": steps, "test_pairs": len(tb.obs),
              "rows": rows}  # fmt: skip
    with open(out, "w") as f:
        json.dump(result, f, indent=1)
    if save:
        from pignav_sdk import Policy
        from pignav_sdk.train.trainer import record_camera

        sdk = PigNavModel(cfg.replace(goal_embed="pair"))
        sdk.load_state_dict(model.state_dict())  # strict: every tensor matches by name and shape
        prov = {"made_by": "stem_probe.py", "arm": arm, "goals": goals, "steps": steps}
        record_camera(prov, ["data/rot20"])  # (since session 32) the camera the turns were rendered through
        Policy(sdk.eval()).save_pretrained(save, provenance=prov)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), *sys.argv[3:6])
