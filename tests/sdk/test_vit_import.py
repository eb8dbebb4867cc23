"""Importing MAE / timm / DINOv2 encoders from state dicts with those projects' real key names and layouts."""

import pytest
import torch
from safetensors.torch import save_file

from pignav_sdk import ConfigError, PigNavModel, Policy, StateDictMismatchError, load_vit_weights
from pignav_sdk.modeling.vit import resize_pos_embed
from pignav_sdk.vit_import import detect_format, map_vit_state_dict

BLOCK_SHAPES = {  # timm / MAE / DINOv2 Block (qkv_bias=True), width C, mlp_ratio 4
    "norm1.weight": lambda C: (C,), "norm1.bias": lambda C: (C,),
    "attn.qkv.weight": lambda C: (3 * C, C), "attn.qkv.bias": lambda C: (3 * C,),
    "attn.proj.weight": lambda C: (C, C), "attn.proj.bias": lambda C: (C,),
    "norm2.weight": lambda C: (C,), "norm2.bias": lambda C: (C,),
    "mlp.fc1.weight": lambda C: (4 * C, C), "mlp.fc1.bias": lambda C: (4 * C,),
    "mlp.fc2.weight": lambda C: (C, 4 * C), "mlp.fc2.bias": lambda C: (C,),
}  # fmt: skip


def _rand(gen, shape):
    return torch.randn(shape, generator=gen)


def vit_encoder(C=32, depth=2, patch=8, grid=4, layer_scale=False, seed=0, block_prefix=None):
    """The encoder part shared by the three projects: cls_token, pos_embed, patch_embed, blocks, norm."""
    gen = torch.Generator().manual_seed(seed)
    sd = {
        "cls_token": _rand(gen, (1, 1, C)),
        "pos_embed": _rand(gen, (1, 1 + grid * grid, C)),
        "patch_embed.proj.weight": _rand(gen, (C, 3, patch, patch)),
        "patch_embed.proj.bias": _rand(gen, (C,)),
    }
    for i in range(depth):
        prefix = block_prefix(i) if block_prefix else f"blocks.{i}."
        for name, shape in BLOCK_SHAPES.items():
            sd[prefix + name] = _rand(gen, shape(C))
        if layer_scale:
            sd[prefix + "ls1.gamma"] = _rand(gen, (C,))
            sd[prefix + "ls2.gamma"] = _rand(gen, (C,))
    sd["norm.weight"] = _rand(gen, (C,))
    sd["norm.bias"] = _rand(gen, (C,))
    return sd


def mae_checkpoint(C=32, depth=2, patch=8, grid=14, dec=16):
    """`mae_pretrain_vit_base.pth` layout: {"model": encoder + mask_token + decoder_*}."""
    gen = torch.Generator().manual_seed(1)
    sd = vit_encoder(C, depth, patch, grid)
    sd["mask_token"] = _rand(gen, (1, 1, dec))
    sd["decoder_embed.weight"] = _rand(gen, (dec, C))
    sd["decoder_embed.bias"] = _rand(gen, (dec,))
    sd["decoder_pos_embed"] = _rand(gen, (1, 1 + grid * grid, dec))
    for j in range(2):
        for name, shape in BLOCK_SHAPES.items():
            sd[f"decoder_blocks.{j}.{name}"] = _rand(gen, shape(dec))
    sd["decoder_norm.weight"] = _rand(gen, (dec,))
    sd["decoder_norm.bias"] = _rand(gen, (dec,))
    sd["decoder_pred.weight"] = _rand(gen, (patch * patch * 3, dec))
    sd["decoder_pred.bias"] = _rand(gen, (patch * patch * 3,))
    return {"model": sd}


def timm_state_dict(C=32, depth=2, patch=8, grid=4, fc_norm=False):
    """`vit_base_patch16_224` layout: encoder + classifier `head.*` (global pool: fc_norm, no norm)."""
    gen = torch.Generator().manual_seed(2)
    sd = vit_encoder(C, depth, patch, grid)
    sd["head.weight"] = _rand(gen, (1000, C))
    sd["head.bias"] = _rand(gen, (1000,))
    if fc_norm:
        sd["fc_norm.weight"] = sd.pop("norm.weight")
        sd["fc_norm.bias"] = sd.pop("norm.bias")
    return sd


