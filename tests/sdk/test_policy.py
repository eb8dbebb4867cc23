import json
import math
import threading

import numpy as np
import pytest
import torch

from pignav_sdk import ConfigError, InvalidInputError, PigNavConfig, Policy, StepOutput

FIELDS = ("waypoints", "relative_pose", "distance", "global_path")


def assert_outputs_equal(a: StepOutput, b: StepOutput) -> None:
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_step_output_fields(policy, obs, goal):
    out = policy.step(obs, goal)
    assert isinstance(out, StepOutput) and out.batch_size is None
    assert out.waypoints.shape == (10, 3) and out.waypoints.dtype == np.float32
    assert out.global_path.shape == (10, 3) and out.global_path.dtype == np.float32
    assert out.relative_pose.shape == (3,) and out.relative_pose.dtype == np.float32
    assert isinstance(out.distance, float) and out.distance >= 0
    assert out.metric_waypoint_spacing == policy.metric_waypoint_spacing == 0.25
    assert np.all(np.abs(out.waypoints[:, 2]) <= math.pi)


def _constant_heads(policy, values):
    """Zero each head's last layer and set its bias: the head then outputs `values[name]` for any input."""
    with torch.no_grad():
        for name, value in values.items():
            last = policy.model.heads[name].mlp[-1]
            last.weight.zero_()
            last.bias.copy_(torch.as_tensor(value, dtype=torch.float32).flatten())


def test_normalised_to_metric_hand_computed(tiny_config, obs, goal):
    policy = Policy.from_config(tiny_config(metric_waypoint_spacing=0.25, num_waypoints=2), seed=0)
    _constant_heads(policy, {
        "waypoints": [[2.0, -1.0, 0.0, 1.0], [4.0, 0.0, 3.0, 4.0]],  # (cos, sin) = 5 * (0.6, 0.8)
        "relative_pose": [8.0, 2.0, -2.0, 0.0],
        "distance": [12.0],
        "global_path": [[1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, -0.5]],
    })  # fmt: skip
    out = policy.step(obs, goal)
    np.testing.assert_allclose(out.waypoints[0], [0.5, -0.25, math.pi / 2], atol=1e-6)
    np.testing.assert_allclose(out.waypoints[1], [1.0, 0.0, math.atan2(0.8, 0.6)], atol=1e-6)
    np.testing.assert_allclose(out.relative_pose, [2.0, 0.5, math.pi], atol=1e-6)
    assert out.distance == pytest.approx(3.0)
    np.testing.assert_allclose(out.global_path, [[0.25, 0.25, math.pi / 4], [0, 0, -math.pi / 2]], atol=1e-6)


def test_spacing_comes_from_the_config(tiny_config, obs, goal):
    policy = Policy.from_config(tiny_config(metric_waypoint_spacing=0.5), seed=0)
    _constant_heads(policy, {"waypoints": [2.0, -1.0, 0.0, 1.0] * 10, "distance": [3.0]})
    out = policy.step(obs, goal)
    np.testing.assert_allclose(out.waypoints[:, :2], np.tile([1.0, -0.5], (10, 1)), atol=1e-6)
    assert out.distance == pytest.approx(1.5)


def test_distance_is_clamped_at_zero(tiny_config, obs, goal):
    policy = Policy.from_config(tiny_config(), seed=0)
    _constant_heads(policy, {"distance": [-4.0]})
    assert policy.step(obs, goal).distance == 0.0
    assert np.all(policy.step_batch([obs, goal], [goal, obs]).distance == 0.0)


def test_waypoint_only_policy_returns_none_for_disabled_heads(lively_policy, obs, goal):
    out = lively_policy(heads=("waypoints",)).step(obs, goal)
    assert out.waypoints.shape == (10, 3)
    assert out.relative_pose is None and out.distance is None and out.global_path is None


