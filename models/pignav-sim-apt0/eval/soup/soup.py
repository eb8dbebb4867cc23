"""Session 25: a weight average ("model soup", WiSE-FT) of two checkpoints fine-tuned from the same weights.

Round 2 (`eval/camera/r2v6_s24`) is version 6 fine-tuned 1500 more steps; alone it is a little worse, with the guard
better, and its distance head no longer calls far goals near. Averaging the two sets of weights (both descend from
the same run, so they lie in one basin) often keeps what each does best. Writes a checkpoint whose provenance
names both inputs, their sha256 and the mixing weight.

    python models/pignav-sim-apt0/eval/soup/soup.py A B --alpha 0.5 --out runs/soup50
    # weights = (1 - alpha) * A + alpha * B
"""

import argparse
import sys

from pignav_sdk.checkpoint import load_checkpoint, save_checkpoint


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a", help="first checkpoint (name or directory); its config and camera are kept")
    ap.add_argument("b", help="second checkpoint, the same architecture")
    ap.add_argument("--alpha", type=float, default=0.5, help="weight of B in [0, 1] (default 0.5)")
    ap.add_argument("--out", required=True, help="output directory")
    args = ap.parse_args(argv)
    if not 0.0 <= args.alpha <= 1.0:
        ap.error(f"--alpha must be in [0, 1], got {args.alpha}")
    a, b = load_checkpoint(args.a), load_checkpoint(args.b)
    if a.config.to_dict() != b.config.to_dict() or a.state_dict.keys() != b.state_dict.keys():
        print("error: the two checkpoints differ in architecture; a weight average needs the same one",
              file=sys.stderr)
        return 2
    mixed = {k: (1.0 - args.alpha) * a.state_dict[k].float() + args.alpha * b.state_dict[k].float()
             for k in a.state_dict}
    prov = {"soup": {"a": str(args.a), "a_sha256": a.sha256, "b": str(args.b), "b_sha256": b.sha256,
                     "alpha": args.alpha}}
    if "camera" in a.provenance:
        prov["camera"] = a.provenance["camera"]
    out = save_checkpoint(args.out, a.config, mixed, provenance=prov)
    print(f"wrote {out} ((1 - {args.alpha}) * A + {args.alpha} * B)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
