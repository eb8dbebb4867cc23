"""Latency of the real `Policy.step` path, side by side with this machine's matmul peak and a naive reference.

Everything a result reports is timed in the same run, *interleaved* (round after round, each timed call in
turn), so that a shared or throttled machine slows all of them alike and the ratios stay meaningful:

* ``step``: `Policy.step` on two uint8 camera frames (480 x 640 by default), preprocessing included;
  with ``batch > 1`` also ``batch``: one `Policy.step_batch` of one observation against B goal frames
  (what topological-map localisation does), and ``batch_prepared``: the same call with the B goals prepared
  beforehand (`Policy.prepare`, as `TopoNavigator` keeps a map's nodes), so the observation alone is
  preprocessed in the call;
* ``preprocess``: `Policy.preprocess` of the two frames alone, and ``model``: `Policy.predict_normalized`
  on the preprocessed tensors alone;
* ``reference``: the same network and weights written the naive way (`NaiveReference`: float32,
  eager, ``nn.MultiheadAttention``), on the preprocessed tensors;
* ``peak``: one square 2048 matmul in the run's dtype (``int8``: the kernel the int8 copy runs, oneDNN's uint8 x
  int8 ``qlinear_pointwise`` where it works, else torch.ao's quantized Linear, else `torch._int_mm`;
  ``peak_kernel`` names it).

Derived figures (JSON keys): ``steps_per_s`` = 1000 / step p50; ``gflop_per_step`` = the model's analytic
matmul FLOPs (`PigNavModel.flops_per_step`); ``achieved_gflops`` = gflop_per_step * steps_per_s;
``peak_gflops`` from the peak's p50; ``achieved_over_peak``; ``speedup_vs_reference`` = reference p50 /
model p50 (model paths only, preprocessing excluded from both); ``deviation``: how far this dtype's outputs
are from float32's on the same weights and frames (waypoint and relative-pose positions in cm, yaw in
degrees, distance in m), all pairs in one `step_batch`; ``deviation_step``: the same with one `step` per pair
(what a robot's loop runs; the bf16 copy of a small model keeps its first block float32 there only);
``onnx`` (with ``with_onnx``): onnxruntime's latency on the exported float32 model.
``machine.loadavg`` is the 1-minute load average before and after the run; ``kernels`` names the Linear
implementation the run's dtype used (e.g. oneDNN's int8 ``qlinear_pointwise`` or torch.ao's fallback).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from .config import SIZE_PRESETS, PigNavConfig
from .errors import ConfigError
from .modeling.pignav import GOAL, OBS, PigNavModel
from .policy import Policy, StepOutput
from .precision import _onednn_int8_works, _quantize_dynamic, cpu_features, int8_engine

SIZES = tuple(SIZE_PRESETS)
BENCH_DTYPES = ("float32", "bfloat16", "int8")


# -- the naive reference ----------------------------------------------------------------------------


class _NaiveBlock(nn.Module):
    def __init__(self, block: nn.Module) -> None:
        super().__init__()
        C = block.norm1.normalized_shape[0]
        self.norm1, self.norm2 = copy.deepcopy(block.norm1), copy.deepcopy(block.norm2)
        self.attn = nn.MultiheadAttention(C, block.attn.num_heads, batch_first=True)
        with torch.no_grad():
            self.attn.in_proj_weight.copy_(block.attn.qkv.weight)
            self.attn.in_proj_bias.copy_(block.attn.qkv.bias)
            self.attn.out_proj.weight.copy_(block.attn.proj.weight)
            self.attn.out_proj.bias.copy_(block.attn.proj.bias)
        self.fc1, self.fc2 = copy.deepcopy(block.mlp.fc1), copy.deepcopy(block.mlp.fc2)
        self.ls1, self.ls2 = copy.deepcopy(block.ls1), copy.deepcopy(block.ls2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.norm1(x)
        x = x + self.ls1(self.attn(h, h, h)[0])
        return x + self.ls2(self.fc2(torch.nn.functional.gelu(self.fc1(self.norm2(x)))))


class NaiveReference(nn.Module):
    """The baseline of the speed issue: the same early/late-fusion network and weights as `model`, written the
    way a first implementation would be (float32, eager, ``nn.MultiheadAttention`` with its defaults).

    forward(obs, goal) takes the same (B, 3, S, S) inputs and returns the same named outputs as `PigNavModel`.
    """

    def __init__(self, model: PigNavModel) -> None:
        super().__init__()
        model = copy.deepcopy(model).float().cpu()
        self.fusion = model.config.fusion
        self.patch_embed, self.norm, self.heads = model.patch_embed, model.norm, model.heads
        self.cls_token, self.pos_embed, self.type_embed = model.cls_token, model.pos_embed, model.type_embed
        self.pair_embed = model.pair_embed
        self.blocks = nn.ModuleList(_NaiveBlock(b) for b in model.blocks)
        self.eval()

    def _embed(self, images: torch.Tensor, image_type: int) -> torch.Tensor:
        return self.patch_embed(images) + self.pos_embed[:, 1:] + self.type_embed[image_type]

    def _encode(self, tokens: torch.Tensor) -> torch.Tensor:
        cls = (self.cls_token + self.pos_embed[:, :1]).expand(tokens.shape[0], -1, -1)
        x = torch.cat([cls, tokens], dim=1)
        for block in self.blocks:
            x = block(x)
        return self.norm(x[:, 0])

    def forward(self, obs: torch.Tensor, goal: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.pair_embed is None:
            goal_tokens = self._embed(goal, GOAL)
        else:
            goal_tokens = self.pair_embed(torch.cat([goal, obs], 1)) + self.pos_embed[:, 1:] + self.type_embed[GOAL]
        if self.fusion == "early":
            feature = self._encode(torch.cat([self._embed(obs, OBS), goal_tokens], dim=1))
        else:
            B = obs.shape[0]
            cls_obs, cls_goal = self._encode(torch.cat([self._embed(obs, OBS), goal_tokens])).split(B)
            feature = torch.cat([cls_obs, cls_goal, cls_obs - cls_goal], dim=-1)
        return {name: head(feature) for name, head in self.heads.items()}


# -- inputs -------------------------------------------------------------------------------------------


def synthetic_frames(n: int, height: int = 480, width: int = 640, seed: int = 0) -> list[np.ndarray]:
    """`n` smooth random RGB uint8 frames (low-resolution noise, bilinearly enlarged), H x W x 3."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        small = rng.integers(0, 256, (max(height // 16, 2), max(width // 16, 2), 3), dtype=np.uint8)
        out.append(cv2.resize(small, (width, height), interpolation=cv2.INTER_LINEAR))
    return out