def test_step_batch_matches_step(policy, random_image):
    obs = [random_image(i) for i in range(4)]
    goals = [random_image(10 + i, 60, 40) for i in range(4)]
    batch = policy.step_batch(obs, goals)
    assert batch.batch_size == 4
    assert batch.waypoints.shape == (4, 10, 3) and batch.relative_pose.shape == (4, 3)
    assert batch.distance.shape == (4,) and batch.global_path.shape == (4, 10, 3)
    for i in range(4):
        single = policy.step(obs[i], goals[i])
        item = batch[i]
        assert item.batch_size is None and isinstance(item.distance, float)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(item, f), getattr(single, f), rtol=1e-5, atol=1e-5, err_msg=f)
    with pytest.raises(TypeError, match="single step"):
        single[0]


def test_numpy_batch_equals_list_batch(policy, random_image):
    obs = [random_image(i) for i in range(3)]
    goals = [random_image(10 + i) for i in range(3)]
    assert_outputs_equal(policy.step_batch(np.stack(obs), np.stack(goals)), policy.step_batch(obs, goals))


def test_one_obs_against_many_goals_broadcasts(policy, random_image):
    obs = random_image(0)
    goals = [random_image(10 + i) for i in range(3)]
    out = policy.step_batch(obs, goals)
    ref = policy.step_batch([obs] * 3, goals)
    assert out.batch_size == 3
    for f in FIELDS:
        np.testing.assert_allclose(getattr(out, f), getattr(ref, f), rtol=1e-6, atol=1e-6)
    rev = policy.step_batch(goals, obs)  # and many observations against one goal
    ref = policy.step_batch(goals, [obs] * 3)
    np.testing.assert_allclose(rev.waypoints, ref.waypoints, rtol=1e-6, atol=1e-6)
    assert not np.allclose(out.waypoints[0], out.waypoints[1])  # the goals do matter
    with pytest.raises(InvalidInputError, match="2 observations and 3 goals"):
        policy.step_batch(goals[:2], goals)


def test_step_refuses_batches(policy, obs, goal):
    with pytest.raises(InvalidInputError, match="use step_batch"):
        policy.step(np.stack([obs, obs]), goal)


def test_bgr_and_rgb_give_identical_outputs(policy, obs, goal):
    bgr, bgr_goal = np.ascontiguousarray(obs[..., ::-1]), np.ascontiguousarray(goal[..., ::-1])
    assert_outputs_equal(policy.step(bgr, bgr_goal, color_order="bgr"), policy.step(obs, goal))
    views = policy.step(obs[..., ::-1], goal[..., ::-1], color_order="bgr")  # non-contiguous views
    assert_outputs_equal(views, policy.step(obs, goal))
    swapped = policy.step(bgr, bgr_goal)  # forgetting color_order changes the prediction
    assert np.abs(swapped.waypoints - policy.step(obs, goal).waypoints).max() > 1e-2


def test_input_forms_give_the_same_prediction(policy, obs, goal):
    from PIL import Image

    ref = policy.step(obs, goal)
    assert_outputs_equal(policy.step(Image.fromarray(obs), Image.fromarray(goal)), ref)
    chw = torch.from_numpy(obs).permute(2, 0, 1)
    assert_outputs_equal(policy.step(chw, goal), ref)
    close = policy.step(obs / 255.0, goal.astype(np.float32) / 255)
    np.testing.assert_allclose(close.waypoints[:, :2], ref.waypoints[:, :2], atol=0.02)


def test_save_load_round_trip_is_bit_identical(tmp_path, lively_policy, obs, goal):
    for fusion in ("early", "late"):
        policy = lively_policy(fusion=fusion, layer_scale=0.5)
        policy.save_pretrained(tmp_path / fusion)
        loaded = Policy.from_pretrained(tmp_path / fusion)
        assert loaded.config == policy.config
        a, b = policy.model.state_dict(), loaded.model.state_dict()
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
        assert_outputs_equal(loaded.step(obs, goal), policy.step(obs, goal))
        assert_outputs_equal(loaded.step_batch([obs, goal], goal), policy.step_batch([obs, goal], goal))
        assert loaded.provenance["sha256"] and loaded.provenance["path"] == str(tmp_path / fusion)


