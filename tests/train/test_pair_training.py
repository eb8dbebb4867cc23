"""Training with the pair goal embedding: a new model, a checkpoint given the stem, resume and pre-training rules."""

import numpy as np
import pytest
import torch

from pignav_sdk import ConfigError, PigNavConfig, Policy
from pignav_sdk.cli import main as train_main
from pignav_sdk.train import TrainConfig, Trainer

TINY = PigNavConfig(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)


def _kw(gnm_dataset, **changes):
    return dict(data=[str(gnm_dataset)], epochs=1, steps_per_epoch=2, batch_size=8, warmup_steps=1, val_fraction=0.0,
                bf16="off", save_every=1000, **changes)  # fmt: skip


def test_finetune_adds_the_stem_to_a_checkpoint(gnm_dataset, tmp_path):
    base = Policy.from_config(TINY, seed=3)
    base.save_pretrained(tmp_path / "base")
    kw = _kw(gnm_dataset, init=str(tmp_path / "base"), goal_embed="pair")
    tr = Trainer(TrainConfig(out=str(tmp_path / "run"), **kw), progress=False)
    assert tr.model.config.goal_embed == "pair" and tr.provenance["goal_embed_added"] == "pair"
    for k, v in base.model.state_dict().items():  # everything but the new stem comes from the checkpoint
        assert torch.equal(tr.model.state_dict()[k], v), k
    stem_before = tr.model.pair_embed.stem[0].weight.clone()
    out = tr.run()
    trained = Policy.from_pretrained(out)
    assert trained.config.goal_embed == "pair"
    assert not torch.equal(trained.model.pair_embed.stem[0].weight, stem_before)  # trained with the rest
    # a resumed run keeps its embedding; the checkpoint cannot lose it
    tr2 = Trainer(TrainConfig(out=str(tmp_path / "run"), **{**kw, "epochs": 2}), progress=False)
    assert tr2.resuming and tr2.model.config.goal_embed == "pair"
    with pytest.raises(ConfigError, match="a resumed run keeps it"):
        Trainer(TrainConfig(out=str(tmp_path / "run"), **{**kw, "goal_embed": "image"}), progress=False)
    with pytest.raises(ConfigError, match="cannot be taken away"):
        Trainer(TrainConfig(out=str(tmp_path / "run3"), **{**kw, "init": str(out), "goal_embed": "image"}),
                progress=False)  # fmt: skip
    # leaving it out keeps the checkpoint's, whichever it is
    tr4 = Trainer(TrainConfig(out=str(tmp_path / "run4"), **{**kw, "init": str(out), "goal_embed": None}),
                  progress=False)  # fmt: skip
    assert tr4.model.config.goal_embed == "pair" and "goal_embed_added" not in tr4.provenance


def test_bad_goal_embed_is_refused(gnm_dataset, tmp_path):
    with pytest.raises(ConfigError, match="goal_embed must be None or one of"):
        TrainConfig(out=str(tmp_path / "x"), **_kw(gnm_dataset, goal_embed="stacked"))
    odd = PigNavConfig(size="custom", width=32, depth=2, num_heads=2, image_size=36, patch_size=12, head_hidden=32)
    Policy.from_config(odd).save_pretrained(tmp_path / "odd")
    with pytest.raises(ConfigError, match="odd cannot be given the pair goal embedding.*patch size cannot change"):
        Trainer(TrainConfig(out=str(tmp_path / "y"), **_kw(gnm_dataset, init=str(tmp_path / "odd"), goal_embed="pair")),
                progress=False)  # fmt: skip


def test_cli_trains_a_new_pair_model(gnm_dataset, tmp_path, capsys):
    rc = train_main(["train", "--data", str(gnm_dataset), "--out", str(tmp_path / "run"), "--size", "custom",
                     "--width", "32", "--depth", "2", "--num-heads", "2", "--image-size", "32", "--patch-size", "8",
                     "--goal-embed", "pair", "--epochs", "1", "--steps-per-epoch", "2", "--batch-size", "8",
                     "--val-fraction", "0", "--bf16", "off"])  # fmt: skip
    assert rc == 0
    policy = Policy.from_pretrained(tmp_path / "run" / "last")
    assert policy.config.goal_embed == "pair"
    out = policy.step(np.zeros((32, 32, 3), np.uint8), np.full((32, 32, 3), 200, np.uint8))
    assert np.isfinite(out.waypoints).all()


def test_cli_gives_a_checkpoint_the_stem(gnm_dataset, tmp_path):
    import json

    Policy.from_config(TINY, seed=3).save_pretrained(tmp_path / "base")
    common = ["--data", str(gnm_dataset), "--epochs", "1", "--steps-per-epoch", "2", "--batch-size", "8",
              "--val-fraction", "0", "--bf16", "off"]  # fmt: skip
    assert train_main(["train", "--init", str(tmp_path / "base"), "--goal-embed", "pair",
                       "--out", str(tmp_path / "run"), *common]) == 0  # fmt: skip
    meta = json.loads((tmp_path / "run" / "last" / "config.json").read_text())
    assert meta["config"]["goal_embed"] == "pair" and meta["provenance"]["goal_embed_added"] == "pair"
    assert train_main(["train", "--init", str(tmp_path / "base"), "--out", str(tmp_path / "plain"), *common]) == 0
    assert "goal_embed" not in json.loads((tmp_path / "plain" / "last" / "config.json").read_text())["config"]


def test_pretraining_refuses_a_pair_model(gnm_dataset, tmp_path):
    from pignav_sdk.train.mae import PretrainConfig, Pretrainer

    cfg = PretrainConfig(data=[str(gnm_dataset)], out=str(tmp_path / "pre"), steps=1, batch_size=4)
    with pytest.raises(ConfigError, match="--goal-embed pair"):
        Pretrainer(cfg, TINY.replace(goal_embed="pair"), progress=False)
