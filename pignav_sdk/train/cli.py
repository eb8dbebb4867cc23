"""`pignav train` (train or fine-tune a PIG-Nav model on GNM-layout datasets) and `pignav pretrain` (masked-image
pre-training of its encoder)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..checkpoint import load_config
from ..config import HEAD_NAMES, SIZE_PRESETS, PigNavConfig
from ..errors import ConfigError
from .trainer import TrainConfig, train


class _DefaultStr(str):
    """A default argparse left in place (it keeps a default's type): a value typed on the command line is a plain
    str even where it equals the default, so `--like` can tell `--size tiny` from no --size at all."""


class _DefaultInt(int):
    """As `_DefaultStr`, for an int option."""


#: Model-shape option defaults that are not None (`--like` keeps the checkpoint's value where one is not given).
DEFAULTS = {"size": _DefaultStr("tiny"), "patch_size": _DefaultInt(16), "fusion": _DefaultStr("early"),
            "heads": _DefaultStr(",".join(HEAD_NAMES))}  # fmt: skip


def _given(args: argparse.Namespace, name: str) -> bool:
    """Whether option `name` (one of DEFAULTS) was given on the command line, even at its default's value."""
    return not isinstance(getattr(args, name), (_DefaultStr, _DefaultInt))


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train or fine-tune a model on GNM-layout datasets",
        description=(
            "Train a PIG-Nav model with the paper's objectives (waypoints, relative pose, distance, global path). "
            "Checkpoints go to OUT/last and OUT/epoch_NNN in the save_pretrained format; a killed run continues "
            "with --resume. Example: pignav train --data data/apt --size tiny --image-size 64 --patch-size 8 "
            "--depth 4 --epochs 5 --out runs/tiny"
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--data", action="append", required=True, metavar="DIR[:SPACING]",
                   help="a GNM-layout dataset folder (repeatable); SPACING (metres between frames) overrides "
                        "the folder's dataset.json")
    p.add_argument("--out", required=True, help="output folder for checkpoints and log.jsonl")
    p.add_argument("--init", default=None,
                   help="start from a bundled checkpoint name, a checkpoint directory, or a MAE/timm/DINOv2 "
                        ".pth/.safetensors ViT file (encoder only); default: random initialisation")
    p.add_argument("--like", default=None, metavar="NAME_OR_DIR",
                   help="random weights in the shape of this bundled checkpoint or checkpoint directory (its size, "
                        "depth, image and patch size, heads, goal embedding, context frames, preprocessing and "
                        "spacing: e.g. --like pignav-sim trains "
                        "the bundled models' 4-block shape from scratch). --image-size, --width, --depth, "
                        "--num-heads, --patch-size, --fusion, --heads, --context-frames, --goal-embed and --spacing "
                        "given beside it change that shape; not with --init")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in OUT (requires OUT/last/trainer_state.json)")
    p.add_argument("--spacing", type=float, default=argparse.SUPPRESS, metavar="M",
                   help="metres per output unit of the trained model (its metric_waypoint_spacing): the frame "
                        "spacing of the robot it will drive. Labels are learned in units of each --data folder's "
                        "own spacing, so this is what turns them into metres at inference (default: the --init "
                        "checkpoint's, 0.25 for a new model)")
    g = p.add_argument_group(
        "model (ignored with a checkpoint --init or --resume, except --image-size, --context-frames, --goal-embed; "
        "--like takes its shape from a checkpoint)"
    )
    _model_args(g)
    g.add_argument("--fusion", default=DEFAULTS["fusion"], choices=["early", "late"],
                   help="early (paper) or late fusion")
    g.add_argument("--goal-embed", default=None, choices=["image", "pair"],
                   help="image (paper, default for a new model): the goal's tokens from the goal image alone; pair: "
                        "from the goal and the observation stacked, through a convolutional stem (learns to "
                        "compare the two views from scratch; docs/training.md). Also works with a checkpoint --init "
                        "that has the image embedding: the stem is added, at its initialisation (default: the "
                        "--init checkpoint's own)")  # fmt: skip
    g.add_argument("--heads", default=DEFAULTS["heads"],
                   help="comma-separated output heads; 'waypoints' alone is the waypoint-only ablation")
    g.add_argument("--context-frames", type=int, default=None, metavar="K",
                   help="the robot's last K frames as context beside the observation (ViNT / NoMaD style; "
                        "0..8). Also works with a checkpoint --init that has none: its new context layers "
                        "start with zero output, so training starts from exactly what the checkpoint does (default: "
                        "the --init checkpoint's own, else 0)")
    o = p.add_argument_group("optimisation")
    o.add_argument("--epochs", type=int, default=10, help="number of epochs")
    o.add_argument("--steps-per-epoch", type=int, default=None,
                   help="optimizer steps per epoch (default: one pass over the training frames)")
    o.add_argument("--max-steps", type=int, default=None, help="stop after this many steps in total (and save)")
    o.add_argument("--batch-size", type=int, default=64, help="samples per step")
    o.add_argument("--lr", type=float, default=3e-4, help="peak learning rate (AdamW)")
    o.add_argument("--weight-decay", type=float, default=0.05, help="AdamW weight decay")
    o.add_argument("--warmup-steps", type=int, default=200, help="linear warm-up steps before the cosine decay")
    o.add_argument("--clip-grad", type=float, default=1.0, help="gradient-norm clipping")
    o.add_argument("--bf16", default="auto", choices=["auto", "on", "off"],
                   help="bfloat16 autocast (auto: on with CPU AMX or AVX512-BF16, or a bf16 GPU)")
    o.add_argument("--loss-weights", default=None,
                   help='JSON weights per head, e.g. \'{"distance": 0.1}\' (0 switches a term off)')
    o.add_argument("--waypoint-weights", default=None, metavar="W1,W2,...",
                   help="one weight per waypoint inside the waypoints loss, comma-separated (default: all 1, the "
                        "paper). The paper's sum is dominated by the far waypoints; a robot that re-plans every step "
                        "drives only the first ones, e.g. 1 + 30/k^2: "
                        "31,8.5,4.33,2.88,2.2,1.83,1.61,1.47,1.37,1.3")
    o.add_argument("--pose-weights", default=None, metavar="X,Y,COS,SIN",
                   help="weights of a pose error's four components inside every pose loss (waypoints, relative pose, "
                        "global path), comma-separated (default: 1,1,1,1, the paper). Navigation data is mostly "
                        "forward motion; e.g. 1,4,1,4 asks for the sideways part (which way to turn) more strongly")
    o.add_argument("--max-goal-frames", type=int, default=40, help="goals are at most this many frames ahead")
    o.add_argument("--no-augment", action="store_true", help="disable crop and colour augmentation")
    o.add_argument("--max-crop", type=float, default=0.1, metavar="F",
                   help="augmentation crops keep 1 - U(0, F) of the image side at a random place, then resize "
                        "(0: no crops, colour jitter only). A crop moves what is at the image's edge, e.g. a door "
                        "frame beside the robot, while the labels stay")
    o.add_argument("--flip-prob", type=float, default=0.0,
                   help="share of samples mirrored left-right, images and labels together (needs a camera on the "
                        "robot's centre line)")
    o.add_argument("--negative-prob", type=float, default=0.0,
                   help="share of samples whose goal is a look-alike place of the same building, at least "
                        "--negative-min-distance away; they train the distance head only, to call it far (needs "
                        "datasets that share a metric frame, as pignav-demo datagen writes; default 0: none)")
    o.add_argument("--negative-min-distance", type=float, default=3.0, metavar="M",
                   help="straight-line metres a negative goal is at least from the observation")
    o.add_argument("--negative-max-distance", type=float, default=None, metavar="M",
                   help="metres at which a negative's lower bound is capped (default: --max-goal-frames spacings, "
                        "the farthest goal a plain sample shows)")
    o.add_argument("--backward-prob", type=float, default=0.0,
                   help="share of the other samples read backward: observation and goal swapped (the goal behind "
                        "the robot), the path distance the only target. Topological maps and the navigator read "
                        "pairs both ways, training never shows the second (docs/training.md, 'Session 42')")
    o.add_argument("--cross-prob", type=float, default=0.0,
                   help="share of the other samples whose goal is another drive's frame near the observation, the "
                        "path length between them the only target: what a topological map asks (which of its nearby "
                        "places am I at?). Needs a pairs.json in the data folders: `pignav-demo pairs DIR` writes one "
                        "(docs/training.md, 'Cross-drive pairs'; default 0: none)")
    o.add_argument("--val-fraction", type=float, default=argparse.SUPPRESS,
                   help="share of the --data trajectories held out for validation (default: 0.05; not with "
                        "--val-data)")
    o.add_argument("--val-data", action="append", default=None, metavar="DIR[:SPACING]",
                   help="validate on every trajectory of this folder instead (repeatable; not one of the --data "
                        "folders, which are then trained on in full): the same set for every run, so their "
                        "validation losses compare")
    o.add_argument("--save-every", type=int, default=500, help="also save OUT/last every N steps")
    o.add_argument("--seed", type=int, default=0, help="random seed (weights, batches, augmentation)")
    o.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.set_defaults(func=cmd_train)
    add_pretrain_parser(sub)


def _model_args(g: argparse._ArgumentGroup) -> None:
    """The model-shape options `pignav train` and `pignav pretrain` share."""
    g.add_argument("--size", default=DEFAULTS["size"], choices=[*SIZE_PRESETS, "custom"], help="size preset")
    g.add_argument("--image-size", type=int, default=None, help="input side in pixels (default 224, or the init's)")
    g.add_argument("--patch-size", type=int, default=DEFAULTS["patch_size"], help="patch side in pixels")
    g.add_argument("--width", type=int, default=None, help="override the preset's width")
    g.add_argument("--depth", type=int, default=None, help="override the preset's depth (number of blocks)")
    g.add_argument("--num-heads", type=int, default=None, help="override the preset's attention heads")


def _check_resume(args: argparse.Namespace) -> None:
    last = Path(args.out) / "last" / "trainer_state.json"
    if args.resume and not last.is_file():
        raise ConfigError(f"--resume: {last} does not exist; start without --resume")
    if not args.resume and last.is_file():
        raise ConfigError(f"{args.out} already holds a run; pass --resume to continue it or pick another --out")


def _numbers(text: str | None, option: str, expected: str) -> list[float] | None:
    """A comma-separated option's numbers (None: not given); a clear error naming `option` otherwise."""
    if not text:
        return None
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"{option}: expected {expected}, got {text!r}") from None


