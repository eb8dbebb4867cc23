"""Session 30: random-initialised checkpoints for the turn-in-place pretext that differ from `pignav train`'s own
random initialisation only in the position and image-type embeddings. The default draws both from N(0, 0.02^2) while
the patch tokens come out of the patch embedding at about unit scale: at the start a token carries almost no trace of
where in the image it is, or of which image (observation or goal) it came from, and a model must learn both before it
can compare the two views. Here the positional embedding starts as MAE's fixed 2-D sine-cosine table (values in
[-1, 1]; still trained), and with --type-scale S the two image-type embeddings start at N(0, S^2).

    python models/pignav-sim/eval/matching/make_init.py OUT_DIR [--type-scale 1.0]
"""

import argparse

import numpy as np
import torch

from pignav_sdk import PigNavConfig, Policy


def sincos_2d(width: int, grid: int) -> np.ndarray:
    """(grid * grid, width) MAE-style table: half the channels encode the row, half the column."""
    def axis(dim: int, pos: np.ndarray) -> np.ndarray:
        omega = 1.0 / 10000 ** (np.arange(dim // 2) / (dim / 2))
        out = np.outer(pos, omega)
        return np.concatenate([np.sin(out), np.cos(out)], axis=1)
    rows, cols = np.meshgrid(np.arange(grid, dtype=float), np.arange(grid, dtype=float), indexing="ij")
    return np.concatenate([axis(width // 2, rows.ravel()), axis(width // 2, cols.ravel())], axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--type-scale", type=float, default=0.0, help="std of the image-type embeddings (0: default)")
    ap.add_argument("--seed", type=int, default=305)
    args = ap.parse_args()
    config = PigNavConfig(size="tiny", image_size=64, patch_size=8, depth=4)
    policy = Policy.from_config(config, seed=args.seed)
    m = policy.model
    grid = config.image_size // config.patch_size
    with torch.no_grad():
        m.pos_embed[0, 1:] = torch.from_numpy(sincos_2d(config.width, grid)).float()
        m.pos_embed[0, :1] = 0
        if args.type_scale:
            g = torch.Generator().manual_seed(args.seed)
            m.type_embed.copy_(torch.randn(m.type_embed.shape, generator=g) * args.type_scale)
    policy.save_pretrained(args.out)
    print(f"wrote {args.out}: pos_embed sin-cos (std {float(m.pos_embed[0, 1:].std()):.2f}), type_embed std "
          f"{float(m.type_embed.std()):.2f}")


if __name__ == "__main__":
    main()
