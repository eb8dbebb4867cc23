"""Reduced-precision inference: dtype='int8' (oneDNN int8 linears, or torch.ao dynamic quantization) and the
bfloat16 weight copy."""

import numpy as np
import pytest
import torch

from pignav_sdk import ConfigError, Policy
from pignav_sdk.bench import deviation

#: Bounds on the tiny *random* ("lively") model of conftest.py, whose waypoints are ~16 cm from the robot on
#: average (spacing 0.25 m); measured: int8 1.2 cm, bfloat16 0.34 cm at most. They catch a broken path; they
#: say nothing about a trained model (docs/benchmarks.md measures those).
INT8_WAYPOINT_CM = 3.0
BF16_WAYPOINT_CM = 1.0


def _skip_without_onednn():
    from pignav_sdk.precision import _onednn_int8_works

    if not _onednn_int8_works():
        pytest.skip("oneDNN's quantized linear is missing from this torch build or inexact on this CPU (no VNNI)")


def _frames(random_image, n, seed):
    return [random_image(seed + i) for i in range(n)]


@pytest.fixture
def pair_batches(random_image):
    return _frames(random_image, 6, 10), _frames(random_image, 6, 20)


def _twin(lively_policy, dtype):
    ref = lively_policy()
    other = Policy(ref.model, dtype=dtype)
    return ref, other


@pytest.mark.parametrize("dtype", ["int8", torch.qint8])
def test_int8_is_accepted(tiny_config, dtype):
    policy = Policy.from_config(tiny_config(), dtype=dtype)
    assert policy.dtype == torch.qint8
    assert "qint8" in repr(policy)


def test_int8_refused_off_cpu(tiny_config):
    with pytest.raises(ConfigError, match="int8.*CPU only"):
        Policy.from_config(tiny_config(), dtype="int8", device="meta")


def test_int8_close_to_float32_and_really_quantized(lively_policy, pair_batches):
    ref, q = _twin(lively_policy, "int8")
    obs, goals = pair_batches
    a, b = ref.step_batch(obs, goals), q.step_batch(obs, goals)
    for field in ("waypoints", "relative_pose", "global_path"):
        assert getattr(b, field).dtype == np.float32
    d = deviation(a, b)
    assert d["waypoints_m_mean_abs"] > 0.05  # the model's outputs are not near zero
    assert 0 < d["waypoints_cm_max"] <= INT8_WAYPOINT_CM
    assert d["distance_m_max"] <= 0.05
    _assert_encoder_quantized(q._inference_model())
    assert all(type(m) is torch.nn.Linear for m in q.model.modules() if "Linear" in type(m).__name__)


def _assert_encoder_quantized(copy):
    from pignav_sdk.precision import Int8Linear

    encoder = [m for name, m in copy.named_modules() if name.startswith("blocks.") and "Linear" in type(m).__name__]
    assert encoder, "no Linear layers found in the encoder"
    for m in encoder:
        assert isinstance(m, Int8Linear) or "quantized" in type(m).__module__, type(m)
        if isinstance(m, Int8Linear):
            assert m.packed.dtype == torch.int8
    heads = [m for name, m in copy.named_modules() if name.startswith("heads.") and isinstance(m, torch.nn.Linear)]
    assert heads and all(m.weight.dtype == torch.float32 for m in heads)  # heads stay float32


@pytest.mark.parametrize("gelu", [False, True])
def test_int8_linear_close_to_the_float32_layer(gelu):
    from pignav_sdk.precision import Int8Linear

    _skip_without_onednn()
    torch.manual_seed(0)
    linear = torch.nn.Linear(96, 40)
    x = torch.randn(3, 7, 96)
    with torch.inference_mode():
        expected = linear(x)
        expected = torch.nn.functional.gelu(expected) if gelu else expected
        got = Int8Linear(linear, gelu=gelu)(x)
        got16 = Int8Linear(linear, gelu=gelu, out_dtype=torch.bfloat16)(x)
    assert got.shape == expected.shape and got.dtype == torch.float32 and got16.dtype == torch.bfloat16
    rel = float((got - expected).abs().max() / expected.abs().max())
    assert 0 < rel < 0.02  # 8-bit: about 1 % of the output's range; exact would mean nothing was quantized
    torch.testing.assert_close(got16.float(), got, rtol=0.01, atol=0.01)