def dinov2_state_dict(C=32, depth=2, registers=0, chunks=0):
    """`dinov2_vitb14(_reg)` layout: patch 14, pos_embed for a 37 x 37 grid (518 px), LayerScale,
    mask_token (1, C), register_tokens for the _reg variants, optionally BlockChunk keys
    blocks.<chunk>.<i>."""
    gen = torch.Generator().manual_seed(3)
    per_chunk = depth // chunks if chunks else None
    prefix = (lambda i: f"blocks.{i // per_chunk}.{i}.") if chunks else None
    sd = vit_encoder(C, depth, patch=14, grid=37, layer_scale=True, block_prefix=prefix)
    sd["mask_token"] = _rand(gen, (1, C))
    if registers:
        sd["register_tokens"] = _rand(gen, (1, registers, C))
    return sd


def _model(tiny_config, **changes):
    torch.manual_seed(0)
    return PigNavModel(tiny_config(**changes))


def assert_encoder_imported(model, before, source, rename=lambda k: k, resized=False):
    """Every encoder tensor equals its source tensor; type embedding and heads are untouched."""
    after = model.state_dict()
    for key in model.encoder_state_keys():
        src = source[rename(key)]
        if key == "pos_embed" and resized:
            assert src.shape != after[key].shape
            src = resize_pos_embed(src, model.config.grid_size)
        torch.testing.assert_close(after[key], src, rtol=0, atol=0, msg=key)
    for key in after:
        if key not in model.encoder_state_keys():
            assert torch.equal(after[key], before[key]), key


def test_mae_pth_file(tmp_path, tiny_config):
    ckpt = mae_checkpoint(grid=14)  # MAE ViT-B/16 at 224 px has a 14 x 14 grid; the model has 4 x 4
    torch.save(ckpt, tmp_path / "mae_pretrain_vit_base.pth")
    model = _model(tiny_config)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    report = load_vit_weights(model, tmp_path / "mae_pretrain_vit_base.pth")
    assert report.format == "mae"
    assert_encoder_imported(model, before, ckpt["model"], resized=True)
    assert report.resized == ["pos_embed"]
    decoder = {k for k in ckpt["model"] if k.startswith("decoder") or k == "mask_token"}
    assert set(report.dropped) == decoder
    assert {"decoder_pos_embed", "decoder_pred.weight", "decoder_blocks.1.mlp.fc2.bias"} <= decoder
    assert report.loaded == sorted(model.encoder_state_keys())
    own = {k for k in model.state_dict() if k.startswith(("heads.", "type_embed"))}
    assert set(report.not_from_vit) == own


def test_timm_state_dict_and_safetensors_file(tmp_path, tiny_config):
    sd = timm_state_dict(grid=4)  # same grid: pos_embed copied as is
    model = _model(tiny_config)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    report = load_vit_weights(model, sd)
    assert report.format == "timm" and report.resized == []
    assert sorted(report.dropped) == ["head.bias", "head.weight"]
    assert_encoder_imported(model, before, sd)
    save_file(timm_state_dict(grid=7), tmp_path / "model.safetensors")  # timm's hub files are safetensors
    model = _model(tiny_config)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    report = load_vit_weights(model, tmp_path / "model.safetensors")
    assert report.resized == ["pos_embed"]
    assert_encoder_imported(model, before, timm_state_dict(grid=7), resized=True)


def test_timm_wrapped_and_prefixed_keys(tiny_config):
    sd = {"state_dict": {f"module.{k}": v for k, v in timm_state_dict().items()}}  # DDP-saved training ckpt
    model = _model(tiny_config)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    load_vit_weights(model, sd)
    assert_encoder_imported(model, before, timm_state_dict())


def test_timm_global_pool_variant_is_refused_with_a_hint(tiny_config):
    with pytest.raises(StateDictMismatchError, match="global-average-pooling ViT") as info:
        load_vit_weights(_model(tiny_config), timm_state_dict(fc_norm=True))
    assert info.value.missing == ["norm.weight", "norm.bias"]


