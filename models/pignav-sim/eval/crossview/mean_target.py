"""The loss of the best constant prediction on a finished run's validation samples (what `Trainer.validate` now logs
as ``val_loss_mean_target``), for runs trained before it did: session 28's and session 29's cross-view run share
data, seed and validation draws. Usage: python models/pignav-sim/eval/crossview/mean_target.py CKPT OUT_JSON [DATA ...]
(DATA: validate on these folders instead of the run's own, with its loss and seed)"""

import json
import sys

from pignav_sdk.train import TrainConfig, Trainer

ckpt, out = sys.argv[1], sys.argv[2]
cfg = json.load(open(f"{ckpt}/config.json"))["provenance"]["train_config"]
cfg.update(init=ckpt, out="/tmp/mean_target_unused")
if len(sys.argv) > 3:  # a run with --val-data: these replace its validation folders
    cfg["val_data" if cfg.get("val_data") else "data"] = sys.argv[3:]
trainer = Trainer(TrainConfig(**cfg), None, progress=False)
val = trainer.validate()
result = {"checkpoint": ckpt, **{k: round(v, 4) for k, v in val.items()}}
print(json.dumps(result, indent=1))
with open(out, "w") as f:
    json.dump(result, f, indent=1)
