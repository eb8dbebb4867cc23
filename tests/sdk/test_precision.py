"""The bfloat16 copy's float32 parts (pignav_sdk.precision): `FusedHeads`, `Float32PatchEmbed` and
``float32_blocks``, and which of them `Policy(dtype="bfloat16")` uses."""

import copy

import pytest
import torch
from torch import nn

from pignav_sdk import ConfigError, Policy
from pignav_sdk import policy as policy_module
from pignav_sdk.modeling import PigNavModel
from pignav_sdk.precision import (
    ByBatchSize,
    Float32PatchEmbed,
    FusedHeads,
    InFloat32,
    PackedLinear,
    _bfloat16_is_fast,
    bfloat16_copy,
    cpu_features,
    native_bfloat16,
)


def _lively_model(tiny_config, make_lively, **changes) -> PigNavModel:
    return make_lively(PigNavModel(tiny_config(**changes)).eval())


@pytest.mark.parametrize("fusion", ["early", "late"])
def test_fused_heads_compute_every_head(tiny_config, make_lively, fusion):
    model = _lively_model(tiny_config, make_lively, fusion=fusion)
    feature = torch.randn(5, 32 if fusion == "early" else 96, generator=torch.Generator().manual_seed(0))
    with torch.inference_mode():
        expected = model.forward_heads(feature)
        fused = FusedHeads(model.heads)(feature)
        with torch.autocast("cpu", dtype=torch.bfloat16):  # switches autocast off itself
            under_autocast = FusedHeads(model.heads)(feature.bfloat16())
    assert list(fused) == list(expected) == list(model.config.heads)
    for name, value in expected.items():
        assert fused[name].shape == value.shape and fused[name].dtype == torch.float32
        torch.testing.assert_close(fused[name], value, rtol=1e-5, atol=1e-5)
        assert under_autocast[name].dtype == torch.float32
        # the input's bf16 rounding only
        torch.testing.assert_close(under_autocast[name], value, rtol=0.05, atol=0.05)
    assert expected["distance"].abs().max() > 0.1  # a lively model: the comparison is not of zeros


def test_fused_heads_subset_of_heads(tiny_config, make_lively):
    model = _lively_model(tiny_config, make_lively, heads=("distance", "waypoints"))
    feature = torch.randn(3, 32)
    with torch.inference_mode():
        expected, fused = model.forward_heads(feature), FusedHeads(model.heads)(feature)
    assert list(fused) == list(expected) and set(fused) == {"distance", "waypoints"}
    for name in expected:
        torch.testing.assert_close(fused[name], expected[name], rtol=1e-5, atol=1e-5)


