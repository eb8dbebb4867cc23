"""Context frames (`PigNavConfig.context_frames`): config, model, and `Policy`'s frame history."""

import numpy as np
import pytest
import torch

from pignav_sdk import ConfigError, InvalidInputError, PigNavConfig, Policy
from pignav_sdk.modeling.pignav import PigNavModel


def test_config_validates_and_round_trips(tiny_config):
    assert tiny_config().context_frames == 0
    assert "context_frames" not in tiny_config().to_dict()  # config.json of the paper's model is unchanged
    c = tiny_config(context_frames=2)
    assert PigNavConfig.from_json(c.to_json()) == c and c.to_dict()["context_frames"] == 2
    for bad in (-1, 9, 1.5, True, "2"):
        with pytest.raises(ConfigError, match="context_frames"):
            tiny_config(context_frames=bad)


def test_new_context_changes_nothing_until_trained(tiny_config, make_lively, random_image):
    """Zero-initialised context layers: the model computes exactly what the one without context does, whatever
    the context; once their weights move, a moving robot, a blocked one (frames unchanged) and one with no
    history yet (black frames, what no context means) all differ."""
    base = make_lively(PigNavModel(tiny_config())).eval()
    ctx = PigNavModel(tiny_config(context_frames=2)).eval()
    state = {**ctx.state_dict(), **base.state_dict()}  # the context layers keep their zero initialisation
    ctx.load_state_dict(state)
    obs, goal = torch.randn(3, 3, 32, 32), torch.randn(3, 3, 32, 32)
    context = torch.randn(3, 2, 3, 32, 32)
    blocked = obs[:, None].expand(-1, 2, -1, -1, -1)
    with torch.no_grad():
        ref = base(obs, goal)["waypoints"]
        for c in (context, blocked, None):
            assert torch.equal(ctx(obs, goal, c)["waypoints"], ref)
        torch.nn.init.normal_(ctx.context_embed.proj.weight, std=0.1)
        torch.nn.init.normal_(ctx.motion_embed[2].weight, std=0.1)
        moving, standing, fresh = (ctx(obs, goal, c)["waypoints"] for c in (context, blocked, None))
        assert not torch.allclose(moving, ref, atol=1e-3)
        assert not torch.allclose(standing, fresh, atol=1e-3)  # "blocked" is not "no history yet"
        black = ctx.missing_frame.expand(3, 2, 3, 32, 32)  # no context = black frames
        assert torch.allclose(fresh, ctx(obs, goal, black)["waypoints"], atol=1e-6)
        # the motion path alone also tells the two apart (the patch path sees zero difference when blocked)
        torch.nn.init.zeros_(ctx.context_embed.proj.weight)
        assert not torch.allclose(ctx(obs, goal, blocked)["waypoints"], ref, atol=1e-3)


def test_model_rejects_wrong_context(tiny_config):
    base, ctx = PigNavModel(tiny_config()), PigNavModel(tiny_config(context_frames=2))
    x = torch.zeros(1, 3, 32, 32)
    with pytest.raises(InvalidInputError, match="takes no context"):
        base(x, x, torch.zeros(1, 2, 3, 32, 32))
    with pytest.raises(InvalidInputError, match=r"\(1, 2, 3, 32, 32\)"):
        ctx(x, x, torch.zeros(1, 3, 3, 32, 32))
    assert ctx.flops_per_step() > base.flops_per_step()  # the context's patch embedding


def context_policy(lively_policy, **kw):
    policy = lively_policy(context_frames=2, **kw)
    with torch.no_grad():
        torch.nn.init.normal_(policy.model.context_embed.proj.weight, std=0.3)
        torch.nn.init.normal_(policy.model.motion_embed[2].weight, std=0.3)
    return policy


def test_policy_history_matches_explicit_context(lively_policy, random_image):
    policy = context_policy(lively_policy)
    assert policy.context_frames == 2
    f = [random_image(i) for i in range(4)]
    goal = random_image(9)
    black = np.zeros_like(f[0])
    steps = [policy.step(frame, goal).waypoints for frame in f[:3]]
    # the history: a first step has none (black frames); then the frames before it, black filling K
    policy.reset()
    assert np.array_equal(steps[0], policy.step(f[0], goal, context=[black, black]).waypoints)
    assert np.array_equal(steps[1], policy.step(f[1], goal, context=[f[0], black]).waypoints)
    assert np.array_equal(steps[2], policy.step(f[2], goal, context=[f[1], f[0]]).waypoints)
    assert not np.allclose(steps[1], policy.step(f[1], goal, context=[f[2], f[3]]).waypoints)
    # reset forgets: the same frame again is a first step
    policy.reset()
    assert np.array_equal(policy.step(f[2], goal).waypoints, policy.step(f[2], goal, context=[black, black]).waypoints)
    assert not np.allclose(steps[0], policy.step(f[0], goal, context=[f[0], f[0]]).waypoints)  # blocked != fresh
    # observe() adds a frame without predicting
    policy.reset()
    policy.observe(f[0])
    policy.observe(f[1])
    assert np.array_equal(policy.step(f[2], goal).waypoints, steps[2])