@pytest.mark.parametrize("gelu", [False, True])
def test_int8_linear_quantizes_each_sample_of_a_batch_on_its_own(gelu):
    from pignav_sdk.precision import Int8Linear

    _skip_without_onednn()
    torch.manual_seed(1)
    linear = torch.nn.Linear(64, 48)
    layer = Int8Linear(linear, gelu=gelu)
    x = torch.randn(4, 9, 64) * torch.tensor([1.0, 20.0, 0.05, 3.0])[:, None, None]  # very different ranges
    other = torch.randn(4, 9, 48)
    with torch.inference_mode():
        batch, added = layer(x), layer.add_to(x, other)
        alone = torch.cat([layer(x[i : i + 1]) for i in range(4)])  # per tensor = per sample, fused epilogue
        wider = x.clone()
        wider[1] *= 50  # one sample's range changes: the others' results must not
        assert torch.equal(layer(wider)[[0, 2, 3]], batch[[0, 2, 3]])
        expected = torch.nn.functional.gelu(linear(x)) if gelu else linear(x)
    torch.testing.assert_close(batch, alone, rtol=1e-5, atol=1e-5 * float(expected.abs().max()))
    for i in range(4):  # each sample within 2 % of its own range (a batch-wide scale would blur the small ones)
        assert float((batch[i] - expected[i]).abs().max()) < 0.02 * float(expected[i].abs().max())
    if not gelu:
        torch.testing.assert_close(added, other + batch, rtol=1e-6, atol=1e-5)


