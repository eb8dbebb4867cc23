"""The pair goal embedding (`PigNavConfig.goal_embed = "pair"`): config, model, checkpoints, fast copies."""

import numpy as np
import pytest
import torch

from pignav_sdk import ConfigError, PigNavConfig, Policy
from pignav_sdk.bench import deviation
from pignav_sdk.modeling.pignav import GOAL, PigNavModel
from pignav_sdk.modeling.vit import ConvStem
from pignav_sdk.vit_import import load_vit_weights


def test_config_validates_and_round_trips(tiny_config):
    assert tiny_config().goal_embed == "image"
    assert "goal_embed" not in tiny_config().to_dict()  # config.json of the paper's model is unchanged
    c = tiny_config(goal_embed="pair")
    assert PigNavConfig.from_json(c.to_json()) == c and c.to_dict()["goal_embed"] == "pair"
    with pytest.raises(ConfigError, match="goal_embed must be one of"):
        tiny_config(goal_embed="stacked")
    for patch in (12, 1):
        with pytest.raises(ConfigError, match="power-of-two patch_size >= 2.*goal_embed='image'"):
            tiny_config(goal_embed="pair", image_size=36, patch_size=patch)
    tiny_config(image_size=36, patch_size=12)  # the image embedding takes any patch size
    with pytest.raises(ConfigError, match="use fusion='early' with it"):
        tiny_config(goal_embed="pair", fusion="late")


