import math

import pytest
import torch
import torch.nn.functional as F

from pignav_sdk import PigNavConfig, PigNavModel
from pignav_sdk.modeling import vit
from pignav_sdk.modeling.vit import Attention, Block, resize_pos_embed


def _inputs(config, batch=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    shape = (batch, 3, config.image_size, config.image_size)
    return torch.randn(shape, generator=g), torch.randn(shape, generator=g)


def _model(make_lively, config):
    torch.manual_seed(0)
    return make_lively(PigNavModel(config)).eval()


def test_every_head_shape(tiny_config):
    config = tiny_config()
    model = PigNavModel(config).eval()
    obs, goal = _inputs(config, batch=3)
    with torch.no_grad():
        out = model(obs, goal)
    assert set(out) == {"waypoints", "relative_pose", "distance", "global_path"}
    assert out["waypoints"].shape == (3, 10, 4)
    assert out["relative_pose"].shape == (3, 4)
    assert out["distance"].shape == (3,)
    assert out["global_path"].shape == (3, 10, 4)


@pytest.mark.parametrize("fusion", ["early", "late"])
def test_cos_sin_are_on_the_unit_circle(tiny_config, make_lively, fusion):
    config = tiny_config(fusion=fusion)
    out = _model(make_lively, config)(*_inputs(config))
    for name in ("waypoints", "relative_pose", "global_path"):
        norms = out[name][..., 2:].norm(dim=-1)
        torch.testing.assert_close(norms, torch.ones_like(norms))


def test_num_waypoints_and_waypoint_only_ablation(tiny_config):
    config = tiny_config(num_waypoints=5, heads=("waypoints",))
    model = PigNavModel(config)
    out = model(*_inputs(config, batch=2))
    assert set(out) == {"waypoints"} and out["waypoints"].shape == (2, 5, 4)
    off = ("heads.distance", "heads.relative_pose", "heads.global_path")
    assert not any(k.startswith(off) for k in model.state_dict())


def _attention_lengths(model, obs, goal):
    lengths = []
    hooks = [m.register_forward_pre_hook(lambda m, args: lengths.append(tuple(args[0].shape)))
             for m in model.modules() if isinstance(m, Attention)]  # fmt: skip
    with torch.no_grad():
        model(obs, goal)
    for h in hooks:
        h.remove()
    return lengths


def test_early_fusion_attends_over_both_images_at_once(tiny_config):
    config = tiny_config(fusion="early")  # 32 px / patch 8: N = 16 patches per image
    model = PigNavModel(config)
    shapes = _attention_lengths(model, *_inputs(config, batch=3))
    assert len(shapes) == config.depth
    assert all(s == (3, 1 + 2 * 16, config.width) for s in shapes)  # [CLS, obs patches, goal patches]


def test_late_fusion_encodes_each_image_alone(tiny_config):
    config = tiny_config(fusion="late")
    model = PigNavModel(config)
    shapes = _attention_lengths(model, *_inputs(config, batch=3))
    assert len(shapes) == config.depth  # one pass, obs and goal stacked along the batch
    assert all(s == (2 * 3, 1 + 16, config.width) for s in shapes)  # never more than one image per sequence
    assert model.heads["waypoints"].mlp[0].in_features == 3 * config.width  # [obs, goal, obs - goal]


def test_late_fusion_obs_feature_ignores_the_goal_early_does_not(tiny_config, make_lively):
    late = _model(make_lively, tiny_config(fusion="late"))
    early = _model(make_lively, tiny_config(fusion="early"))
    obs, goal = _inputs(late.config, batch=2)
    _, other_goal = _inputs(late.config, batch=2, seed=1)
    C = late.config.width
    with torch.no_grad():
        f1, f2 = late.forward_late(obs, goal), late.forward_late(obs, other_goal)
        torch.testing.assert_close(f1[:, :C], f2[:, :C], rtol=0, atol=1e-6)  # obs CLS: goal-independent
        assert (f1[:, C : 2 * C] - f2[:, C : 2 * C]).abs().max() > 0.1  # goal CLS changes
        # ... and equals the obs encoded entirely on its own
        alone = late.encode(late.embed_patches(obs, 0))
        torch.testing.assert_close(f1[:, :C], alone, rtol=0, atol=1e-6)
        e1, e2 = early.forward_early(obs, goal), early.forward_early(obs, other_goal)
        assert (e1 - e2).abs().max() > 0.1  # early fusion: the one CLS sees the goal


def test_image_type_embedding_distinguishes_obs_from_goal(tiny_config, make_lively):
    model = _model(make_lively, tiny_config())
    obs, goal = _inputs(model.config, batch=2)
    with torch.no_grad():
        a, b = model(obs, goal), model(goal, obs)
        zero_type = model.type_embed.clone()
        model.type_embed.zero_()
        same = model(obs, obs)
        model.type_embed.copy_(zero_type)
    assert (a["waypoints"] - b["waypoints"]).abs().max() > 0.1
    assert set(model.state_dict()) >= {"type_embed", "cls_token", "pos_embed"}
    assert model.type_embed.shape == (2, model.config.width)
    assert same["waypoints"].shape == (2, 10, 4)


def test_attention_uses_sdpa_and_matches_timm_qkv_layout(monkeypatch):
    torch.manual_seed(0)
    attn = Attention(width=16, num_heads=2)
    calls = []
    real = F.scaled_dot_product_attention

    def counting(*args, **kwargs):
        calls.append(args[0].shape)
        return real(*args, **kwargs)

    monkeypatch.setattr(vit.F, "scaled_dot_product_attention", counting)
    x = torch.randn(2, 5, 16)
    y = attn(x)
    assert calls == [(2, 2, 5, 8)]  # (B, heads, T, head_dim)
    # Reference: timm's layout, qkv weight rows = [q; k; v], each split into heads of 8 channels.
    qkv = x @ attn.qkv.weight.T + attn.qkv.bias
    q, k, v = (t.reshape(2, 5, 2, 8).transpose(1, 2) for t in qkv.split(16, dim=-1))
    ref = torch.softmax(q @ k.transpose(-1, -2) / math.sqrt(8), dim=-1) @ v
    ref = ref.transpose(1, 2).reshape(2, 5, 16) @ attn.proj.weight.T + attn.proj.bias
    torch.testing.assert_close(y, ref, rtol=1e-5, atol=1e-5)


def test_block_is_pre_norm_with_optional_layer_scale():
    torch.manual_seed(0)
    block = Block(16, 2, 4.0, layer_scale=1e-5)
    assert block.ls1.gamma.shape == (16,) and torch.all(block.ls1.gamma == 1e-5)
    x = torch.randn(2, 5, 16)
    torch.testing.assert_close(block(x), x, rtol=0, atol=1e-3)  # tiny LayerScale: almost the identity
    plain = Block(16, 2, 4.0, layer_scale=None)
    assert isinstance(plain.ls1, torch.nn.Identity) and "ls1.gamma" not in dict(plain.named_parameters())
    ref = x + plain.attn(plain.norm1(x))
    torch.testing.assert_close(plain(x), ref + plain.mlp(plain.norm2(ref)))


def test_resize_pos_embed():
    pe = torch.randn(1, 1 + 16, 8)
    assert resize_pos_embed(pe, 4) is pe  # same grid: unchanged
    out = resize_pos_embed(pe, 6)
    assert out.shape == (1, 1 + 36, 8)
    torch.testing.assert_close(out[:, :1], pe[:, :1])  # the CLS position is kept
    constant = torch.ones(1, 1 + 16, 8)
    torch.testing.assert_close(resize_pos_embed(constant, 7), torch.ones(1, 1 + 49, 8))
    with pytest.raises(ValueError, match="not a square grid"):
        resize_pos_embed(torch.randn(1, 1 + 15, 8), 4)


def test_base_preset_is_about_100m_parameters():
    with torch.device("meta"):  # shapes only: no memory, no init cost
        model = PigNavModel(PigNavConfig(size="base"))
    n = model.num_parameters()
    assert 86e6 < n < 110e6, n  # ViT-B/16 (86 M) + type embedding + four MLP heads
    assert model.flops_per_step() > 2 * 17e9  # > 2 x ViT-B/16's 17.5 GFLOPs: two images in one sequence


@pytest.mark.parametrize("layer_scale", [None, 0.5])
def test_block_first_only_is_the_first_row_of_the_full_block(layer_scale):
    torch.manual_seed(0)
    block = Block(16, 2, 2.0, layer_scale).eval()
    x = torch.randn(3, 9, 16)
    with torch.no_grad():
        full, first = block(x), block(x, first_only=True)
    assert first.shape == (3, 1, 16)
    torch.testing.assert_close(first, full[:, :1], rtol=1e-5, atol=1e-6)
    assert not torch.allclose(first, x[:, :1])  # the block did something


@pytest.mark.parametrize("cls_only", [False, True])
@pytest.mark.parametrize("fusion", ["early", "late"])
def test_flops_per_step_counts_what_the_encoder_computes(tiny_config, fusion, cls_only):
    """The analytic count equals torch's FLOP counter over a real encoder pass (with `cls_only_last_block`,
    the last block's attention, projection and MLP on the CLS token alone; heads excluded, as documented)."""
    from torch.nn.attention import SDPBackend, sdpa_kernel
    from torch.utils.flop_counter import FlopCounterMode

    model = PigNavModel(tiny_config(fusion=fusion)).eval()
    model.cls_only_last_block = cls_only
    S = model.config.image_size
    obs, goal = torch.randn(1, 3, S, S), torch.randn(1, 3, S, S)
    counter = FlopCounterMode(display=False)
    # the math backend spells attention as matmuls, which the counter counts (it skips the fused CPU kernel)
    with torch.no_grad(), sdpa_kernel(SDPBackend.MATH), counter:
        (model.forward_early if fusion == "early" else model.forward_late)(obs, goal)
    assert model.flops_per_step() == counter.get_total_flops()


def test_cls_only_last_block_is_the_same_function_and_off_by_default(tiny_config):
    model = PigNavModel(tiny_config(layer_scale=0.5)).eval()
    assert model.cls_only_last_block is False  # float32 numerics as before, bit for bit
    S = model.config.image_size
    obs, goal = torch.randn(3, 3, S, S), torch.randn(3, 3, S, S)
    with torch.no_grad():
        full = model(obs, goal)
        model.cls_only_last_block = True
        fast = model(obs, goal)
    for name in full:
        torch.testing.assert_close(fast[name], full[name], rtol=1e-5, atol=1e-6)


def test_encoder_state_keys_exclude_heads_and_type_embedding(tiny_config):
    keys = PigNavModel(tiny_config()).encoder_state_keys()
    assert "pos_embed" in keys and "blocks.1.mlp.fc2.weight" in keys and "norm.weight" in keys
    assert not any(k.startswith(("heads.", "type_embed")) for k in keys)


def test_model_refuses_unpreprocessed_tensors(tiny_config):
    from pignav_sdk import InvalidInputError

    model = PigNavModel(tiny_config())
    good = torch.zeros(2, 3, 32, 32)
    expected = r"goal: PigNavModel takes preprocessed \(B, 3, 32, 32\).*\(2, 3, 64, 64\)"
    with pytest.raises(InvalidInputError, match=expected):
        model(good, torch.zeros(2, 3, 64, 64))
    with pytest.raises(InvalidInputError, match=r"obs:.*\(32, 32, 3\)"):
        model(torch.zeros(32, 32, 3), good)
    with pytest.raises(InvalidInputError, match="batch sizes differ: 2 vs 1"):
        model(good, good[:1])
