"""Tables for a bundled checkpoint's MODEL_CARD.md, made from the files a run leaves behind.

    python -m pignav_demo.model_card --checkpoint models/pignav-sim-apt0 --eval runs/eval_apt0_s0.json

prints Markdown: the model (from config.json), the training record (from the checkpoint's provenance:
steps, wall time, validation history) and one benchmark table per ``--eval`` JSON written by
``pignav-demo eval --json``. Paste it under the card's hand-written recipe and commands; every number
in it comes from those files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pignav_sdk.checkpoint import describe_camera

# CameraConfig().mount() (demo/robot.py; not imported: pybullet prints its build time to stdout, into the Markdown)
STANDARD_CAMERA = {"hfov_deg": 90.0, "forward_m": 0.2, "height_m": 0.55}


def camera_text(cam: dict | None) -> str:
    """The camera a checkpoint was trained through (``provenance["camera"]``, or an eval JSON's
    ``config["camera"]``), in words; None: the standard robot camera, which older checkpoints do not record."""
    if not cam:
        return "the standard robot camera (not recorded): " + describe_camera(STANDARD_CAMERA)
    return describe_camera(cam, other_records=True) or "recorded, but not as a mapping: " + json.dumps(cam)


def model_section(meta: dict) -> str:
    c, w = meta["config"], meta["weights"]
    cam = meta.get("provenance", {}).get("camera")
    return "\n".join([
        "| field | value |", "|---|---|",
        f"| architecture | {c['fusion']}-fusion ViT, width {c['width']}, depth {c['depth']}, {c['num_heads']} heads"
        + (", goal tokens from goal and observation stacked (goal_embed pair)" if c.get("goal_embed") == "pair" else "")
        + " |",
        f"| input | {c['image_size']} x {c['image_size']} px RGB, patch {c['patch_size']} |",
        f"| camera it was trained through | {camera_text(cam)} |",
        f"| heads | {', '.join(c['heads'])} (N = {c['num_waypoints']}) |",
        f"| metric_waypoint_spacing | {c['metric_waypoint_spacing']} m |",
        f"| parameters | {w['num_parameters']:,} |",
        f"| sha256 (model.safetensors) | `{w['sha256']}` |",
    ])


def training_section(meta: dict) -> str:
    prov = meta.get("provenance", {})
    tc = prov.get("train_config", {})
    lines = [
        f"- init: `{prov.get('init', '?')}`; data: {', '.join(f'`{d}`' for d in tc.get('data', []))}",
        f"- optimizer steps: {prov.get('global_step', '?')} x batch {tc.get('batch_size', '?')}; "
        f"training wall time on this machine: {prov.get('wall_time_s', 0) / 60:.1f} min",
        f"- lr {tc.get('lr')}, weight decay {tc.get('weight_decay')}, warm-up {tc.get('warmup_steps')} steps, "
        f"cosine; bf16 {tc.get('bf16')}; loss weights {tc.get('loss_weights') or 'all 1 (the paper)'}; "
        f"goals up to {tc.get('max_goal_frames')} frames ahead",
    ]
    if tc.get("waypoint_weights"):
        lines.append(f"- weights per waypoint in the waypoints loss (`--waypoint-weights`): "
                     f"{', '.join(f'{w:g}' for w in tc['waypoint_weights'])}")
    if tc.get("pose_weights"):
        lines.append("- weights of x, y, cos, sin in every pose loss (`--pose-weights`): "
                     f"{', '.join(f'{w:g}' for w in tc['pose_weights'])}")
    if tc.get("negative_prob"):
        if "negative_max_distance" not in tc:  # trained before the option existed: the cap was fixed then
            cap = (f"{2 * tc.get('max_goal_frames', 0)} frames (twice the goal range: a run before "
                   "--negative-max-distance existed, commit c453480)")
        else:
            cap = tc["negative_max_distance"]
            cap = f"{cap} m" if cap else f"{tc.get('max_goal_frames')} frames"
        lines.append(f"- look-alike negatives for the distance head: {tc['negative_prob']:.0%} of the samples, at "
                     f"least {tc.get('negative_min_distance')} m away, bound capped at {cap}")
    return "\n".join(lines)


def validation_section(state_path: Path) -> str:
    if not state_path.is_file():
        return "(no trainer_state.json next to the checkpoint: validation history not available)"
    hist = [h for h in json.loads(state_path.read_text()).get("history", []) if "val_loss" in h]
    if not hist:
        return "(no validation rows)"
    keys = [k for k in ("val_loss", "val_waypoints", "val_relative_pose", "val_distance", "val_global_path",
                        "val_wp1_err_m", "val_dist_err_m") if k in hist[0]]
    rows = ["| step | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for h in hist:
        rows.append(f"| {h['step']} | " + " | ".join(f"{h[k]:.4g}" for k in keys) + " |")
    return "\n".join(rows)


def eval_section(path: Path) -> str:
    res = json.loads(path.read_text())
    cfg = res.get("config", {})
    rows = [f"Scene {cfg.get('scene')}, episode seed {cfg.get('seed')}, {cfg.get('episodes_per_level')} episodes "
            f"per level, at most {cfg.get('max_steps')} steps, camera {cfg.get('image_size')} px, "
            f"{camera_text(cfg.get('camera'))} (`{path.name}`):", "",
            "| level | episodes | SR | SPL | collisions | mean steps |", "|---|---|---|---|---|---|"]
    for lv, m in res["levels"].items():
        rows.append(f"| {lv} | {m['episodes']} | {m['sr']:.2f} | {m['spl']:.2f} | {m['collisions']} | "
                    f"{m['mean_steps']:.1f} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True, help="checkpoint directory (config.json, model.safetensors)")
    ap.add_argument("--trainer-state", default=None, help="trainer_state.json of the run (default: next to it)")
    ap.add_argument("--eval", action="append", default=[], help="a `pignav-demo eval --json` output (repeatable)")
    args = ap.parse_args(argv)
    ckpt = Path(args.checkpoint)
    meta = json.loads((ckpt / "config.json").read_text())
    state = Path(args.trainer_state) if args.trainer_state else ckpt / "trainer_state.json"
    val_data = meta.get("provenance", {}).get("train_config", {}).get("val_data")
    held = f"every trajectory of {', '.join(f'`{v}`' for v in val_data)}" if val_data else "held-out trajectories"
    parts = ["## Model", model_section(meta), "## Training record", training_section(meta),
             f"### Validation ({held})", validation_section(state), "## Benchmark"]
    parts += [eval_section(Path(e)) for e in args.eval] or ["(not evaluated)"]
    print("\n\n".join(parts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