def test_save_pretrained_writes_provenance(tmp_path, tiny_config):
    policy = Policy.from_config(tiny_config(), seed=3)
    policy.save_pretrained(tmp_path / "a", provenance={"trained_on": "nothing"})
    loaded = Policy.from_pretrained(tmp_path / "a")
    assert loaded.provenance["init"] == "random" and loaded.provenance["seed"] == 3
    assert loaded.provenance["trained_on"] == "nothing"
    loaded.save_pretrained(tmp_path / "b")  # the source's path / sha256 are not copied into the new file
    written = json.loads((tmp_path / "b" / "config.json").read_text())["provenance"]
    assert written == {"init": "random", "seed": 3, "trained_on": "nothing"}


def test_from_pretrained_at_another_image_size(tmp_path, policy, random_image):
    policy.save_pretrained(tmp_path / "ckpt")
    big = Policy.from_pretrained(tmp_path / "ckpt", image_size=64)
    assert big.image_size == 64 and big.config.grid_size == 8
    pe_old, pe_new = policy.model.pos_embed, big.model.pos_embed
    assert pe_new.shape == (1, 1 + 64, 32)
    assert torch.equal(pe_new[:, :1], pe_old[:, :1])  # CLS position kept, the grid resampled
    out = big.step(random_image(0, 128, 128), random_image(1, 128, 128))
    assert out.waypoints.shape == (10, 3) and np.all(np.isfinite(out.waypoints))
    other = {k: v for k, v in big.model.state_dict().items() if k != "pos_embed"}
    assert all(torch.equal(v, policy.model.state_dict()[k]) for k, v in other.items())
    with pytest.raises(ConfigError, match="multiple of patch_size"):
        Policy.from_pretrained(tmp_path / "ckpt", image_size=60)


def test_determinism(tiny_config, policy, obs, goal):
    assert_outputs_equal(policy.step(obs, goal), policy.step(obs, goal))
    a, b = Policy.from_config(tiny_config(), seed=0), Policy.from_config(tiny_config(), seed=0)
    sa, sb = a.model.state_dict(), b.model.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    c = Policy.from_config(tiny_config(), seed=1)
    assert not torch.equal(sa["pos_embed"], c.model.state_dict()["pos_embed"])
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    Policy.from_config(tiny_config(), seed=0)  # seeding does not disturb the caller's random stream
    assert torch.equal(torch.rand(3), expected)


@pytest.mark.parametrize("dtype", ["float32", "bfloat16"])
def test_threads_give_the_same_results_as_a_serial_run(tmp_path, policy, random_image, dtype):
    if dtype != "float32":  # the reduced-precision copy is made on first use: by one of the threads
        policy.save_pretrained(tmp_path)
        policy = Policy.from_pretrained(tmp_path, dtype=dtype)
        serial_policy = Policy.from_pretrained(tmp_path, dtype=dtype)
    else:
        serial_policy = policy
    pairs = [(random_image(i), random_image(50 + i)) for i in range(8)]
    serial = [serial_policy.step(o, g) for o, g in pairs]
    results: dict[tuple[int, int], StepOutput] = {}
    errors = []
    start = threading.Barrier(4)

    def worker(t):
        try:
            start.wait()
            for rep in range(3):
                for i in range(t % 2, len(pairs), 2):  # two threads per pair
                    results[(i, t * 10 + rep)] = policy.step(*pairs[i])
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(t,)) for t in range(4)]
    policy.reset()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert len(results) == 4 * 3 * 4
    for (i, _), out in results.items():
        # Bit-identical on the machines we ran; 1e-5 leaves room for BLAS libraries that pick their
        # own thread count (and so summation order) when called from several threads.
        for f in FIELDS:
            np.testing.assert_allclose(getattr(out, f), getattr(serial[i], f), rtol=0, atol=1e-5, err_msg=f)
    assert policy.num_steps == len(results)