def load_frame_pairs(directory: str | os.PathLike, n: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Up to `n` (observation, goal) RGB frame pairs from real recordings under `directory`.

    Each folder holding .jpg / .png frames named by their index (a GNM-layout trajectory: 0.jpg, 1.jpg, ...)
    gives one pair: the frame a quarter of the way along as the observation, three quarters as the goal.
    Folders are picked evenly spaced in name order.
    """
    suffixes = (".jpg", ".jpeg", ".png")
    folders = sorted({p.parent for p in Path(directory).rglob("*") if p.suffix.lower() in suffixes})
    if not folders:
        raise ConfigError(f"--frames {directory}: no .jpg or .png files found under it")
    picks = [folders[round(i * (len(folders) - 1) / max(n - 1, 1))] for i in range(min(n, len(folders)))]

    def order(path: Path) -> tuple[int, str]:
        return (int(path.stem), "") if path.stem.isdigit() else (1 << 62, path.stem)

    obs, goals = [], []
    for folder in dict.fromkeys(picks):
        files = sorted((p for p in folder.iterdir() if p.suffix.lower() in suffixes), key=order)
        for target, index in ((obs, len(files) // 4), (goals, (3 * len(files)) // 4)):
            target.append(cv2.cvtColor(cv2.imread(str(files[index]), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))
    return obs, goals


# -- timing -------------------------------------------------------------------------------------------


def summarize(seconds: list[float]) -> dict[str, float]:
    """Per-call durations (s) -> p50 / p90 / mean in milliseconds and the sample count."""
    ms = sorted(s * 1000.0 for s in seconds)
    return {
        "p50_ms": statistics.median(ms),
        "p90_ms": ms[min(len(ms) - 1, math.ceil(0.9 * len(ms)) - 1)],
        "mean_ms": statistics.fmean(ms),
        "n": len(ms),
    }


def time_interleaved(
    fns: dict[str, Callable[[], Any]], *, seconds: float = 10.0, rounds: int = 5, warmup: int = 2
) -> dict[str, dict[str, float]]:
    """Time each function in turn, round after round, for about `seconds` in total.

    Every function gets about the same wall time per round (at least one call), so that load changes on a
    shared machine hit all of them alike. Returns `summarize` of each function's per-call times.
    """
    cost = {}
    for name, fn in fns.items():
        for _ in range(warmup):
            fn()
        t = time.perf_counter()
        fn()
        cost[name] = max(time.perf_counter() - t, 1e-6)
    share = seconds / (rounds * len(fns))
    calls = {name: max(1, round(share / c)) for name, c in cost.items()}
    samples: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            for _ in range(calls[name]):
                t = time.perf_counter()
                fn()
                samples[name].append(time.perf_counter() - t)
    return {name: summarize(s) for name, s in samples.items()}


def matmul_peak_fn(dtype: str, n: int = 2048) -> tuple[Callable[[], Any], float, str]:
    """A function doing one n x n matmul in `dtype`, its GFLOP (GOP) count and the kernel's name.

    int8: the kernel the int8 copy of a model runs here (`pignav_sdk.precision.int8_copy`): oneDNN's
    ``qlinear_pointwise`` (uint8 x int8, float32 out, as in `Int8Linear`) where it works, else torch.ao's dynamic
    quantized Linear (activations quantized in the call, as the fallback's are), else `torch._int_mm` (int8 x int8
    -> int32). On CPUs without VNNI / AMX-INT8, `torch._int_mm` is a reference loop (about 1 GOP/s on a 2-core
    AVX-512 Xeon) that no model path runs, so it would make a meaningless peak there."""
    gen = torch.Generator().manual_seed(0)
    if dtype == "int8":
        if _onednn_int8_works():
            x = torch.randint(0, 256, (n, n), dtype=torch.uint8, generator=gen)
            w = torch.randint(-127, 128, (n, n), dtype=torch.int8, generator=gen)
            packed = torch.ops.onednn.qlinear_prepack(w, None)
            w_scale, w_zero = torch.ones(n), torch.zeros(n, dtype=torch.int64)
            fn = lambda: torch.ops.onednn.qlinear_pointwise(  # noqa: E731
                x, 1.0, 0, packed, w_scale, w_zero, None, 1.0, 0, torch.float32, "none", [], "")
            return fn, 2 * n**3 / 1e9, "onednn.qlinear_pointwise"
        if int8_engine() is not None:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(0)
                layer = _quantize_dynamic(nn.Sequential(nn.Linear(n, n, bias=False))).eval()
            x = torch.randn(n, n, generator=gen)
            run = torch.inference_mode()(lambda: layer(x))
            return run, 2 * n**3 / 1e9, f"torch.ao dynamic quantized Linear ({int8_engine()})"
        a = torch.randint(-128, 128, (n, n), dtype=torch.int8, generator=gen)
        b = torch.randint(-128, 128, (n, n), dtype=torch.int8, generator=gen)
        return (lambda: torch._int_mm(a, b)), 2 * n**3 / 1e9, "torch._int_mm"
    a = torch.randn(n, n, generator=gen).to(getattr(torch, dtype))
    b = torch.randn(n, n, generator=gen).to(getattr(torch, dtype))
    return (lambda: torch.mm(a, b)), 2 * n**3 / 1e9, "torch.mm"


# -- deviation ----------------------------------------------------------------------------------------


def _position_cm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a[..., :2] - b[..., :2], axis=-1) * 100.0


def _yaw_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.abs(np.angle(np.exp(1j * (a[..., 2] - b[..., 2])))))


def deviation(reference: StepOutput, other: StepOutput) -> dict[str, float]:
    """How far batched `other` is from batched `reference`: max / mean over all poses and samples.

    Keys: ``waypoints_cm_max``, ``waypoints_cm_mean`` (Euclidean xy error), ``waypoints_yaw_deg_max`` and,
    when the heads exist, ``relative_pose_cm_max``, ``global_path_cm_max``, ``distance_m_max``, and the
    reference's own scale ``waypoints_m_mean_abs`` (mean |xy| of the float32 waypoints, metres).
    """
    wp = _position_cm(reference.waypoints, other.waypoints)
    out = {
        "waypoints_cm_max": float(wp.max()),
        "waypoints_cm_mean": float(wp.mean()),
        "waypoints_yaw_deg_max": float(_yaw_deg(reference.waypoints, other.waypoints).max()),
        "waypoints_m_mean_abs": float(np.linalg.norm(reference.waypoints[..., :2], axis=-1).mean()),
    }
    if reference.relative_pose is not None:
        out["relative_pose_cm_max"] = float(_position_cm(reference.relative_pose, other.relative_pose).max())
    if reference.global_path is not None:
        out["global_path_cm_max"] = float(_position_cm(reference.global_path, other.global_path).max())
    if reference.distance is not None:
        out["distance_m_max"] = float(np.abs(reference.distance - other.distance).max())
    return out


# -- the benchmark ------------------------------------------------------------------------------------


def load_policy(
    model: str, *, image_size: int | None = None, dtype: str = "float32", **shape: int | str | None
) -> tuple[Policy, str]:
    """A size preset (random weights, seed 0) or a bundled name / checkpoint directory -> (policy, weights).

    `shape` (``patch_size``, ``depth``, ``goal_embed``, ...: `PigNavConfig` fields) changes a preset; ``None`` values
    are ignored.
    """
    shape = {k: v for k, v in shape.items() if v is not None}
    if model in SIZES:
        config = PigNavConfig(size=model, image_size=image_size or 224, **shape)
        return Policy.from_config(config, seed=0, dtype=dtype), "random (seed 0)"
    if shape:
        raise ConfigError(f"{sorted(shape)} only change a size preset {list(SIZES)}, not the checkpoint {model!r}")
    return Policy.from_pretrained(model, image_size=image_size, dtype=dtype), "checkpoint"


@contextlib.contextmanager
def _torch_threads(threads: int | None) -> Iterator[None]:
    """Run with `threads` torch CPU threads (None: unchanged), restoring the previous count afterwards."""
    previous = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def _kernels(policy: Policy) -> str:
    """Which Linear implementation the policy's inference model runs (for the record of a result)."""
    from .precision import (
        ByBatchSize,
        Float32PatchEmbed,
        FusedHeads,
        InFloat32,
        Int8Block,
        Int8Linear,
        PackedLinear,
        PackedPatchEmbed,
    )  # fmt: skip

    fast = policy._inference_model()
    types = {type(m) for m in fast.modules()}
    embed = {
        PackedPatchEmbed: ", patch embedding packed bf16",
        Float32PatchEmbed: ", patch embedding float32",
    }.get(type(getattr(fast, "patch_embed", None)), "")
    if isinstance(getattr(fast, "pair_embed", None), InFloat32):
        embed += ", pair stem float32"
    blocks = [(i, b) for i, b in enumerate(getattr(fast, "blocks", ())) if isinstance(b, InFloat32 | ByBatchSize)]
    if blocks:
        limit = {b.max_batch for _, b in blocks if isinstance(b, ByBatchSize)}
        embed += (f", block{'s' if len(blocks) > 1 else ''} {', '.join(str(i) for i, _ in blocks)} float32"
                  + (f" in calls of <= {min(limit)} samples" if limit else ""))
    if FusedHeads in types:
        embed += ", heads fused float32"
    if Int8Block in types:
        return f"int8: oneDNN qlinear_pointwise (Int8Block: residual adds fused, three-kernel attention){embed}"
    if Int8Linear in types:
        return f"int8: oneDNN qlinear_pointwise (Int8Linear){embed}"
    if any("quantized" in t.__module__ for t in types):
        return "int8: torch.ao dynamic quantization"
    if PackedLinear in types:
        return f"bfloat16: oneDNN packed linear (PackedLinear){embed}"
    return f"{str(policy.dtype).removeprefix('torch.')}: torch nn.Linear{embed}"  # e.g. bf16 without oneDNN packing


def machine_info() -> dict[str, Any]:
    """What a benchmark figure depends on: the CPU's name, its cores and units (:func:`~pignav_sdk.precision.
    cpu_features`), torch's version and threads, and the 1-minute load average when the figure was taken."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    units = cpu_features()
    return {"cpu": cpu, "cores": os.cpu_count(), "amx": units["amx"], "native_bfloat16": units["native_bfloat16"],
            "int8_vnni": units["int8_vnni"], "torch": torch.__version__,
            "threads": torch.get_num_threads(), "loadavg": [_load()]}  # fmt: skip


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def run_benchmark(
    model: str = "base",
    *,
    image_size: int | None = None,
    dtype: str = "float32",
    batch: int = 1,
    threads: int | None = None,
    frame_size: tuple[int, int] = (480, 640),
    seconds: float = 10.0,
    rounds: int = 5,
    reference: bool = True,
    with_onnx: bool = False,
    frames_dir: str | os.PathLike | None = None,
    deviation_pairs: int = 16,
    peak_n: int = 2048,
    patch_size: int | None = None,
    depth: int | None = None,
    goal_embed: str | None = None,
    profile: bool = False,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Benchmark one (model, dtype, batch) on this machine; returns the JSON-able result (see module doc).

    Args:
        model: ``tiny`` / ``small`` / ``base`` (random weights) or a bundled name / checkpoint directory.
        image_size: run the model at another input side (pixels).
        dtype: ``float32``, ``bfloat16`` or ``int8``.
        batch: B > 1 also times one `step_batch` of one observation against B goals.
        threads: torch CPU threads (default: torch's choice).
        frame_size: (H, W) of the synthetic uint8 camera frames.
        seconds: about how long the interleaved timing runs (warm-up excluded).
        reference: also time the naive float32 reference (`NaiveReference`).
        with_onnx: also export to ONNX and time onnxruntime (needs the ``onnx`` extra).
        frames_dir: recorded trajectories (.jpg / .png) for the deviation measurement instead of synthetic frames.
        deviation_pairs: (obs, goal) pairs the deviation from float32 is measured on (`load_frame_pairs`).
        peak_n: side of the square matmul that measures the peak (2048 in the docs' tables).
        patch_size, depth: change a size preset (e.g. the bundled model's shape: tiny, depth 4, patch 8, 64 px).
        goal_embed: a size preset's goal embedding, ``"image"`` (the paper's) or ``"pair"`` (`PigNavConfig`).
        profile: also run `torch.profiler` over a few steps; ``result["profile"]`` lists the top operators.
        log: progress messages go here (e.g. ``print``).
    """
    if dtype not in BENCH_DTYPES:
        raise ConfigError(f"dtype must be one of {list(BENCH_DTYPES)}, got {dtype!r}")
    if batch < 1:
        raise ConfigError(f"batch must be >= 1, got {batch}")
    say = log or (lambda _msg: None)
    with _torch_threads(threads):
        machine = machine_info()
        policy, weights = load_policy(model, image_size=image_size, dtype=dtype, patch_size=patch_size, depth=depth,
                                      goal_embed=goal_embed)
        net = policy.model
        H, W = frame_size
        obs, goal = synthetic_frames(2, H, W, seed=1)
        goals = synthetic_frames(batch, H, W, seed=2) if batch > 1 else None
        t = time.perf_counter()
        policy.step(obs, goal)  # builds the bf16 / int8 copy
        setup_ms = (time.perf_counter() - t) * 1000.0
        obs_t, _ = policy.preprocess(obs)
        goal_t, _ = policy.preprocess(goal)

        fns: dict[str, Callable[[], Any]] = {
            "step": lambda: policy.step(obs, goal),
            "preprocess": lambda: (policy.preprocess(obs), policy.preprocess(goal)),
            "model": lambda: policy.predict_normalized(obs_t, goal_t),
        }
        if goals is not None:
            fns["batch"] = lambda: policy.step_batch(obs, goals)
            prepared_goals = policy.prepare(goals)
            fns["batch_prepared"] = lambda: policy.step_batch(obs, prepared_goals)
        if reference:
            naive = NaiveReference(net)

            def run_reference() -> Any:
                with torch.no_grad():
                    return naive(obs_t, goal_t)

            fns["reference"] = run_reference
        peak_fn, peak_gflop, peak_kernel = matmul_peak_fn(dtype, peak_n)
        fns["peak"] = peak_fn
        onnx_result = None
        if with_onnx:
            onnx_result, onnx_fns = _onnx_setup(policy, obs_t, goal_t, obs, goal, threads)
            fns.update(onnx_fns)

        say(f"timing {', '.join(fns)} for about {seconds:.0f} s ...")
        timings = time_interleaved(fns, seconds=seconds, rounds=rounds)
        runs = policy._inference_model()  # the copy that runs (bf16 / int8) may compute less than `net`
        gflop = (runs if hasattr(runs, "flops_per_step") else net).flops_per_step() / 1e9
        step_s = timings["step"]["p50_ms"] / 1000.0
        peak = peak_gflop / (timings["peak"]["p50_ms"] / 1000.0)
        c = policy.config
        result: dict[str, Any] = {
            "model": {"name": model, "weights": weights, "size": c.size, "image_size": c.image_size,
                      "patch_size": c.patch_size, "width": c.width, "depth": c.depth, "fusion": c.fusion,
                      "goal_embed": c.goal_embed, "tokens": 1 + 2 * c.num_patches,
                      "params": net.num_parameters()},  # fmt: skip
            "dtype": dtype,
            "kernels": _kernels(policy),
            "batch": batch,
            "frame": [H, W],
            "setup_ms": setup_ms,
            "timings": timings,
            "gflop_per_step": gflop,
            "steps_per_s": 1.0 / step_s,
            "achieved_gflops": gflop / step_s,
            "model_gflops": gflop / (timings["model"]["p50_ms"] / 1000.0),
            "peak_gflops": peak,
            "peak_matmul": peak_n,
            "peak_kernel": peak_kernel,
            "achieved_over_peak": gflop / step_s / peak,
            "speedup_vs_reference": timings["reference"]["p50_ms"] / timings["model"]["p50_ms"] if reference else None,
        }
        if goals is not None:
            result["batch_over_single"] = timings["batch"]["p50_ms"] / timings["step"]["p50_ms"]
            result["batch_goals_per_s"] = batch / (timings["batch"]["p50_ms"] / 1000.0)
            result["batch_prepared_over_single"] = timings["batch_prepared"]["p50_ms"] / timings["step"]["p50_ms"]
        if onnx_result is not None:
            onnx_result["speedup_vs_reference"] = (
                timings["reference"]["p50_ms"] / timings["onnx_model"]["p50_ms"] if reference else None
            )
            result["onnx"] = onnx_result
        result["deviation"] = None
        if dtype != "float32":
            say(f"deviation of {dtype} from float32 on {deviation_pairs} frame pairs ...")
            result["deviation"], result["deviation_step"] = _deviation_vs_float32(
                policy, deviation_pairs, frames_dir, (H, W)
            )
        result["deviation_frames"] = str(frames_dir) if frames_dir else "synthetic"
        if profile:
            say("profiling a few steps ...")
            result["profile"] = profile_step(lambda: policy.step(obs, goal))
        machine["loadavg"].append(_load())
        result["machine"] = machine
        return result


def profile_step(step: Callable[[], Any], *, calls: int = 5, top: int = 10) -> list[dict[str, Any]]:
    """`torch.profiler` over `calls` calls of `step` -> the `top` operators by self CPU time, per call."""
    from torch.profiler import ProfilerActivity, profile

    step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        t = time.perf_counter()
        for _ in range(calls):
            step()
        wall_us = (time.perf_counter() - t) * 1e6 / calls
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    rows = [{"op": "(wall time per call, profiler on)", "self_ms": wall_us / 1000, "share": 1.0, "calls": 1}]
    for e in events[:top]:
        self_us = e.self_cpu_time_total / calls
        rows.append({"op": e.key, "self_ms": self_us / 1000, "share": self_us / wall_us, "calls": e.count // calls})
    other_us = wall_us - sum(e.self_cpu_time_total for e in events) / calls
    rows.append({"op": "(outside torch ops: Python, OpenCV resize, numpy)", "self_ms": other_us / 1000,
                 "share": other_us / wall_us, "calls": 1})  # fmt: skip
    return rows


def _deviation_vs_float32(
    policy: Policy, pairs: int, frames_dir: str | os.PathLike | None, frame_size: tuple[int, int]
) -> tuple[dict[str, float], dict[str, float]]:
    """(batched, stepped): the deviation of one `step_batch` over all pairs, and of one `step` per pair (the two
    can differ: `Policy(dtype="bfloat16")` keeps a small model's first block float32 in small calls only)."""
    if frames_dir:
        obs, goals = load_frame_pairs(frames_dir, pairs)
    else:
        frames = synthetic_frames(2 * pairs, *frame_size, seed=3)
        obs, goals = frames[:pairs], frames[pairs:]
    fp32 = Policy(policy.model, dtype="float32")
    reference = fp32.step_batch(obs, goals)
    steps = [policy.step(o, g) for o, g in zip(obs, goals, strict=True)]

    def stacked(name: str) -> np.ndarray | None:
        values = [getattr(out, name) for out in steps]
        return None if values[0] is None else np.stack([np.asarray(v) for v in values])

    stepped = dataclasses.replace(reference, **{k: stacked(k) for k in ("waypoints", "relative_pose", "distance",
                                                                        "global_path")})  # fmt: skip
    return deviation(reference, policy.step_batch(obs, goals)), deviation(reference, stepped)


def _onnx_setup(
    policy: Policy, obs_t: torch.Tensor, goal_t: torch.Tensor, obs: np.ndarray, goal: np.ndarray, threads: int | None
) -> tuple[dict[str, Any], dict[str, Callable[[], Any]]]:
    from .export import export_onnx, onnx_session

    with tempfile.TemporaryDirectory(prefix="pignav-bench-onnx-") as directory:  # ViT-B: a 350 MB file
        path = Path(directory) / "model.onnx"
        report = export_onnx(policy, path)
        session = onnx_session(path, threads=threads)  # holds the graph in memory; the file can go
    feeds = {"obs": obs_t.numpy(), "goal": goal_t.numpy()}

    def onnx_step() -> Any:
        o, _ = policy.preprocess(obs)
        g, _ = policy.preprocess(goal)
        return session.run(None, {"obs": o.numpy(), "goal": g.numpy()})

    info = {"max_abs_diff": report.max_abs_diff, "onnxruntime": report.onnxruntime_version, "opset": report.opset}
    return info, {"onnx_model": lambda: session.run(None, feeds), "onnx_step": onnx_step}


# -- reporting ----------------------------------------------------------------------------------------


def format_result(r: dict[str, Any]) -> str:
    """A human-readable summary of one `run_benchmark` result."""
    t, m = r["timings"], r["model"]
    lines = [
        f"model      {m['name']} ({m['weights']}): {m['size']} {m['image_size']} px / patch {m['patch_size']}, "
        f"{m['tokens']} tokens, {m['params'] / 1e6:.2f} M params, {r['gflop_per_step']:.2f} GFLOP/step",
        f"machine    {r['machine']['cpu']}, {r['machine']['threads']} threads, torch {r['machine']['torch']}, "
        f"load {r['machine']['loadavg'][0]} -> {r['machine']['loadavg'][-1]}",
        f"dtype      {r['dtype']}   frames {r['frame'][0]}x{r['frame'][1]} uint8   first call {r['setup_ms']:.0f} ms",
    ]

    def row(label: str, key: str) -> str:
        s = t[key]
        return f"{label:<11}p50 {s['p50_ms']:9.3f} ms   p90 {s['p90_ms']:9.3f} ms   (n={s['n']})"

    lines.append(row("step", "step"))
    lines.append(row("preprocess", "preprocess"))
    lines.append(row("model", "model"))
    if "batch" in t:
        lines.append(row(f"batch {r['batch']}", "batch") + f"   = {r['batch_over_single']:.1f}x one step")
        if "batch_prepared" in t:
            lines.append(
                row("  prepared", "batch_prepared")
                + f"   = {r['batch_prepared_over_single']:.1f}x one step (goals prepared beforehand)"
            )
    if "reference" in t:
        lines.append(row("reference", "reference") + "   (naive float32 eager)")
    if "onnx_model" in t:
        lines.append(row("onnx model", "onnx_model") + f"   max |diff| {r['onnx']['max_abs_diff']:.2e}")
        lines.append(row("onnx step", "onnx_step"))
    lines.append(
        f"throughput {r['steps_per_s']:.1f} steps/s, {r['achieved_gflops']:.0f} GFLOP/s achieved "
        f"(model alone {r['model_gflops']:.0f}); {r['dtype']} 2048-matmul peak {r['peak_gflops']:.0f} GFLOP/s "
        f"-> {100 * r['achieved_over_peak']:.0f}% of peak"
    )
    if r["speedup_vs_reference"] is not None:
        lines.append(f"speed-up   {r['speedup_vs_reference']:.2f}x vs the naive float32 reference (model paths)")
    if r["dtype"] == "bfloat16" and r.get("machine", {}).get("native_bfloat16") is False:
        lines.append("note       this CPU has no AMX or AVX512-BF16: bfloat16 is emulated here "
                     "(float32 is usually faster)")
    for key, how in (("deviation_step", "one step per pair"), ("deviation", "one step_batch")):
        d = r.get(key)
        if not d:
            continue
        extra = f", distance {d['distance_m_max']:.4f} m" if "distance_m_max" in d else ""
        lines.append(
            f"deviation  vs float32 ({r['deviation_frames']} frames, {how}): waypoints max "
            f"{d['waypoints_cm_max']:.3f} cm (mean {d['waypoints_cm_mean']:.3f} cm, yaw "
            f"{d['waypoints_yaw_deg_max']:.3f} deg){extra}; float32 waypoints |xy| mean "
            f"{d['waypoints_m_mean_abs']:.3f} m"
        )
    if r.get("deviation") and r["deviation_frames"] == "synthetic" and r["model"].get("weights") == "checkpoint":
        lines.append("           (smooth-noise frames understate a trained model's deviation: measure it on "
                     "your own recordings with --frames DIR)")
    for row in r.get("profile") or []:
        lines.append(f"profile    {row['self_ms']:8.3f} ms {100 * row['share']:5.1f}%  {row['calls']:4d}x  {row['op']}")
    return "\n".join(lines)


def markdown_table(results: list[dict[str, Any]]) -> str:
    """Several results -> one Markdown table (the one in docs/benchmarks.md)."""
    head = (
        "| model | weights | dtype | B | load | step p50 / p90 ms | preprocess ms | model ms | steps/s "
        "| GFLOP/step | GFLOP/s | peak GFLOP/s | of peak | reference ms | speed-up "
        "| waypoint dev. max cm | distance dev. max m |"
    )
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        t, m = r["timings"], r["model"]
        d = r.get("deviation_step") or r.get("deviation") or {}  # the B = 1 row: one step per pair where measured
        batched = r.get("deviation") if r.get("deviation_step") else None  # older results: one figure for both
        load = r["machine"]["loadavg"]
        name = f"{m['name']} {m['image_size']}px p{m['patch_size']} d{m['depth']}"
        ref = f"{t['reference']['p50_ms']:.1f}" if "reference" in t else "-"
        speed = f"{r['speedup_vs_reference']:.2f}x" if r.get("speedup_vs_reference") else "-"
        wp = f"{d['waypoints_cm_max']:.3f}" if "waypoints_cm_max" in d else "-"
        dist = f"{d['distance_m_max']:.4f}" if "distance_m_max" in d else "-"
        lines.append(
            f"| {name} | {r['model']['weights']} | {r['dtype']} | 1 | {load[0]}-{load[-1]} "
            f"| {t['step']['p50_ms']:.2f} / {t['step']['p90_ms']:.2f} | {t['preprocess']['p50_ms']:.2f} "
            f"| {t['model']['p50_ms']:.2f} | {r['steps_per_s']:.1f} | {r['gflop_per_step']:.2f} "
            f"| {r['achieved_gflops']:.0f} | {r['peak_gflops']:.0f} | {100 * r['achieved_over_peak']:.0f}% "
            f"| {ref} | {speed} | {wp} | {dist} |"
        )
        if "batch" in t:  # the batched deviation (one step_batch over the deviation pairs) goes with it
            bwp = f"{batched['waypoints_cm_max']:.3f}" if batched else "-"
            bdist = f"{batched['distance_m_max']:.4f}" if batched and "distance_m_max" in batched else "-"
            lines.append(
                f"| {name} | {r['model']['weights']} | {r['dtype']} | {r['batch']} (1 obs) | {load[0]}-{load[-1]} "
                f"| {t['batch']['p50_ms']:.2f} / {t['batch']['p90_ms']:.2f} | - | - "
                f"| {r['batch_goals_per_s']:.0f} goals/s | - | - | - | - | - "
                f"| {r['batch_over_single']:.1f}x one step | {bwp} | {bdist} |"
            )
        if "batch_prepared" in t:
            bp = t["batch_prepared"]
            lines.append(
                f"| {name} | {r['model']['weights']} | {r['dtype']} | {r['batch']} (1 obs, goals prepared) "
                f"| {load[0]}-{load[-1]} | {bp['p50_ms']:.2f} / {bp['p90_ms']:.2f} | - | - "
                f"| {r['batch'] / (bp['p50_ms'] / 1000.0):.0f} goals/s | - | - | - | - | - "
                f"| {r['batch_prepared_over_single']:.1f}x one step | - | - |"
            )
        if "onnx_model" in t:
            o = r["onnx"]
            sp = f"{o['speedup_vs_reference']:.2f}x" if o.get("speedup_vs_reference") else "-"
            lines.append(
                f"| {name} | {r['model']['weights']} | onnxruntime float32 | 1 | {load[0]}-{load[-1]} "
                f"| {t['onnx_step']['p50_ms']:.2f} / {t['onnx_step']['p90_ms']:.2f} | - "
                f"| {t['onnx_model']['p50_ms']:.2f} | {1000 / t['onnx_step']['p50_ms']:.1f} "
                f"| {r['gflop_per_step']:.2f} | {r['gflop_per_step'] / t['onnx_step']['p50_ms'] * 1000:.0f} | - | - "
                f"| {ref} | {sp} | max abs diff {o['max_abs_diff']:.1e} (normalised) | - |"
            )
    return "\n".join(lines)
