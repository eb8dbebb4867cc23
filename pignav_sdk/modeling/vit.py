"""A plain pre-norm Vision Transformer: patch embedding, attention, MLP, blocks.

Parameter names follow timm's ``VisionTransformer`` (``patch_embed.proj``, ``blocks.i.attn.qkv``,
``blocks.i.ls1.gamma``, ...), so MAE / timm / DINOv2 weights map onto it almost one to one.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


class PatchEmbed(nn.Module):
    """(B, c, H, W) image (c = 3: RGB) -> (B, H/p * W/p, C) patch tokens, row-major over the patch grid."""

    def __init__(self, patch_size: int, width: int, in_channels: int = 3) -> None:
        super().__init__()
        self.proj = nn.Conv2d(in_channels, width, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)  # (B, N, C)


class StemNorm(nn.BatchNorm2d):
    """BatchNorm2d that normalises with the batch's statistics (and updates its running ones) only while training
    *with gradients on*: inference (`torch.no_grad`, `torch.inference_mode`) always uses the running statistics and
    writes nothing, so a `Policy` stepping a model that is in ``train()`` mode gets the same answers as in
    ``eval()`` and only reads the model."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and not torch.is_grad_enabled():
            return F.batch_norm(x, self.running_mean, self.running_var, self.weight, self.bias, False, 0.0, self.eps)
        return super().forward(x)


class ConvStem(nn.Module):
    """(B, c, H, W) -> (B, H/p * W/p, C) tokens through log2(p) 3x3 stride-2 conv-BatchNorm-ReLU layers (channels
    doubling up to C) and a 1x1 projection to C: a patch embedding that sees across patch borders and computes
    non-linear functions of its input channels (Xiao et al. 2021, "Early convolutions help transformers see
    better"). p must be a power of two."""

    def __init__(self, patch_size: int, width: int, in_channels: int = 3) -> None:
        super().__init__()
        n = patch_size.bit_length() - 1
        if patch_size < 2 or 1 << n != patch_size:
            raise ValueError(f"ConvStem needs a power-of-two patch size, got {patch_size}")
        layers, c_in = [], in_channels
        for i in range(n):
            c = max(8, width >> (n - 1 - i))
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1, bias=False), StemNorm(c), nn.ReLU()]
            c_in = c
        self.stem = nn.Sequential(*layers)
        self.proj = nn.Conv2d(c_in, width, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.stem(x)).flatten(2).transpose(1, 2)  # (B, N, C)

    def flops(self, image_size: int) -> int:
        """Multiply-adds x 2 of one image."""
        total, side = 0, image_size
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                side = side // m.stride[0] if m.stride[0] > 1 else side
                total += side * side * m.out_channels * m.in_channels * m.kernel_size[0] * m.kernel_size[1]
        return 2 * total


class Attention(nn.Module):
    """Multi-head self-attention through `F.scaled_dot_product_attention`."""

    def __init__(self, width: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.sdpa_dtype: torch.dtype | None = None  # inference copies may attend in bfloat16 (precision.py)

    def forward(self, x: torch.Tensor, *, first_only: bool = False) -> torch.Tensor:
        """(B, T, C) -> (B, T, C); with `first_only`, (B, 1, C): the first token's output alone (it still
        attends to every token), what the encoder's last block needs when only the CLS token is read."""
        B, T, C = x.shape
        qkv = self.qkv(x).reshape(B, T, 3, self.num_heads, C // self.num_heads)
        if self.sdpa_dtype is not None:
            qkv = qkv.to(self.sdpa_dtype)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)  # each (B, h, T, d)
        if first_only:
            q = q[:, :, :1]
        y = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(B, q.shape[2], C)
        if self.sdpa_dtype is not None:
            y = y.to(x.dtype)
        return self.proj(y)


class Mlp(nn.Module):
    def __init__(self, width: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(width, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class LayerScale(nn.Module):
    """Per-channel residual scaling (DINOv2 / CaiT)."""

    def __init__(self, width: int, init_value: float) -> None:
        super().__init__()
        self.gamma = nn.Parameter(torch.full((width,), float(init_value)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gamma


class Block(nn.Module):
    """Pre-norm transformer block: x + attn(norm(x)), then x + mlp(norm(x)).

    ``forward(x, first_only=True)`` returns the first token's output alone, (B, 1, C), exactly as the full
    call would compute it: the encoder's last block, whose other outputs nobody reads, skips their attention
    rows, projection and MLP (about 7% of a ViT-B step)."""

    def __init__(self, width: int, num_heads: int, mlp_ratio: float, layer_scale: float | None) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(width, eps=1e-6)
        self.attn = Attention(width, num_heads)
        self.ls1 = LayerScale(width, layer_scale) if layer_scale else nn.Identity()
        self.norm2 = nn.LayerNorm(width, eps=1e-6)
        self.mlp = Mlp(width, int(width * mlp_ratio))
        self.ls2 = LayerScale(width, layer_scale) if layer_scale else nn.Identity()

    def forward(self, x: torch.Tensor, *, first_only: bool = False) -> torch.Tensor:
        y = self.ls1(self.attn(self.norm1(x), first_only=first_only))
        x = (x[:, :1] if first_only else x) + y
        return x + self.ls2(self.mlp(self.norm2(x)))


def resize_pos_embed(pos_embed: torch.Tensor, new_grid: int, num_prefix: int = 1) -> torch.Tensor:
    """Bicubically resample a (1, prefix + g*g, C) positional embedding to a new_grid x new_grid grid.

    The `num_prefix` leading positions (the CLS token's) are kept as they are.
    """
    prefix, grid = pos_embed[:, :num_prefix], pos_embed[:, num_prefix:]
    old_grid = math.isqrt(grid.shape[1])
    if old_grid * old_grid != grid.shape[1]:
        raise ValueError(f"positional embedding has {grid.shape[1]} patch positions, not a square grid")
    if old_grid == new_grid:
        return pos_embed
    C = grid.shape[-1]
    grid = grid.reshape(1, old_grid, old_grid, C).permute(0, 3, 1, 2).float()
    grid = F.interpolate(grid, size=(new_grid, new_grid), mode="bicubic", align_corners=False)
    grid = grid.permute(0, 2, 3, 1).reshape(1, new_grid * new_grid, C).to(pos_embed.dtype)
    return torch.cat([prefix, grid], dim=1)
