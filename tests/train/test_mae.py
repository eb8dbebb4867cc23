"""Masked-image pre-training (`pignav pretrain`, pignav_sdk.train.mae)."""

import json

import cv2
import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from pignav_sdk import PigNavConfig
from pignav_sdk.cli import main as cli_main
from pignav_sdk.errors import ConfigError
from pignav_sdk.modeling.pignav import PigNavModel
from pignav_sdk.train import TrainConfig, train
from pignav_sdk.train.mae import (
    MaskedImageModel,
    PretrainConfig,
    Pretrainer,
    masked_patch_loss,
    patchify,
    pick_partners,
    pretrain,
    random_masks,
    unpatchify,
)

TINY = PigNavConfig(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)


def cfg(data, out, **kw):
    base = dict(data=[str(data)], out=str(out), steps=4, batch_size=6, lr=1e-3, warmup_steps=1, val_fraction=0.0,
                bf16="off", save_every=1000, val_every=1000, decoder_width=16, decoder_depth=1, decoder_heads=2)
    base.update(kw)
    return PretrainConfig(**base)


def test_patchify_orders_patches_as_the_patch_embedding_and_inverts():
    images = torch.randn(2, 3, 16, 16)
    patches = patchify(images, 8)
    assert patches.shape == (2, 4, 192)
    # patch 1 is row 0, column 1 of the grid; its vector is (y, x, channel) order
    assert torch.equal(patches[1, 1], images[1, :, 0:8, 8:16].permute(1, 2, 0).reshape(-1))
    assert torch.equal(patches[0, 2], images[0, :, 8:16, 0:8].permute(1, 2, 0).reshape(-1))
    assert torch.equal(unpatchify(patches, 8), images)


def test_random_masks_hide_exactly_the_ratio_and_follow_the_generator():
    a = random_masks(5, 16, 0.75, torch.Generator().manual_seed(1))
    b = random_masks(5, 16, 0.75, torch.Generator().manual_seed(1))
    assert a.dtype == torch.bool and torch.equal(a, b)
    assert (a.sum(1) == 12).all()
    assert not torch.equal(a[0], a[1]) or not torch.equal(a[1], a[2])  # a different draw per row
    assert (random_masks(3, 4, 0.999, torch.Generator()).sum(1) == 3).all()  # one patch always stays visible


def test_masked_patch_loss_on_known_inputs():
    image = torch.arange(2 * 3 * 4 * 4, dtype=torch.float32).reshape(2, 3, 4, 4) % 7
    patches = patchify(image, 2)
    target = (patches - patches.mean(-1, keepdim=True)) / (patches.var(-1, keepdim=True) + 1e-6).sqrt()
    mask = torch.tensor([[True, False, False, True], [False, False, True, False]])
    assert masked_patch_loss(target, image, mask, 2).item() == pytest.approx(0.0, abs=1e-10)
    pred = target.clone()
    pred[0, 0] += 1.0  # a hidden patch, error 1 in each of its 12 values
    pred[0, 1] += 5.0  # a visible patch: not in the loss
    assert masked_patch_loss(pred, image, mask, 2).item() == pytest.approx(1.0 / 3)  # (12 * 1 / 12) / 3 hidden


@pytest.mark.parametrize("cross_view", [False, True])
def test_hidden_pixels_never_reach_the_prediction(cross_view):
    torch.manual_seed(0)
    model = MaskedImageModel(PigNavModel(TINY), width=16, depth=1, heads=2).eval()
    target, other = torch.randn(3, 3, 32, 32), torch.randn(3, 3, 32, 32)
    mask = random_masks(3, 16, 0.75, torch.Generator().manual_seed(0))
    types = torch.tensor([0, 1, 0])
    ref = other if cross_view else None
    pred = model(target, mask, types, ref)
    assert pred.shape == (3, 16, 8 * 8 * 3)
    changed = unpatchify(torch.where(mask.unsqueeze(-1), torch.randn(3, 16, 192), patchify(target, 8)), 8)
    assert torch.allclose(model(changed, mask, types, ref), pred, atol=1e-6)  # only the hidden patches changed
    assert not torch.allclose(model(target + 1.0, mask, types, ref), pred, atol=1e-3)  # the visible ones do count
    if cross_view:
        assert not torch.allclose(model(target, mask, types, other.flip(0)), pred, atol=1e-3)  # so does the other view


