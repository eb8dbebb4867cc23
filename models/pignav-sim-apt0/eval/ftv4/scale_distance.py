"""A diagnostic, not a model to ship: a copy of a checkpoint whose distance head's output is multiplied by SCALE
(its last linear layer's weight and bias scaled: the head is linear after it, so every predicted distance is
exactly SCALE times the original; waypoints, pose and path unchanged). Asks whether a model's map fails for its
distance calibration alone: the map's thresholds are absolute predicted metres (docs/training.md, "Session 41").

    python models/pignav-sim-apt0/eval/ftv4/scale_distance.py runs/ftv4op5n/last 0.5 runs/ftv4op5n_d05
"""

import argparse

from pignav_sdk.checkpoint import load_checkpoint, save_checkpoint


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", help="checkpoint directory or bundled name")
    p.add_argument("scale", type=float, help="factor for every predicted distance (> 0)")
    p.add_argument("out", help="output checkpoint directory")
    a = p.parse_args()
    if not a.scale > 0:
        p.error(f"scale must be > 0, got {a.scale}")
    ckpt = load_checkpoint(a.checkpoint)
    layers = sorted({k.rsplit(".", 1)[0] for k in ckpt.state_dict if k.startswith("heads.distance.")})
    if not layers:
        p.error(f"{a.checkpoint} has no distance head")
    last = max(layers, key=lambda name: int(name.rsplit(".", 1)[1]))  # heads.distance.mlp.<i>, the output layer
    sd = dict(ckpt.state_dict)
    for part in ("weight", "bias"):
        sd[f"{last}.{part}"] = sd[f"{last}.{part}"] * a.scale
    prov = {**ckpt.provenance, "distance_scaled": {"from": str(a.checkpoint), "from_sha256": ckpt.sha256,
                                                   "scale": a.scale, "layer": last}}  # fmt: skip
    save_checkpoint(a.out, ckpt.config, sd, provenance=prov)
    print(f"wrote {a.out}: {last} x {a.scale}")


if __name__ == "__main__":
    main()