def _like_config(args: argparse.Namespace) -> PigNavConfig:
    """`--like`: the model config of a bundled name or checkpoint directory, changed by the model options given
    beside it (those not given keep the checkpoint's; one given at its default's value changes it all the same)."""
    if args.init is not None:
        raise ConfigError(f"--like and --init both choose the start: --like {args.like} trains its shape from random "
                          f"weights, --init {args.init} starts from those weights; give one of them")  # fmt: skip
    config = load_config(args.like)
    if _given(args, "size") and args.size != config.size:
        raise ConfigError(f"--like {args.like} is size {config.size!r} (width {config.width}, depth {config.depth}); "
                          f"--size {args.size} would replace all of it: leave --size out, or change the shape with "
                          f"--width / --depth / --num-heads")  # fmt: skip
    changes = {k: getattr(args, k) for k in ("image_size", "width", "depth", "num_heads") if getattr(args, k)}
    for name in ("patch_size", "fusion"):
        if _given(args, name):
            changes[name] = getattr(args, name)
    if _given(args, "heads"):
        changes["heads"] = tuple(h.strip() for h in args.heads.split(",") if h.strip())
    if hasattr(args, "spacing"):
        changes["metric_waypoint_spacing"] = args.spacing
    try:
        return config.replace(**changes)
    except ConfigError as exc:
        raise ConfigError(f"--like {args.like} with {sorted(changes)} changed: {exc}") from None