def test_partners_are_other_frames_within_the_gap_of_the_same_trajectory():
    rng = np.random.default_rng(0)
    t = np.array([0, 1, 4, 0, 9] * 2000)
    lengths = np.array([2, 30, 5, 30, 10] * 2000)
    partner = pick_partners(t, lengths, 3, rng)
    assert (partner != t).all() and (np.abs(partner - t) <= 3).all()
    assert (partner >= 0).all() and (partner < lengths).all()
    assert set(partner[1::5]) == {0, 2, 3, 4}  # every frame in reach, uniformly often
    counts = np.bincount(partner[1::5])[[0, 2, 3, 4]]
    assert counts.min() > 0.8 * counts.max()
    assert set(partner[::5]) == {1} and set(partner[4::5]) == {6, 7, 8}  # the ends: only the frames there are


@pytest.mark.parametrize("pair_gap", [0, 3])
def test_resume_gives_identical_state(gnm_dataset, tmp_path, pair_gap):
    straight = pretrain(cfg(gnm_dataset, tmp_path / "a", pair_gap=pair_gap), TINY, progress=False)
    pretrain(cfg(gnm_dataset, tmp_path / "b", pair_gap=pair_gap, steps=2), TINY, progress=False)  # "killed" at 2
    assert json.loads((tmp_path / "b" / "last" / "trainer_state.json").read_text())["global_step"] == 2
    resumed = pretrain(cfg(gnm_dataset, tmp_path / "b", pair_gap=pair_gap), TINY, progress=False)
    for name in ("model.safetensors", "mae_decoder.safetensors"):
        a, b = load_file(straight / name), load_file(resumed / name)
        assert a.keys() == b.keys()
        for k in a:
            assert torch.equal(a[k], b[k]), (name, k)
    prov = json.loads((resumed / "config.json").read_text())["provenance"]
    assert prov["pretraining"] == ("cross-view" if pair_gap else "mae") and prov["global_step"] == 4
    assert prov["pretrain_config"]["mask_ratio"] == (0.9 if pair_gap else 0.75)


def test_pretraining_lowers_the_loss_and_writes_validation_and_pictures(gnm_dataset, tmp_path):
    tr = Pretrainer(cfg(gnm_dataset, tmp_path / "run", augment=False, val_fraction=0.5, pair_gap=2, val_samples=8),
                    TINY, progress=False)  # fmt: skip
    batch = tr.make_batch(tr.train_set, np.random.default_rng(0), 6, augment=False)
    before = tr.train_step(batch)["loss"]
    for _ in range(3):
        after = tr.train_step(batch)["loss"]
    assert after < before
    val = tr.validate()
    assert set(val) == {"val_loss", "val_loss_other_view"} and all(v > 0 for v in val.values())
    tr.cfg.val_samples = 7  # a last batch of one: no other sample to swap views with, and not counted for that key
    single = tr.validate()
    first_six = tr._val_batches()[0]
    with torch.no_grad():
        only = float(tr._loss(first_six, first_six.other.roll(1, dims=0))[0])
    assert single["val_loss_other_view"] == pytest.approx(only, rel=1e-6)
    picture = cv2.imread(str(tmp_path / "run" / "reconstructions.png"))
    # per row: other view, original, masked, rebuilt at 32 px, scaled x8; one row per validation sample (up to 6)
    assert picture.shape == (6 * 256, 4 * 256, 3)


def test_fine_tuning_starts_from_the_pretrained_encoder(gnm_dataset, tmp_path):
    pre = pretrain(cfg(gnm_dataset, tmp_path / "pre"), TINY, progress=False)
    encoder = load_file(pre / "model.safetensors")
    out = train(TrainConfig(data=[str(gnm_dataset)], out=str(tmp_path / "ft"), epochs=1, batch_size=4,
                            max_steps=1, lr=0.0, warmup_steps=1, val_fraction=0.0, bf16="off",
                            init=str(pre)), None, progress=False)  # fmt: skip
    tuned = load_file(out / "model.safetensors")
    for k in ("patch_embed.proj.weight", "blocks.1.mlp.fc2.weight", "type_embed", "pos_embed"):
        assert torch.allclose(tuned[k], encoder[k], atol=1e-6), k  # lr 0: the pretrained tensors, as they were
    assert json.loads((out / "config.json").read_text())["provenance"]["init"] == str(pre)