def test_heads_that_do_not_fit_run_one_by_one(tiny_config, make_lively):
    model = _lively_model(tiny_config, make_lively)
    model.heads["distance"].mlp[1] = nn.GELU(approximate="tanh")  # not the exact GELU FusedHeads computes
    assert not FusedHeads.fits(model.heads)
    with pytest.raises(ConfigError, match="FusedHeads"):
        FusedHeads(model.heads)
    fast = bfloat16_copy(model, heads_in_float32=True)
    assert fast.fused_heads is None and all(isinstance(h, InFloat32) for h in fast.heads.values())
    feature = torch.randn(2, 32)
    with torch.inference_mode():
        expected, got = model.forward_heads(feature), fast.forward_heads(feature)
    for name in expected:
        torch.testing.assert_close(got[name], expected[name], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("context_frames", [0, 2])
def test_float32_patch_embed_is_the_convolution(tiny_config, make_lively, context_frames):
    model = _lively_model(tiny_config, make_lively, context_frames=context_frames)
    embeds = [model.patch_embed] + ([model.context_embed] if context_frames else [])
    for embed in embeds:
        channels = embed.proj.in_channels
        x = torch.randn(3, channels, 32, 32, generator=torch.Generator().manual_seed(channels))
        with torch.inference_mode():
            expected = embed(x)
            got = Float32PatchEmbed(embed)(x)
            with torch.autocast("cpu", dtype=torch.bfloat16):
                under_autocast = Float32PatchEmbed(embed)(x)
        assert got.dtype == under_autocast.dtype == torch.float32
        torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(under_autocast, expected, rtol=1e-5, atol=1e-5)


def test_float32_blocks(tiny_config, make_lively):
    model = _lively_model(tiny_config, make_lively, depth=3)
    fast = bfloat16_copy(model, float32_blocks=(0, -1))
    assert isinstance(fast.blocks[0], InFloat32) and isinstance(fast.blocks[2], InFloat32)
    assert not isinstance(fast.blocks[1], InFloat32)
    def bf16_linears(module):
        return [m for m in module.modules() if isinstance(m, PackedLinear) or
                (isinstance(m, nn.Linear) and m.weight.dtype == torch.bfloat16)]  # fmt: skip

    assert all(p.dtype == torch.float32 for p in fast.blocks[0].parameters()) and not bf16_linears(fast.blocks[0])
    assert len(bf16_linears(fast.blocks[1])) == 4  # qkv, proj, fc1, fc2
    gen = torch.Generator().manual_seed(0)
    obs, goal = torch.randn(16, 3, 32, 32, generator=gen), torch.randn(16, 3, 32, 32, generator=gen)
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        got, all_bf16 = fast(obs, goal), bfloat16_copy(model)(obs, goal)
    with torch.inference_mode():
        expected = model(obs, goal)
    for name in expected:
        torch.testing.assert_close(got[name].float(), expected[name], rtol=0.1, atol=0.1)  # (cos, sin) near 0
    # two of three blocks in float32: closer to float32 than every block in bfloat16
    err = sum((got[n].float() - expected[n]).abs().sum() for n in expected)
    assert err < sum((all_bf16[n].float() - expected[n]).abs().sum() for n in expected)
    with pytest.raises(ConfigError, match="block 3 does not exist; the model has 3 blocks"):
        bfloat16_copy(model, float32_blocks=(3,))


def test_float32_blocks_for_small_batches_only(tiny_config, make_lively):
    model = _lively_model(tiny_config, make_lively)
    fast = bfloat16_copy(model, float32_blocks=(0,), float32_blocks_max_batch=2)
    switch = fast.blocks[0]
    assert isinstance(switch, ByBatchSize) and isinstance(switch.small, InFloat32)
    assert all(p.dtype == torch.float32 for p in switch.small.parameters())
    assert not isinstance(switch.large, InFloat32)
    calls = []
    for name in ("small", "large"):
        getattr(switch, name).register_forward_hook(lambda *_, name=name: calls.append(name))
    gen = torch.Generator().manual_seed(1)
    obs, goal = torch.randn(3, 3, 32, 32, generator=gen), torch.randn(3, 3, 32, 32, generator=gen)
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        pair, three = fast(obs[:2], goal[:2]), fast(obs, goal)
        reference = bfloat16_copy(model, float32_blocks=(0,))(obs[:2], goal[:2])
        all_bf16 = bfloat16_copy(model)(obs, goal)
    assert calls == ["small", "large"]
    for name in pair:  # the small batch ran the float32 block, the larger one the bf16 block
        torch.testing.assert_close(pair[name], reference[name], rtol=0, atol=0)
        torch.testing.assert_close(three[name], all_bf16[name], rtol=0, atol=0)
    with pytest.raises(ConfigError, match="float32_blocks_max_batch must be a positive int"):
        bfloat16_copy(model, float32_blocks=(0,), float32_blocks_max_batch=0)


def test_policy_keeps_the_first_block_float32_for_small_models_only(tiny_config, monkeypatch):
    small = Policy.from_config(tiny_config(), dtype="bfloat16")
    first = small._inference_model().blocks[0]
    assert isinstance(first, ByBatchSize) and first.max_batch == policy_module.FLOAT32_FIRST_BLOCK_MAX_BATCH
    monkeypatch.setattr(policy_module, "FLOAT32_FIRST_BLOCK_MAX_GFLOP", 1e-6)  # as if the model were large
    large = Policy(copy.deepcopy(small.model), dtype="bfloat16")
    assert not any(isinstance(b, InFloat32 | ByBatchSize) for b in large._inference_model().blocks)


@pytest.mark.parametrize("amx,avx512_bf16,native", [(False, False, False), (True, False, True), (False, True, True)])
def test_native_bfloat16_follows_the_cpu_probes(monkeypatch, amx, avx512_bf16, native):
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)
    assert native_bfloat16() is native
    # oneDNN's own probe says yes on plain AVX-512 too; the int8 copy's bf16 attention follows the native units
    assert _bfloat16_is_fast(torch.device("cpu")) is (native and torch.ops.mkldnn._is_mkldnn_bf16_supported())
    assert not _bfloat16_is_fast(torch.device("meta"))


def test_native_bfloat16_without_the_probes(monkeypatch):
    monkeypatch.delattr(torch.cpu, "_is_amx_tile_supported")
    monkeypatch.delattr(torch.cpu, "_is_avx512_bf16_supported")
    monkeypatch.delattr(torch.cpu, "_is_vnni_supported")
    assert native_bfloat16() is False  # an older torch: no claim of native bf16
    assert cpu_features() == {"amx": False, "avx512_bf16": False, "native_bfloat16": False, "int8_vnni": False}


@pytest.mark.parametrize("amx,vnni,avx512_bf16", [(False, False, False), (False, True, False), (True, False, False),
                                                  (True, True, False), (False, True, True)])
def test_one_probe_serves_the_benchmark_and_the_trainer(monkeypatch, amx, vnni, avx512_bf16):
    from pignav_sdk.bench import machine_info
    from pignav_sdk.train.trainer import _use_bf16

    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)
    monkeypatch.setattr(torch.cpu, "_is_vnni_supported", lambda: vnni)
    assert cpu_features()["int8_vnni"] is (amx or vnni)  # AMX-INT8 serves the u8s8 kernels too
    m = machine_info()
    native = amx or avx512_bf16
    assert (m["amx"], m["native_bfloat16"], m["int8_vnni"]) == (amx, native, amx or vnni)
    assert _use_bf16("auto", torch.device("cpu")) is native  # training autocasts to bf16 where bf16 is native
    assert _use_bf16("on", torch.device("cpu")) and not _use_bf16("off", torch.device("cpu"))


@pytest.mark.parametrize("native", [False, True])
def test_policy_warns_about_emulated_bfloat16(tiny_config, monkeypatch, recwarn, native):
    monkeypatch.setattr(policy_module, "native_bfloat16", lambda: native)
    Policy.from_config(tiny_config(), dtype="float32")
    assert not [w for w in recwarn if "bfloat16" in str(w.message)]
    Policy.from_config(tiny_config(), dtype="bfloat16")
    warned = [w for w in recwarn if "AVX512-BF16" in str(w.message)]
    assert len(warned) == (0 if native else 1)
    if warned:
        assert warned[0].category is RuntimeWarning and "dtype='float32'" in str(warned[0].message)
