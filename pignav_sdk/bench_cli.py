"""`pignav bench` (latency next to this machine's matmul peak) and `pignav export` (ONNX, checked)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .config import SIZE_PRESETS


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="time Policy.step next to this machine's matmul peak and a naive float32 reference",
        description=(
            "Warm up, then time the real Policy.step path (uint8 camera frames, preprocessing included and also "
            "timed alone), the model alone, a naive float32 eager reference of the same network, and a 2048 "
            "matmul in the same dtype, interleaved so that machine load hits all alike. Prints p50/p90 latency, "
            "steps/s, GFLOP/step, achieved GFLOP/s, the peak, the speed-up and the deviation from float32. "
            "Example: pignav bench --size base --dtype bfloat16 --threads 2 --json bench.json"
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--size", "--model", dest="model", default="base", metavar="tiny|small|base|NAME_OR_DIR",
                   help=f"a size preset {list(SIZE_PRESETS)} (random weights) or a bundled name / checkpoint dir")
    p.add_argument("--image-size", type=int, default=None, help="model input side in pixels (default 224 or ckpt's)")
    p.add_argument("--patch-size", type=int, default=None, help="change a size preset's patch size (default 16)")
    p.add_argument("--depth", type=int, default=None, help="change a size preset's depth (default 12)")
    p.add_argument("--goal-embed", default=None, choices=["image", "pair"],
                   help="a size preset's goal embedding (default image, the paper's; pair: PigNavConfig.goal_embed)")
    p.add_argument("--dtype", default="float32", choices=["float32", "bfloat16", "int8"], help="compute dtype")
    p.add_argument("--batch", type=int, default=1,
                   help="B > 1 also times one step_batch of 1 observation against B goals")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--frame", default="480x640", metavar="HxW", help="camera frame size (uint8 RGB)")
    p.add_argument("--seconds", type=float, default=10.0, help="about how long the timed part runs")
    p.add_argument("--peak-size", type=int, default=2048, metavar="N", help="side of the square matmul for the peak")
    p.add_argument("--no-reference", action="store_true", help="skip the naive float32 reference")
    p.add_argument("--onnx", action="store_true", help="also export to ONNX and time onnxruntime")
    p.add_argument("--frames", default=None, metavar="DIR",
                   help="measure the deviation from float32 on the .jpg/.png frames under DIR (default synthetic)")
    p.add_argument("--pairs", type=int, default=16, help="(obs, goal) pairs for the deviation from float32")
    p.add_argument("--profile", action="store_true", help="also print the top operators of a torch.profiler run")
    p.add_argument("--json", default=None, metavar="OUT", help="also write the result as JSON to OUT")
    p.add_argument("--table", nargs="+", default=None, metavar="JSON",
                   help="do not run: print the Markdown table of saved --json results")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser(
        "export",
        help="export a model to ONNX and check onnxruntime against torch",
        description=(
            "Write the float32 network as ONNX (inputs obs, goal: preprocessed (B, 3, S, S) float32; outputs in "
            "normalised units, the config in the metadata) and check that onnxruntime reproduces torch. "
            "Example: pignav export --onnx model.onnx --model pignav-sim"
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--onnx", required=True, metavar="OUT", help="the .onnx file to write")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--model", default=None, metavar="NAME_OR_DIR", help="a bundled checkpoint name or directory")
    g.add_argument("--size", default=None, choices=list(SIZE_PRESETS), help="a size preset with random weights")
    p.add_argument("--image-size", type=int, default=None, help="model input side in pixels")
    p.add_argument("--patch-size", type=int, default=None, help="change a size preset's patch size (default 16)")
    p.add_argument("--depth", type=int, default=None, help="change a size preset's depth (default 12)")
    p.add_argument("--goal-embed", default=None, choices=["image", "pair"],
                   help="a size preset's goal embedding (default image, the paper's; pair: PigNavConfig.goal_embed)")
    p.add_argument("--opset", type=int, default=17, help="ONNX opset")
    p.add_argument("--no-check", action="store_true", help="skip the onnxruntime comparison")
    p.set_defaults(func=cmd_export)


def _frame_size(text: str) -> tuple[int, int]:
    from .errors import ConfigError

    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--frame must look like 480x640 (HxW), got {text!r}") from None
    if h <= 0 or w <= 0:
        raise ConfigError(f"--frame sides must be > 0, got {text!r}")
    return h, w


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import format_result, markdown_table, run_benchmark

    if args.table:
        print(markdown_table([json.loads(Path(f).read_text()) for f in args.table]))
        return 0
    result = run_benchmark(
        args.model, image_size=args.image_size, dtype=args.dtype, batch=args.batch, threads=args.threads,
        frame_size=_frame_size(args.frame), seconds=args.seconds, reference=not args.no_reference,
        with_onnx=args.onnx, frames_dir=args.frames, deviation_pairs=args.pairs, peak_n=args.peak_size,
        patch_size=args.patch_size, depth=args.depth, goal_embed=args.goal_embed, profile=args.profile, log=print,
    )  # fmt: skip
    print(format_result(result))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .bench import load_policy
    from .export import export_onnx

    policy, weights = load_policy(args.model or args.size or "tiny", image_size=args.image_size,
                                  patch_size=args.patch_size, depth=args.depth, goal_embed=args.goal_embed)
    report = export_onnx(policy, args.onnx, opset=args.opset, check=not args.no_check)
    print(f"wrote {report.path}  ({weights} weights; outputs {', '.join(report.outputs)}; opset {report.opset})")
    if report.max_abs_diff is not None:
        print(f"onnxruntime {report.onnxruntime_version} matches torch: max |diff| {report.max_abs_diff:.2e}")
    return 0