def test_reset_and_step_count(policy, obs, goal):
    policy.reset()
    policy.step(obs, goal)
    policy.step(obs, goal)
    assert policy.num_steps == 2
    policy.reset()
    assert policy.num_steps == 0


def test_eval_mode_and_repr(policy):
    assert not policy.model.training
    text = repr(policy)
    assert "fusion='early'" in text and f"params={policy.model.num_parameters():,}" in text


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(dtype="float16"), "dtype must be one of"),
        (dict(dtype=torch.float64), "dtype must be torch.float32"),
        (dict(device="gpu7"), "device must be like"),
    ],
)
def test_bad_device_or_dtype(tiny_config, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        Policy.from_config(tiny_config(), **kwargs)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_without_cuda_is_a_clear_error(tiny_config):
    with pytest.raises(ConfigError, match="no CUDA device"):
        Policy.from_config(tiny_config(), device="cuda")


def test_from_config_refuses_non_configs():
    with pytest.raises(ConfigError, match="PigNavConfig"):
        Policy.from_config({"size": "tiny"})


# bfloat16 ------------------------------------------------------------------------------------------
# Tolerance (also in docs/conventions.md): positions and distance within 0.01 m + 2 % of the largest
# value of that output, yaw within 0.1 rad at the 95th percentile. Measured worst cases on 8 image pairs:
# 0.0026 m for outputs up to 0.3 m, 0.029 m for outputs up to 2.6 m (about 1 %), yaw 0.058 rad (0.21 rad at
# one ill-conditioned pose since the patch embedding runs in float32), distance 0.0015 m.
BF16_ATOL_M, BF16_RTOL, BF16_YAW_RAD = 0.01, 0.02, 0.1


def _assert_bf16_close(a: StepOutput, b: StepOutput, *, check_yaw: bool = True) -> None:
    for f in ("waypoints", "relative_pose", "global_path"):
        pa, pb = getattr(a, f), getattr(b, f)
        scale = np.abs(pa[..., :2]).max()
        assert np.abs(pa[..., :2] - pb[..., :2]).max() <= BF16_ATOL_M + BF16_RTOL * scale, f
        if check_yaw:
            # the 95th percentile: these random ("trained-like") models have a few poses whose raw (cos, sin)
            # output is near zero (measured: 0.024 against a median of 0.31), where atan2 turns any rounding
            # into a large angle (0.21 rad at that one pose of 80)
            dyaw = np.angle(np.exp(1j * (pa[..., 2] - pb[..., 2])))
            assert np.quantile(np.abs(dyaw), 0.95) <= BF16_YAW_RAD, f
    assert np.abs(a.distance - b.distance).max() <= BF16_ATOL_M + BF16_RTOL * np.abs(a.distance).max()


@pytest.mark.parametrize("setting", ["random-init tiny preset", "trained-like", "trained-like, metres"])
def test_bfloat16_close_to_float32(tmp_path, setting, tiny_config, make_lively, random_image):
    if setting == "random-init tiny preset":
        p32 = Policy.from_config(PigNavConfig(size="tiny", image_size=96), seed=0)
    else:
        p32 = Policy.from_config(tiny_config(), seed=0)
        make_lively(p32.model)
        if setting == "trained-like, metres":  # outputs of a few metres
            with torch.no_grad():
                for head in p32.model.heads.values():
                    head.mlp[-1].weight.mul_(10)
                    head.mlp[-1].bias.mul_(10)
    p32.save_pretrained(tmp_path)
    p16 = Policy.from_pretrained(tmp_path, dtype="bfloat16")
    assert p16.dtype == torch.bfloat16
    obs = [random_image(i, 96, 128) for i in range(8)]
    goals = [random_image(100 + i, 96, 128) for i in range(8)]
    a, b = p32.step_batch(obs, goals), p16.step_batch(obs, goals)
    assert b.waypoints.dtype == np.float32  # outputs are float32 whatever the compute dtype
    # A random-init model's (cos, sin) outputs are ~0: atan2 of them is noise, so its yaw is not compared
    # (measured: 0.139 rad apart on yaws of near-zero vectors); the trained-like settings bound it.
    check_yaw = setting != "random-init tiny preset"
    _assert_bf16_close(a, b, check_yaw=check_yaw)
    assert not np.array_equal(a.waypoints, b.waypoints)  # bf16 really ran
    _assert_bf16_close(p32.step(obs[0], goals[0]), p16.step(obs[0], goals[0]), check_yaw=check_yaw)


def test_the_issue_api_exactly(tmp_path, monkeypatch, random_image):
    import pignav_sdk
    from pignav_sdk import PigNavConfig, Policy, StepOutput  # noqa: F401 - the documented imports

    monkeypatch.chdir(tmp_path)
    policy = Policy.from_config(PigNavConfig(size="tiny", image_size=96), seed=0)
    policy.save_pretrained("ckpt/")
    policy = Policy.from_pretrained("ckpt/")
    obs_rgb, goal_rgb = random_image(0, 480, 640), random_image(1, 480, 640)
    out: StepOutput = policy.step(obs_rgb, goal_rgb)
    assert out.waypoints.shape == (10, 3) and out.waypoints.dtype == np.float32
    assert out.relative_pose.shape == (3,) and isinstance(out.distance, float)
    assert out.global_path.shape == (10, 3)
    batch = policy.step_batch(np.stack([obs_rgb, goal_rgb]), np.stack([goal_rgb, obs_rgb]))
    assert batch.waypoints.shape == (2, 10, 3) and batch.distance.shape == (2,)
    policy.reset()
    assert all(hasattr(pignav_sdk, name) for name in pignav_sdk.__all__)


# lively_policy(fusion=...).step(random_image(1, 120, 160), random_image(2, 90, 90)) on torch 2.13 CPU
GOLDEN = {
    "early": {
        "waypoints[0, 4, 9]": [
            [0.04062, -0.02615, 2.28854], [0.01818, 0.03, 0.76753], [0.03111, -0.11658, -1.24198]
        ],
        "relative_pose": [0.00725, 0.22743, 2.72873],
        "distance": 0.1134,
        "global_path[9]": [-0.02306, 0.01042, 1.2088],
    },
    "late": {
        "waypoints[0, 4, 9]": [
            [0.04265, 0.0173, 1.19912], [0.00586, -0.06701, 2.78731], [-0.07147, -0.02429, -1.87461]
        ],
        "relative_pose": [-0.03285, 0.03029, 3.01304],
        "distance": 0.0,
        "global_path[9]": [-0.08801, 0.07206, -2.23778],
    },
}


@pytest.mark.parametrize("fusion", ["early", "late"])
def test_golden_outputs_catch_silent_drift(lively_policy, random_image, fusion):
    """Fixed weights, fixed images, recorded outputs: a change to preprocessing, the model or the unit
    conversion that alters the numbers fails here. Re-record only for an intended change (and say so)."""
    out = lively_policy(fusion=fusion).step(random_image(1, 120, 160), random_image(2, 90, 90))
    golden = GOLDEN[fusion]
    got = {
        "waypoints[0, 4, 9]": out.waypoints[[0, 4, 9]],
        "relative_pose": out.relative_pose,
        "distance": out.distance,
        "global_path[9]": out.global_path[9],
    }
    for key, value in got.items():
        np.testing.assert_allclose(value, golden[key], rtol=0, atol=1e-4, err_msg=key)