def test_step_batch_context_and_broadcast(lively_policy, random_image):
    policy = context_policy(lively_policy)
    f = [random_image(i) for i in range(3)]
    goals = [random_image(7), random_image(8)]
    single = policy.step(f[2], goals[1], context=[f[1], f[0]]).waypoints
    out = policy.step_batch([f[2]], goals, context=[[f[1], f[0]]])  # one observation against two goals
    assert np.allclose(out.waypoints[1], single, atol=1e-5)
    stacked = np.stack([np.stack([f[1], f[0]])] * 2)  # (B, K, H, W, 3)
    out2 = policy.step_batch([f[2], f[2]], goals, context=stacked)
    assert np.allclose(out2.waypoints, out.waypoints, atol=1e-5)
    fresh = policy.step_batch([f[2]], goals)  # no context: no history yet (black frames)
    black = np.zeros_like(f[2])
    assert np.allclose(fresh.waypoints[0], policy.step(f[2], goals[0], context=[black, black]).waypoints, atol=1e-5)
    with pytest.raises(InvalidInputError, match="2 x 2 frames"):
        policy.step_batch([f[2], f[2]], goals, context=[[f[1], f[0]]])
    for bad in ([f[1], f[0]], [None], [[f[1]]]):  # a flat list, not images, too few: clear errors, not tracebacks
        with pytest.raises(InvalidInputError, match="context"):
            policy.step_batch([f[2]], goals, context=bad)


def test_a_step_in_flight_during_reset_does_not_leak_into_the_new_episode(lively_policy, random_image):
    policy = context_policy(lively_policy)
    f, goal = [random_image(i) for i in range(3)], random_image(5)
    episode = policy._episode
    policy.reset()  # meanwhile (another thread): a new episode
    policy._remember(policy.preprocess(f[0])[0][0], episode)  # what the old step would add when it finishes
    assert policy._history == []
    black = np.zeros_like(f[1])
    assert np.array_equal(policy.step(f[1], goal).waypoints, policy.step(f[1], goal, context=[black, black]).waypoints)


def test_context_errors(lively_policy, random_image):
    img = random_image(0)
    with pytest.raises(InvalidInputError, match="takes no context"):
        lively_policy().step(img, img, context=[img])
    policy = context_policy(lively_policy)
    with pytest.raises(InvalidInputError, match="2 frames"):
        policy.step(img, img, context=[img])
    with pytest.raises(InvalidInputError, match="context"):
        policy.step(img, img, context=[img, np.zeros((5,), np.uint8)])
    with pytest.raises(InvalidInputError, match="one frame"):
        policy.observe([img, img])
    lively_policy().observe(img)  # no context: nothing to remember, no error


def _gap(a, b):
    """Largest difference of two (.., 3) waypoint arrays, yaw wrapped (3.13 and -3.07 rad are 0.08 apart)."""
    d = np.abs(a - b)
    d[..., 2] = np.abs((a[..., 2] - b[..., 2] + np.pi) % (2 * np.pi) - np.pi)
    return d.max()


@pytest.mark.parametrize("dtype", ["bfloat16", "int8"])
def test_fast_copies_take_context(lively_policy, random_image, dtype):
    policy = context_policy(lively_policy)
    fast = Policy(policy.model, dtype=dtype)
    f, goal = [random_image(i) for i in range(2)], random_image(5)
    ref = policy.step(f[1], goal, context=[f[0], f[0]]).waypoints
    got = fast.step(f[1], goal, context=[f[0], f[0]]).waypoints
    standing = policy.step(f[1], goal, context=[f[1], f[1]]).waypoints
    assert _gap(got, ref) < 0.3 * _gap(standing, ref)  # close to float32, and the context counts
    # its own history's padding (black frames) and the blocked case, through the copy's own layers
    fresh_ref, fresh = policy.step_batch([f[1]], [goal]).waypoints, fast.step_batch([f[1]], [goal]).waypoints
    blocked = fast.step(f[1], goal, context=[f[1], f[1]]).waypoints
    assert _gap(fresh, fresh_ref) < 0.3 * _gap(standing, fresh_ref)
    assert _gap(blocked, standing) < 0.3 * _gap(standing, fresh_ref)
    # the motion statistics stay float32 (a near-zero "did not move" must not round away)
    assert type(fast._fast[1].motion_embed).__name__ == "InFloat32"


def test_export_refuses_context(lively_policy, tmp_path):
    pytest.importorskip("onnx")
    from pignav_sdk.export import ExportError, export_onnx

    with pytest.raises(ExportError, match="context frames"):
        export_onnx(context_policy(lively_policy), tmp_path / "m.onnx")