def test_int8_step_batch_pairs_do_not_depend_on_each_other(lively_policy, pair_batches):
    _skip_without_onednn()
    q = Policy(lively_policy().model, dtype="int8")
    obs, goals = pair_batches
    full = q.step_batch(obs, goals)
    part = q.step_batch(obs[:3], goals[:3])  # the same pairs without the other three
    # Scales shared across the batch would move these by about 1e-2 of their range (int8 steps); what remains is
    # float rounding: oneDNN blocks its bf16 / float kernels by batch size on some CPUs (AVX512-VNNI without AMX:
    # ~1e-7), exactly equal on others.
    np.testing.assert_allclose(part.waypoints, full.waypoints[:3], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(part.distance, full.distance[:3], rtol=1e-5, atol=1e-6)


def test_int8_fallback_without_onednn(lively_policy, pair_batches, monkeypatch):
    """Where oneDNN's quantized linear is missing, int8 falls back to torch.ao's dynamic quantization; the
    oneDNN path (full 8-bit range for the activations) is the closer of the two to float32 on average (the
    largest of 60 waypoint errors is a tail figure that either path can win on a random model)."""
    import pignav_sdk.precision as precision

    ref = lively_policy()
    obs, goals = pair_batches
    a = ref.step_batch(obs, goals)
    onednn = Policy(ref.model, dtype="int8")
    onednn_dev = deviation(a, onednn.step_batch(obs, goals))
    has_onednn = any(isinstance(m, precision.Int8Linear) for m in onednn._inference_model().modules())
    monkeypatch.setattr(precision, "_onednn_int8_works", lambda: False)
    fallback = Policy(ref.model, dtype="int8")
    modules = {type(m).__module__ for m in fallback._inference_model().modules()}
    assert any("quantized" in name for name in modules)
    d = deviation(a, fallback.step_batch(obs, goals))
    assert 0 < d["waypoints_cm_max"] <= INT8_WAYPOINT_CM
    if has_onednn:
        assert onednn_dev["waypoints_cm_mean"] < d["waypoints_cm_mean"]


def test_bfloat16_copy_matches_autocast_on_the_float32_model(lively_policy, random_image):
    from pignav_sdk.precision import bfloat16_copy

    ref, p16 = _twin(lively_policy, "bfloat16")
    obs, goal = ref.preprocess(random_image(1))[0], ref.preprocess(random_image(2))[0]
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        expected = ref.model(obs, goal)  # what bfloat16 inference did before the weights were cast once
        unpacked = bfloat16_copy(ref.model, pack=False)(obs, goal)
        packed = bfloat16_copy(ref.model)(obs, goal)  # the Policy's copy also keeps heads and embedding float32
    for name, value in expected.items():
        torch.testing.assert_close(unpacked[name], value, rtol=0, atol=0)  # casting once changes nothing
        torch.testing.assert_close(packed[name], value, rtol=0.02, atol=0.02)  # GELU folded, embedding a matmul
    assert all(p.dtype == torch.float32 for p in p16.model.parameters())  # the policy's model stays float32
    from pignav_sdk.precision import Float32PatchEmbed, FusedHeads, InFloat32

    fast = p16._inference_model()
    assert isinstance(fast.patch_embed, Float32PatchEmbed) and fast.patch_embed.weight.dtype == torch.float32
    assert isinstance(fast.fused_heads, FusedHeads)
    assert isinstance(fast.blocks[0].small, InFloat32) and not isinstance(fast.blocks[1], InFloat32)  # small model
    assert fast.cls_only_last_block and not ref.model.cls_only_last_block  # copies skip the unread rows
    assert Policy(ref.model, dtype="int8")._inference_model().cls_only_last_block
    obs, goals = [random_image(i) for i in range(4)], [random_image(10 + i) for i in range(4)]
    d = deviation(ref.step_batch(obs, goals), p16.step_batch(obs, goals))
    assert 0 < d["waypoints_cm_max"] <= BF16_WAYPOINT_CM


@pytest.mark.parametrize("dtype", ["int8", "bfloat16"])
def test_copy_follows_weight_changes(tiny_config, make_lively, random_image, dtype):
    policy = Policy.from_config(tiny_config(), dtype=dtype)
    obs, goal = random_image(1), random_image(2)
    before = policy.step(obs, goal).waypoints
    make_lively(policy.model, seed=3)  # in-place change after the copy was made
    after = policy.step(obs, goal).waypoints
    fresh = Policy(policy.model, dtype=dtype).step(obs, goal).waypoints
    assert not np.allclose(before, after)
    np.testing.assert_array_equal(after, fresh)


def test_int8_policy_saves_float32_weights(lively_policy, tmp_path, random_image):
    ref, q = _twin(lively_policy, "int8")
    q.step(random_image(1), random_image(2))
    q.save_pretrained(tmp_path)
    loaded = Policy.from_pretrained(tmp_path)
    for (name, a), b in zip(ref.model.state_dict().items(), loaded.model.state_dict().values(), strict=True):
        assert a.dtype == torch.float32 and torch.equal(a, b), name
    q8 = Policy.from_pretrained(tmp_path, dtype="int8")
    obs, goal = random_image(1), random_image(2)
    np.testing.assert_array_equal(q8.step(obs, goal).waypoints, q.step(obs, goal).waypoints)


def test_packed_linear_is_exactly_a_bf16_linear():
    from pignav_sdk.precision import PackedLinear, _packing_works

    if not _packing_works(torch.device("cpu")):
        pytest.skip("oneDNN bfloat16 packing is not available in this torch build / CPU")
    torch.manual_seed(0)
    linear = torch.nn.Linear(48, 40)
    for shape in ((1, 48), (3, 7, 48)):
        x = torch.randn(shape)
        with torch.inference_mode():
            expected = torch.nn.functional.linear(x.bfloat16(), linear.weight.bfloat16(), linear.bias.bfloat16())
            assert torch.equal(PackedLinear(linear)(x), expected)


def test_packed_patch_embed_is_the_convolution_as_a_bf16_matmul():
    from pignav_sdk.modeling.vit import PatchEmbed
    from pignav_sdk.precision import PackedPatchEmbed, _packing_works

    if not _packing_works(torch.device("cpu")):
        pytest.skip("oneDNN bfloat16 packing is not available in this torch build / CPU")
    torch.manual_seed(0)
    embed = PatchEmbed(8, 24).eval()
    x = torch.randn(2, 3, 32, 40)  # a non-square grid: 4 x 5 patches, row-major
    with torch.inference_mode():
        expected = embed(x)  # float32 convolution
        got = PackedPatchEmbed(embed)(x)
        patch = x[1, :, 8:16, 16:24].reshape(-1)  # grid cell (1, 2) of the second image = token 1 * 5 + 2
        by_hand = embed.proj.weight.reshape(24, -1) @ patch + embed.proj.bias
    assert got.shape == expected.shape == (2, 20, 24) and got.dtype == torch.bfloat16
    torch.testing.assert_close(got.float(), expected, rtol=0.02, atol=0.02)  # bf16 inputs and weights
    torch.testing.assert_close(expected[1, 7], by_hand, rtol=1e-5, atol=1e-5)


def test_attention_dtype_switch_is_off_by_default(lively_policy, random_image):
    from pignav_sdk.modeling.vit import Attention

    policy = lively_policy()
    attns = [m for m in policy.model.modules() if isinstance(m, Attention)]
    assert attns and all(m.sdpa_dtype is None for m in attns)  # float32 numerics untouched
    x = torch.randn(2, 9, policy.config.width)
    with torch.inference_mode():
        a = attns[0](x)
        attns[0].sdpa_dtype = torch.bfloat16
        b = attns[0](x)
        attns[0].sdpa_dtype = None
    assert b.dtype == torch.float32 and not torch.equal(a, b)
    torch.testing.assert_close(a, b, atol=0.05, rtol=0.05)


@pytest.mark.parametrize("kind", ["mixed", "positive", "negative", "zeros", "strided"])
def test_quantize_uint8_round_trips_within_half_a_step(kind):
    from pignav_sdk.precision import quantize_uint8

    gen = torch.Generator().manual_seed(1)
    x = {
        "mixed": torch.randn(6, 9, generator=gen),
        "positive": torch.rand(4, 5, generator=gen) + 1.0,
        "negative": -torch.rand(4, 5, generator=gen) - 1.0,
        "zeros": torch.zeros(3, 4),
        "strided": torch.randn(3, 5, 8, generator=gen)[:, 1:, ::2],
    }[kind]
    q, scale, zero_point = quantize_uint8(x)
    assert q.dtype == torch.uint8 and q.shape == x.shape and 0 <= zero_point <= 255
    restored = (q.float() - zero_point) * scale
    assert float((restored - x).abs().max()) <= scale / 2 + 1e-6
    lo, hi = min(float(x.min()), 0.0), max(float(x.max()), 0.0)
    assert scale == pytest.approx(max((hi - lo) / 255, 1e-8))  # the full 8-bit range is used
    assert (zero_point - 0) * scale == pytest.approx(-lo, abs=scale)  # zero is (nearly) exact


@pytest.mark.parametrize("fused_attention", [False, True])
@pytest.mark.parametrize("first_only", [False, True])
@pytest.mark.parametrize("attn_dtype", [torch.float32, torch.bfloat16])
def test_int8_block_close_to_the_float32_block(first_only, attn_dtype, fused_attention):
    """`Int8Block` (scale folded into q, LayerScale folded into proj / fc2, residual adds in the matmul
    epilogue, three-kernel attention) computes what the float32 `Block` does, up to 8-bit rounding."""
    from pignav_sdk.modeling.vit import Block
    from pignav_sdk.precision import Int8Block

    _skip_without_onednn()
    torch.manual_seed(0)
    block = Block(64, 4, 4.0, 0.5).eval()
    with torch.no_grad():
        for ls in (block.ls1, block.ls2):
            ls.gamma.uniform_(0.2, 1.5)  # per-channel, so that folding it into the weights is tested
    before = {k: v.clone() for k, v in block.state_dict().items()}
    x = torch.randn(3, 17, 64)
    with torch.inference_mode():
        expected = block(x, first_only=first_only)
        int8 = Int8Block(block, attn_dtype=attn_dtype)
        int8.fused_attention = fused_attention
        got = int8(x, first_only=first_only)
    assert got.shape == expected.shape == (3, 1 if first_only else 17, 64) and got.dtype == torch.float32
    residual = x[:, :1] if first_only else x
    update, got_update = expected - residual, got - residual  # what the block adds to its input
    rel = float((got_update - update).abs().max() / update.abs().max())
    assert 0 < rel < 0.05, rel  # 8-bit matmuls (and bf16 attention): a few % of the update's range
    assert all(torch.equal(v, block.state_dict()[k]) for k, v in before.items())  # the float block is untouched


def test_int8_add_to_takes_non_contiguous_residuals():
    """`Int8Linear.add_to` = residual + layer(x) whatever the residual's memory layout (oneDNN's post-op reads
    it densely: a strided view must not be read as if it were packed)."""
    from pignav_sdk.precision import Int8Linear

    _skip_without_onednn()
    torch.manual_seed(0)
    linear = torch.nn.Linear(32, 24)
    x = torch.randn(3, 5, 32)
    layer = Int8Linear(linear)
    for other in (torch.randn(3, 9, 24)[:, :5], torch.randn(3, 24, 5).transpose(1, 2)):  # strided views
        assert not other.is_contiguous()
        with torch.inference_mode():
            got, expected = layer.add_to(x, other), other + linear(x)
        assert float((got - expected).abs().max() / expected.abs().max()) < 0.02


def test_int8_policy_runs_int8_blocks(lively_policy):
    from pignav_sdk.precision import Int8Block

    _skip_without_onednn()
    fast = Policy(lively_policy().model, dtype="int8")._inference_model()
    blocks = [m for m in fast.modules() if isinstance(m, Int8Block)]
    assert len(blocks) == fast.config.depth and fast.cls_only_last_block
