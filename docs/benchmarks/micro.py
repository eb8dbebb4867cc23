"""Micro-benchmarks behind the "What was done" notes of docs/benchmarks.md (one thread, interleaved timing).

python docs/benchmarks/micro.py > docs/benchmarks/micro-t1.txt
python docs/benchmarks/micro.py heads CHECKPOINT_DIR FRAMES_DIR > docs/benchmarks/micro-heads-t1.txt
"""

import os
import sys

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from pignav_sdk import PigNavConfig, Policy
from pignav_sdk.bench import deviation, load_frame_pairs, time_interleaved
from pignav_sdk.precision import bfloat16_copy


def main() -> None:
    torch.set_num_threads(1)
    print(f"load {os.getloadavg()[0]:.2f}, torch {torch.__version__}, 1 thread; p50 ms (p90 ms)")
    policy = Policy.from_config(PigNavConfig(size="base"), seed=0)
    x, g = torch.randn(1, 3, 224, 224), torch.randn(1, 3, 224, 224)
    unpacked, packed = bfloat16_copy(policy.model, pack=False), bfloat16_copy(policy.model)

    def under_autocast(model):
        def run():
            with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
                return model(x, g)

        return run

    fns = {
        "ViT-B bf16 autocast on float32 weights (before)": under_autocast(policy.model),
        "ViT-B bf16 weights cast once": under_autocast(unpacked),
        "ViT-B bf16 cast once + packed + GELU folded (now)": under_autocast(packed),
    }
    report(time_interleaved(fns, seconds=20, rounds=4))

    h, T, d = 12, 393, 64
    qkv = torch.randn(1, T, 3, h, d).bfloat16()
    q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)
    scores = torch.randn(h, T, T)

    def manual():
        return torch.softmax((q * d**-0.5) @ k.transpose(-2, -1), dim=-1) @ v

    with torch.inference_mode():
        fns = {
            "attention, one ViT-B layer, bf16 SDPA (flash)": lambda: F.scaled_dot_product_attention(q, k, v),
            "attention, one ViT-B layer, bf16 manual softmax(QK^T)V": manual,
            "softmax alone over 12 x 393 x 393 float32": lambda: torch.softmax(scores, -1),
        }
        report(time_interleaved(fns, seconds=6, rounds=4))

    rng = np.random.default_rng(0)
    frame = cv2.resize(rng.integers(0, 256, (30, 40, 3), dtype=np.uint8), (640, 480))[:, 80:560].copy()
    fns = {
        f"OpenCV INTER_AREA resize 480x480 -> {s}x{s} uint8": (
            lambda s=s: cv2.resize(frame, (s, s), interpolation=cv2.INTER_AREA)
        )
        for s in (64, 224)
    }
    report(time_interleaved(fns, seconds=3, rounds=4))


def heads(checkpoint: str, frames: str) -> None:
    """Deviation from float32 and model-call time of the bf16 copy with bf16 (default) or float32 heads."""
    torch.set_num_threads(1)
    print(f"load {os.getloadavg()[0]:.2f}, {checkpoint}, 32 pairs from {frames}, 1 thread")
    p32 = Policy.from_pretrained(checkpoint)
    obs, goals = load_frame_pairs(frames, 32)
    o, _ = p32.preprocess(obs[:1])
    g, _ = p32.preprocess(goals[:1])
    ref = p32.step_batch(obs, goals)
    fns = {}
    for name, fp32_heads in (("bf16 heads (Policy)", False), ("float32 heads", True)):
        p16 = Policy(p32.model, dtype="bfloat16")
        p16._fast = (None, bfloat16_copy(p32.model, heads_in_float32=fp32_heads))
        p16._inference_model = lambda p16=p16: p16._fast[1]  # pin the variant
        d = deviation(ref, p16.step_batch(obs, goals))
        print(
            f"{name:20s} waypoints max {d['waypoints_cm_max']:.3f} cm, mean {d['waypoints_cm_mean']:.3f} cm, "
            f"yaw max {d['waypoints_yaw_deg_max']:.3f} deg, distance max {d['distance_m_max']:.4f} m"
        )
        fns[f"model call, {name}"] = lambda p16=p16: p16.predict_normalized(o, g)
    report(time_interleaved(fns, seconds=6, rounds=4))


def report(timings: dict) -> None:
    for name, t in timings.items():
        print(f"{t['p50_ms']:9.3f} ({t['p90_ms']:8.3f})  {name}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["heads"]:
        heads(*sys.argv[2:4])
    else:
        main()
