"""Session 15: where the bundled checkpoint's bfloat16 deviation from float32 comes from (version 5).

    python docs/benchmarks/s15/bf16_probe.py [--frames /tmp/pignav-frames-s0-seed9] [--json OUT]

Runs `Policy(dtype="bfloat16")` as shipped, then the same copy with one part of every encoder block put back in
float32 (autocast off), on the 48 simulator frame pairs of `run.sh`, and prints the waypoints' deviation from
float32 (max / mean, cm) and the distance head's (max, m). Deviation only: timings of these variants are not
measured here (the variants are not optimised paths).
"""

from __future__ import annotations

import argparse
import copy
import json

import torch
import torch.nn.functional as F
from torch import nn

from pignav_sdk import Policy
from pignav_sdk.bench import deviation, load_frame_pairs
from pignav_sdk.precision import InFloat32


class SdpaInFloat32(nn.Module):
    """The copy's bf16 qkv / proj linears around softmax(QK^T)V computed in float32."""

    def __init__(self, attn: nn.Module) -> None:
        super().__init__()
        self.attn = attn

    def forward(self, x: torch.Tensor, *, first_only: bool = False) -> torch.Tensor:
        a = self.attn
        B, T, C = x.shape
        q, k, v = a.qkv(x).float().reshape(B, T, 3, a.num_heads, C // a.num_heads).permute(2, 0, 3, 1, 4).unbind(0)
        if first_only:
            q = q[:, :, :1]
        with torch.autocast(x.device.type, enabled=False):
            y = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(B, q.shape[2], C)
        return a.proj(y)


def variants(fp32: nn.Module):
    def attention(fast):
        for i, b in enumerate(fast.blocks):
            b.attn = InFloat32(copy.deepcopy(fp32.blocks[i].attn))

    def sdpa(fast):
        for b in fast.blocks:
            b.attn = SdpaInFloat32(b.attn)

    def linear(name):
        def put(fast):
            for i, b in enumerate(fast.blocks):
                setattr(b.attn, name, InFloat32(copy.deepcopy(getattr(fp32.blocks[i].attn, name))))

        return put

    def block(j):
        def put(fast):
            fast.blocks[j] = InFloat32(copy.deepcopy(fp32.blocks[j]))

        return put

    yield "bf16 as shipped", lambda fast: None
    yield "attention (qkv, softmax, proj) float32", attention
    yield "softmax(QK^T)V only float32", sdpa
    yield "qkv linear only float32", linear("qkv")
    yield "attention proj only float32", linear("proj")
    for j in range(len(fp32.blocks)):
        yield f"block {j} float32", block(j)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--frames", default="/tmp/pignav-frames-s0-seed9", help="run.sh's simulator frames")
    ap.add_argument("--pairs", type=int, default=48)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    torch.set_num_threads(2)
    obs, goals = load_frame_pairs(args.frames, args.pairs)
    ref = Policy.from_pretrained(args.model, dtype="float32")
    base = ref.step_batch(obs, goals)
    rows = []
    for label, change in variants(ref.model):
        pol = Policy.from_pretrained(args.model, dtype="bfloat16")
        pol.step_batch(obs[:1], goals[:1])  # builds the bf16 copy
        change(pol._fast[1])
        d = deviation(base, pol.step_batch(obs, goals))
        rows.append({"variant": label, **d})
        print(
            f"{label:40s} waypoints max {d['waypoints_cm_max']:.3f} cm, mean {d['waypoints_cm_mean']:.3f} cm; "
            f"distance max {d['distance_m_max']:.4f} m",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"model": args.model, "frames": args.frames, "pairs": args.pairs, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