def cmd_train(args: argparse.Namespace) -> int:
    _check_resume(args)
    model_config = None
    if args.like is not None:
        model_config = _like_config(args)
    elif args.init is None or Path(args.init).suffix in (".pth", ".pt", ".safetensors", ".bin") or args.image_size:
        model_config = PigNavConfig(
            size=args.size, image_size=args.image_size or 224, patch_size=args.patch_size, width=args.width,
            depth=args.depth, num_heads=args.num_heads, fusion=args.fusion, goal_embed=args.goal_embed or "image",
            heads=tuple(h.strip() for h in args.heads.split(",") if h.strip()),
            metric_waypoint_spacing=getattr(args, "spacing", 0.25),
        )  # fmt: skip
    try:
        weights = json.loads(args.loss_weights) if args.loss_weights else {}
    except json.JSONDecodeError as exc:
        raise ConfigError(f"--loss-weights: not JSON ({exc.msg}): {args.loss_weights!r}; e.g. "
                          '\'{"distance": 0.2, "global_path": 0.2}\'') from None  # fmt: skip
    if not isinstance(weights, dict):
        raise ConfigError(f"--loss-weights: expected a JSON object of head -> weight, got {args.loss_weights!r}")
    wp_weights = _numbers(args.waypoint_weights, "--waypoint-weights", "comma-separated numbers such as "
                          "4,2,1,1,1,1,1,1,1,1")
    pose_weights = _numbers(args.pose_weights, "--pose-weights", "4 comma-separated numbers (x, y, cos, sin) such "
                            "as 1,4,1,4")
    cfg = TrainConfig(
        data=args.data, out=args.out, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
        weight_decay=args.weight_decay, warmup_steps=args.warmup_steps, clip_grad=args.clip_grad, bf16=args.bf16,
        seed=args.seed, val_fraction=getattr(args, "val_fraction", None), val_data=args.val_data,
        max_goal_frames=args.max_goal_frames,
        augment=not args.no_augment, max_crop=args.max_crop, flip_prob=args.flip_prob, loss_weights=weights,
        waypoint_weights=wp_weights, pose_weights=pose_weights,
        negative_prob=args.negative_prob, negative_min_distance=args.negative_min_distance,
        negative_max_distance=args.negative_max_distance, backward_prob=args.backward_prob,
        cross_prob=args.cross_prob,
        steps_per_epoch=args.steps_per_epoch,
        max_steps=args.max_steps, save_every=args.save_every, init=args.init, threads=args.threads,
        context_frames=args.context_frames, spacing=getattr(args, "spacing", None), goal_embed=args.goal_embed,
        like=args.like,
    )  # fmt: skip
    out = train(cfg, model_config)
    print(f"saved {out}  (load it with Policy.from_pretrained({str(out)!r}))")
    return 0