def test_a_run_resumes_only_with_the_command_that_made_it(gnm_dataset, tmp_path):
    pre = pretrain(cfg(gnm_dataset, tmp_path / "pre"), TINY, progress=False)
    tc = dict(data=[str(gnm_dataset)], epochs=1, batch_size=4, max_steps=1, val_fraction=0.0, bf16="off")
    ft = train(TrainConfig(out=str(tmp_path / "ft"), init=str(pre), **tc), None, progress=False)
    before = {(d.parent.name, p.name): p.read_bytes() for d in (pre, ft) for p in sorted(d.iterdir())}
    with pytest.raises(ConfigError, match="holds a `pignav pretrain` run.*pignav train --init"):
        train(TrainConfig(out=str(tmp_path / "pre"), **tc), None, progress=False)
    with pytest.raises(ConfigError, match="holds a `pignav train` run.*plus --resume"):
        pretrain(cfg(gnm_dataset, tmp_path / "ft"), TINY, progress=False)
    for d in (pre, ft):  # runs saved before the kind was recorded: told apart by the decoder file
        state = json.loads((d / "trainer_state.json").read_text())
        assert state.pop("run") == ("pretrain" if d == pre else "train")
        (d / "trainer_state.json").write_text(json.dumps(state))
    with pytest.raises(ConfigError, match="holds a `pignav pretrain` run"):
        train(TrainConfig(out=str(tmp_path / "pre"), **tc), None, progress=False)
    with pytest.raises(ConfigError, match="holds a `pignav train` run"):
        pretrain(cfg(gnm_dataset, tmp_path / "ft"), TINY, progress=False)
    # refused, and nothing overwritten
    after = {(d.parent.name, p.name): p.read_bytes() for d in (pre, ft) for p in sorted(d.iterdir())}
    assert {k for k in after if k[1] != "trainer_state.json" and after[k] != before[k]} == set()


def test_config_and_cli_errors(gnm_dataset, tmp_path, capsys):
    with pytest.raises(ConfigError, match="mask_ratio"):
        cfg(gnm_dataset, tmp_path, mask_ratio=1.0)
    with pytest.raises(ConfigError, match="pair_gap"):
        cfg(gnm_dataset, tmp_path, pair_gap=-1)
    with pytest.raises(ConfigError, match="multiple of decoder_heads"):
        cfg(gnm_dataset, tmp_path, decoder_width=18, decoder_heads=4)
    with pytest.raises(ConfigError, match="smaller --patch-size"):
        Pretrainer(cfg(gnm_dataset, tmp_path / "one"), TINY.replace(patch_size=32), progress=False)
    with pytest.raises(ConfigError, match="early-fusion"):
        Pretrainer(cfg(gnm_dataset, tmp_path / "late"), TINY.replace(fusion="late"), progress=False)
    args = ["pretrain", "--data", str(gnm_dataset), "--out", str(tmp_path / "c"), "--size", "custom", "--width", "32",
            "--depth", "1", "--num-heads", "2", "--image-size", "32", "--patch-size", "8", "--steps", "1",
            "--batch-size", "4", "--bf16", "off", "--decoder-width", "16", "--decoder-heads", "2"]
    assert cli_main(args) == 0
    assert "pignav train --init" in capsys.readouterr().out
    assert cli_main(args) == 2  # the folder holds a run: refuses to overwrite it
    assert "--resume" in capsys.readouterr().err
    assert cli_main([*args, "--resume", "--steps", "2"]) == 0
    assert cli_main([*args, "--resume", "--steps", "3", "--pair-gap", "2"]) == 2  # a resumed run keeps its options
    assert "pair_gap=0" in capsys.readouterr().err
    weights = tmp_path / "vit.pth"
    torch.save({}, weights)
    assert cli_main(["pretrain", "--data", str(gnm_dataset), "--out", str(tmp_path / "d"), "--init", str(weights)]) == 2
    assert "pignav train --init" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli_main(["pretrain", "--help"])
