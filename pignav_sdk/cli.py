"""The `pignav` command line: inspect checkpoints (and, in later releases, train / bench / export)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from .checkpoint import describe_camera, list_bundled, load_checkpoint, match_state_dict
from .errors import PigNavError
from .modeling.pignav import PigNavModel


def _camera_line(cam: object) -> str:
    """`pignav info`'s camera line: the camera the checkpoint was trained through (``provenance["camera"]``)."""
    words = describe_camera(cam)
    if words is not None:
        return f"trained through {words} (provenance.camera)"
    return describe_camera(cam, other_records=True) or "not recorded (trained on data that declares no camera)"


def cmd_info(args: argparse.Namespace) -> int:
    ckpt = load_checkpoint(args.checkpoint)  # verifies the sha256 and the safetensors header
    model = PigNavModel(ckpt.config)
    match_state_dict(model, ckpt.state_dict, source=str(ckpt.path), resize_pos_embed_to_model=False)
    c = ckpt.config
    if args.json:
        info = {
            "path": str(ckpt.path),
            "sha256": ckpt.sha256,
            "sha256_verified": True,
            "num_parameters": model.num_parameters(),
            "config": c.to_dict(),
            "provenance": ckpt.provenance,
        }
        print(json.dumps(info, indent=2))
        return 0
    print(f"checkpoint   {ckpt.path}")
    print(f"sha256       {ckpt.sha256}  (verified)")
    print(f"parameters   {model.num_parameters():,}  (all tensors match the config)")
    print(f"model        size={c.size} width={c.width} depth={c.depth} heads={c.num_heads} fusion={c.fusion} "
          f"goal_embed={c.goal_embed} context_frames={c.context_frames}")
    print(
        f"input        {c.image_size}x{c.image_size} px, patch {c.patch_size}, "
        f"mean={list(c.preprocess.mean)} std={list(c.preprocess.std)} crop={c.preprocess.crop}"
    )
    print(
        f"outputs      {', '.join(c.heads)}; N={c.num_waypoints}; spacing {c.metric_waypoint_spacing} m/unit"
    )
    cal = c.distance_calibration
    if cal is not None:
        knots = ", ".join(f"{a:.2f}->{b:.2f}" for a, b in zip(cal.predicted, cal.true, strict=True))
        onto = (cal.fit or {}).get("onto_reference")
        print(f"distance     calibrated (head's m -> {f'{onto} reads, m' if onto else 'true m'}): {knots}")
    print(f"GFLOP/step   {model.flops_per_step() / 1e9:.3f}")
    if "data_cameras" in ckpt.provenance:
        print("camera       several: its --data folders disagree (provenance.data_cameras)")
    else:
        print(f"camera       {_camera_line(ckpt.provenance.get('camera'))}")
    if ckpt.provenance:
        print("provenance   " + json.dumps(ckpt.provenance, sort_keys=True))
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    names = list_bundled()
    print("\n".join(names) if names else "no bundled checkpoints in this installation")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pignav", description="PIG-Nav SDK command line.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="print a checkpoint's config, parameter count and hash check")
    p.add_argument(
        "checkpoint", help="a bundled checkpoint name (see `pignav list`) or a checkpoint directory"
    )
    p.add_argument("--json", action="store_true", help="print machine-readable JSON instead of a summary")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("list", help="list the bundled checkpoints")
    p.set_defaults(func=cmd_list)

    from .train.cli import add_parser as add_train_parser

    add_train_parser(sub)
    from .train.calibrate import add_parser as add_calibrate_parser

    add_calibrate_parser(sub)
    from .bench_cli import add_parser as add_bench_parsers

    add_bench_parsers(sub)  # bench, export
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # `pignav info ... | head`: the reader left; not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)  # Python's documented way: the exit-time flush goes nowhere
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except (PigNavError, OSError) as exc:
        message = " ".join(str(exc).split())  # one line
        print(f"pignav {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