@pytest.mark.parametrize("patch", [2, 4, 8, 16])
def test_stem_makes_one_token_per_patch(patch):
    stem = ConvStem(patch, 32, in_channels=6)
    assert len([m for m in stem.stem if isinstance(m, torch.nn.Conv2d)]) == patch.bit_length() - 1
    assert stem(torch.randn(2, 6, 64, 64)).shape == (2, (64 // patch) ** 2, 32)
    with pytest.raises(ValueError, match="power-of-two"):
        ConvStem(patch * 3, 32)


def test_stem_flops_by_hand():
    """Patch 4, width 32, 32 px, six channels: 3x3 convs 6 -> 16 (16 x 16 out) and 16 -> 32 (8 x 8), 1x1 32 -> 32."""
    by_hand = 2 * (16 * 16 * 16 * 6 * 9 + 8 * 8 * 32 * 16 * 9 + 8 * 8 * 32 * 32)
    assert ConvStem(4, 32, in_channels=6).flops(32) == by_hand


def test_model_flops_count_the_stem(tiny_config):
    image, pair = PigNavModel(tiny_config()), PigNavModel(tiny_config(goal_embed="pair"))
    c = image.config
    goal_patch_embed = 2 * c.num_patches * 3 * c.patch_size**2 * c.width
    assert pair.flops_per_step() == image.flops_per_step() - goal_patch_embed + pair.pair_embed.flops(c.image_size)


def test_goal_tokens_see_the_observation(tiny_config, make_lively):
    """With the pair embedding the goal's tokens change with the observation; with the image embedding they do not."""
    gen = torch.Generator().manual_seed(0)
    goal, obs_a, obs_b = (torch.randn(2, 3, 32, 32, generator=gen) for _ in range(3))
    with torch.no_grad():
        for embed, depends in (("image", False), ("pair", True)):
            model = make_lively(PigNavModel(tiny_config(goal_embed=embed))).eval()
            a, b = model.embed_goal(goal, obs_a), model.embed_goal(goal, obs_b)
            assert a.shape == (2, model.config.num_patches, 32)
            assert (not torch.allclose(a, b)) == depends, embed
        # the observation's own tokens are the image embedding's in both
        torch.testing.assert_close(model.embed_observation(obs_a, None), model.embed_patches(obs_a, 0))
        assert not torch.allclose(a, model.embed_patches(goal, GOAL))


def test_checkpoint_round_trip_keeps_the_stem(lively_policy, random_image, tmp_path):
    policy = lively_policy(goal_embed="pair")
    with torch.no_grad():  # BatchNorm's running statistics are part of the checkpoint
        policy.model.pair_embed.stem[1].running_mean.uniform_(-0.5, 0.5)
        policy.model.pair_embed.stem[1].running_var.uniform_(0.5, 2.0)
    policy.save_pretrained(tmp_path)
    loaded = Policy.from_pretrained(tmp_path)
    assert loaded.config.goal_embed == "pair"
    for (name, a), b in zip(policy.model.state_dict().items(), loaded.model.state_dict().values(), strict=True):
        assert torch.equal(a, b), name
    obs, goal = random_image(1), random_image(2)
    np.testing.assert_array_equal(policy.step(obs, goal).waypoints, loaded.step(obs, goal).waypoints)
    assert np.abs(policy.step(obs, goal).waypoints).max() > 0.05  # a lively model, not zeros


def test_step_batch_pairs_each_goal_with_its_observation(lively_policy, random_image):
    policy = lively_policy(goal_embed="pair")
    obs, goals = [random_image(i) for i in range(3)], [random_image(10 + i) for i in range(3)]
    batch = policy.step_batch(obs, goals)
    against_one = policy.step_batch([obs[0]], goals)  # one observation against many goals (map localisation)
    for i in range(3):
        one = policy.step(obs[i], goals[i])
        np.testing.assert_allclose(batch.waypoints[i], one.waypoints, atol=1e-5)
        np.testing.assert_allclose(against_one.waypoints[i], policy.step(obs[0], goals[i]).waypoints, atol=1e-5)
    assert not np.allclose(against_one.waypoints[1], batch.waypoints[1], atol=1e-3)  # the observation matters


def test_a_model_left_in_train_mode_steps_as_in_eval_and_is_only_read(lively_policy, random_image):
    """The stem's BatchNorm normalises with batch statistics only while training with gradients on."""
    policy = lively_policy(goal_embed="pair")
    obs, goal = random_image(1), random_image(2)
    expected = policy.step(obs, goal).waypoints
    state = {k: v.clone() for k, v in policy.model.state_dict().items()}
    policy.model.train()
    np.testing.assert_allclose(policy.step_batch([obs, obs], [goal, goal]).waypoints[0], expected, atol=1e-5)
    np.testing.assert_array_equal(policy.step(obs, goal).waypoints, expected)
    for k, v in policy.model.state_dict().items():
        assert torch.equal(v, state[k]), k  # running statistics untouched
    x = torch.randn(4, 3, 32, 32)
    policy.model(x, x.flip(0))  # with gradients, in train mode: batch statistics, running ones updated
    assert not torch.equal(policy.model.pair_embed.stem[1].running_mean, state["pair_embed.stem.1.running_mean"])


def test_policy_describes_and_saves_it(lively_policy, tmp_path):
    import json

    policy = lively_policy(goal_embed="pair")
    assert "goal_embed='pair'" in repr(policy) and "goal_embed" not in repr(lively_policy())
    policy.save_pretrained(tmp_path)
    meta = json.loads((tmp_path / "config.json").read_text())
    assert meta["config"]["goal_embed"] == "pair"
    assert meta["weights"]["num_parameters"] == policy.model.num_parameters()  # learned tensors, not BN statistics


@pytest.mark.parametrize("dtype,bound_cm", [("bfloat16", 2.0), ("int8", 4.0)])
def test_fast_copies_take_the_pair_embedding(lively_policy, random_image, dtype, bound_cm):
    if dtype == "int8" and not torch.backends.quantized.supported_engines:
        pytest.skip("no quantized engine")
    from pignav_sdk.precision import InFloat32

    ref = lively_policy(goal_embed="pair")
    fast = Policy(ref.model, dtype=dtype)
    if dtype == "bfloat16":  # the stem sees raw pixels, like the patch embedding: kept float32
        copy_ = fast._inference_model()
        assert isinstance(copy_.pair_embed, InFloat32)
        assert all(p.dtype == torch.float32 for p in copy_.pair_embed.parameters())
        assert copy_.flops_per_step() == ref.model.flops_per_step() - _last_block_rows(ref.model)
    obs, goals = [random_image(i) for i in range(4)], [random_image(10 + i) for i in range(4)]
    d = deviation(ref.step_batch(obs, goals), fast.step_batch(obs, goals))
    assert 0 < d["waypoints_cm_max"] <= bound_cm


def _last_block_rows(model: PigNavModel) -> int:
    """FLOPs the inference copies skip: the last block's attention rows, projection and MLP for all tokens but CLS."""
    c, T = model.config, 1 + 2 * model.config.num_patches
    C, hidden = c.width, int(c.width * c.mlp_ratio)
    return 2 * (T - 1) * (C * C + 2 * C * hidden + 2 * T * C)


def test_vit_weights_initialise_all_but_the_stem(tiny_config, make_lively):
    """A timm-layout ViT (an image-embedding model's encoder, whose names are timm's, plus timm's head) fills the
    pair model's encoder, observation patch embedding included; the stem, like the heads, keeps its initialisation."""
    source = make_lively(PigNavModel(tiny_config()))
    sd = {k: v.clone() for k, v in source.state_dict().items() if k in source.encoder_state_keys()}
    sd.update({"head.weight": torch.zeros(10, 32), "head.bias": torch.zeros(10)})
    model = PigNavModel(tiny_config(goal_embed="pair"))
    before = {k: v.clone() for k, v in model.state_dict().items()}
    report = load_vit_weights(model, sd)
    assert report.format == "timm"
    assert not any(k.startswith("pair_embed.") for k in model.encoder_state_keys())
    assert any(k.startswith("pair_embed.") for k in report.not_from_vit)
    after = model.state_dict()
    for k, v in after.items():
        if k.startswith("pair_embed."):
            assert torch.equal(v, before[k]), k
        elif k in sd:
            assert torch.equal(v, sd[k]), k


def test_training_a_pair_model_moves_the_stem(tiny_config):
    """The stem is trained with the rest: one AdamW step changes its weights and BatchNorm statistics."""
    from pignav_sdk.train.trainer import adamw

    model = PigNavModel(tiny_config(goal_embed="pair")).train()
    before = {k: v.clone() for k, v in model.state_dict().items() if k.startswith("pair_embed.")}
    opt = adamw(model, 1e-3, 0.0)
    out = model(torch.randn(4, 3, 32, 32), torch.randn(4, 3, 32, 32))
    sum(v.float().pow(2).mean() for v in out.values()).backward()
    opt.step()
    after = model.state_dict()
    assert not torch.equal(before["pair_embed.stem.0.weight"], after["pair_embed.stem.0.weight"])
    assert not torch.equal(before["pair_embed.stem.1.running_mean"], after["pair_embed.stem.1.running_mean"])