@pytest.mark.parametrize(("registers", "chunks"), [(0, 0), (4, 0), (0, 2)])
def test_dinov2(tmp_path, tiny_config, registers, chunks):
    depth = 4
    sd = dinov2_state_dict(depth=depth, registers=registers, chunks=chunks)
    torch.save(sd, tmp_path / "dinov2_vits14.pth")
    model = _model(tiny_config, patch_size=14, image_size=56, depth=depth, layer_scale=1e-5)  # 4 x 4 grid
    before = {k: v.clone() for k, v in model.state_dict().items()}
    report = load_vit_weights(model, tmp_path / "dinov2_vits14.pth")
    assert report.format == "dinov2" and report.resized == ["pos_embed"]
    assert sd["pos_embed"].shape == (1, 1 + 37 * 37, 32)
    expected_drop = {"mask_token"} | ({"register_tokens"} if registers else set())
    assert set(report.dropped) == expected_drop

    def rename(key):  # model key -> DINOv2 key
        if chunks and key.startswith("blocks."):
            i = int(key.split(".")[1])
            return f"blocks.{i // (depth // chunks)}.{key.removeprefix('blocks.')}"
        return key

    if chunks:
        assert "blocks.1.3.ls2.gamma" in sd and "blocks.3.ls2.gamma" not in sd
    assert_encoder_imported(model, before, sd, rename=rename, resized=True)
    assert torch.equal(model.blocks[3].ls1.gamma, sd[rename("blocks.3.ls1.gamma")])
    out = Policy(model).step(torch.rand(3, 56, 56), torch.rand(3, 70, 56))  # imported model runs
    assert out.waypoints.shape == (10, 3)


def test_detect_format():
    assert detect_format(mae_checkpoint()["model"]) == "mae"
    assert detect_format(timm_state_dict()) == "timm"
    assert detect_format(dinov2_state_dict()) == "dinov2"


@pytest.mark.parametrize(
    ("weights", "changes", "hint", "kind"),
    [
        (lambda: timm_state_dict(C=48), {}, "width differs: the weights are 48 wide", "mismatched"),
        (lambda: mae_checkpoint(), {"layer_scale": 1e-5}, "set PigNavConfig(layer_scale=1e-5)", "missing"),
        (lambda: dinov2_state_dict(), {"patch_size": 14, "image_size": 56}, "layer_scale=1e-5", "unexpected"),
        (lambda: dinov2_state_dict(), {"layer_scale": 1e-5}, "patch size differs: the weights use patch 14",
         "mismatched"),
        (lambda: timm_state_dict(depth=4), {}, "depth differs: the weights have 4 blocks, the model 2",
         "unexpected"),
    ],
    ids=["wrong width", "missing LayerScale", "unexpected LayerScale", "wrong patch size", "wrong depth"],
)  # fmt: skip
def test_mismatch_raises_with_a_hint(tiny_config, weights, changes, hint, kind):
    model = _model(tiny_config, **changes)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    with pytest.raises(StateDictMismatchError) as info:
        load_vit_weights(model, weights())
    assert hint in str(info.value)
    assert getattr(info.value, kind), info.value
    after = model.state_dict()
    assert all(torch.equal(after[k], before[k]) for k in after)  # nothing half-loaded


def test_explicit_format_and_bad_format(tiny_config):
    report = load_vit_weights(_model(tiny_config), timm_state_dict(), format="timm")
    assert report.format == "timm"
    with pytest.raises(ConfigError, match="format must be one of"):
        load_vit_weights(_model(tiny_config), timm_state_dict(), format="clip")


def test_map_vit_state_dict_returns_only_encoder_tensors(tiny_config):
    model = _model(tiny_config)
    encoder, report = map_vit_state_dict(mae_checkpoint(), model)
    assert sorted(encoder) == sorted(model.encoder_state_keys())
    assert encoder["pos_embed"].shape == model.pos_embed.shape


def test_missing_file(tmp_path, tiny_config):
    with pytest.raises(FileNotFoundError, match="no ViT weights file"):
        load_vit_weights(_model(tiny_config), tmp_path / "nope.pth")


def test_dinov2_training_checkpoint_teacher_backbone(tiny_config):
    # DINOv2's own training checkpoints: {"teacher": {"backbone.<key>": ..., "dino_head.*", "ibot_head.*"}}
    sd = dinov2_state_dict()
    teacher = {f"backbone.{k}": v for k, v in sd.items()}
    teacher["dino_head.mlp.0.weight"] = torch.zeros(64, 32)
    teacher["ibot_head.last_layer.weight_g"] = torch.zeros(1, 64)
    model = _model(tiny_config, patch_size=14, image_size=56, layer_scale=1e-5)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    report = load_vit_weights(model, {"teacher": teacher, "iteration": 0})
    assert {"dino_head.mlp.0.weight", "ibot_head.last_layer.weight_g"} <= set(report.dropped)
    assert_encoder_imported(model, before, sd, resized=True)