def add_pretrain_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "pretrain",
        help="pre-train a model's encoder on dataset frames by masked-image modelling (MAE or cross-view)",
        description=(
            "Pre-train the encoder by masked-image modelling on the frames of GNM-layout datasets (no labels "
            "are read): MAE on single frames (the paper's encoder initialisation), or, with --pair-gap G, "
            "cross-view: two frames of one trajectory at most G frames apart in one early-fusion pass, one of them "
            "masked, so the encoder learns to find one view's content in the other. Writes OUT/last (a checkpoint "
            "with untrained heads: fine-tune it with `pignav train --init OUT/last`), OUT/log.jsonl and "
            "OUT/reconstructions.png. Example: pignav pretrain --data data/apt --size tiny --image-size 64 "
            "--patch-size 8 --depth 4 --steps 2000 --out runs/mae"
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--data", action="append", required=True, metavar="DIR[:SPACING]",
                   help="a GNM-layout dataset folder (repeatable); only its frames (and, with --pair-gap, which "
                        "trajectory each belongs to) are used")
    p.add_argument("--out", required=True, help="output folder for OUT/last, log.jsonl and reconstructions.png")
    p.add_argument("--init", default=None,
                   help="continue from a bundled checkpoint name or checkpoint directory (default: random weights)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in OUT (requires OUT/last/trainer_state.json)")
    g = p.add_argument_group("model (ignored with --init or --resume)")
    _model_args(g)
    m = p.add_argument_group("masking")
    m.add_argument("--pair-gap", type=int, default=0, metavar="G",
                   help="0: MAE on single frames; G > 0: cross-view pairs of frames at most G apart in one "
                        "trajectory, one of them masked")
    m.add_argument("--mask-ratio", type=float, default=None,
                   help="share of the masked image's patches hidden (default 0.75 for MAE, 0.9 cross-view)")
    m.add_argument("--decoder-width", type=int, default=128, help="width of the (discarded) decoder")
    m.add_argument("--decoder-depth", type=int, default=2, help="blocks of the decoder")
    m.add_argument("--decoder-heads", type=int, default=4, help="attention heads of the decoder")
    o = p.add_argument_group("optimisation")
    o.add_argument("--steps", type=int, default=2000, help="optimizer steps in total")
    o.add_argument("--batch-size", type=int, default=128, help="samples per step")
    o.add_argument("--lr", type=float, default=1e-3, help="peak learning rate (AdamW)")
    o.add_argument("--weight-decay", type=float, default=0.05, help="AdamW weight decay")
    o.add_argument("--warmup-steps", type=int, default=100, help="linear warm-up steps before the cosine decay")
    o.add_argument("--clip-grad", type=float, default=1.0, help="gradient-norm clipping")
    o.add_argument("--bf16", default="auto", choices=["auto", "on", "off"],
                   help="bfloat16 autocast (auto: on with CPU AMX or AVX512-BF16, or a bf16 GPU)")
    o.add_argument("--no-augment", action="store_true", help="disable crop and colour augmentation")
    o.add_argument("--max-crop", type=float, default=0.1, metavar="F",
                   help="augmentation crops keep 1 - U(0, F) of the image side (0: colour jitter only)")
    o.add_argument("--val-fraction", type=float, default=0.05, help="share of trajectories held out")
    o.add_argument("--val-every", type=int, default=500, help="validate (and redraw reconstructions.png) every N steps")
    o.add_argument("--save-every", type=int, default=200, help="save OUT/last every N steps")
    o.add_argument("--seed", type=int, default=0, help="random seed (weights, batches, masks, augmentation)")
    o.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.set_defaults(func=cmd_pretrain)


def cmd_pretrain(args: argparse.Namespace) -> int:
    from .mae import PretrainConfig, pretrain

    _check_resume(args)
    model_config = None
    if args.init is None:
        model_config = PigNavConfig(
            size=args.size, image_size=args.image_size or 224, patch_size=args.patch_size, width=args.width,
            depth=args.depth, num_heads=args.num_heads,
        )  # fmt: skip
    cfg = PretrainConfig(
        data=args.data, out=args.out, steps=args.steps, batch_size=args.batch_size, mask_ratio=args.mask_ratio,
        pair_gap=args.pair_gap, decoder_width=args.decoder_width, decoder_depth=args.decoder_depth,
        decoder_heads=args.decoder_heads, lr=args.lr, weight_decay=args.weight_decay, warmup_steps=args.warmup_steps,
        clip_grad=args.clip_grad, bf16=args.bf16, seed=args.seed, val_fraction=args.val_fraction,
        augment=not args.no_augment, max_crop=args.max_crop, save_every=args.save_every, val_every=args.val_every,
        init=args.init, threads=args.threads,
    )  # fmt: skip
    out = pretrain(cfg, model_config)
    print(f"saved {out}  (heads untrained: fine-tune it with `pignav train --init {out} ...`)")
    return 0
