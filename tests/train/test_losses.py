import pytest
import torch

from pignav_sdk import ConfigError
from pignav_sdk.train.losses import check_loss_weights, loss_terms, pignav_loss, pose_distance


def test_pose_distance():
    p = torch.tensor([1.0, 2.0, 1.0, 0.0])
    q = torch.tensor([0.0, 0.0, 0.0, 1.0])
    assert float(pose_distance(p, q)) == pytest.approx(1 + 4 + 1 + 1)


def test_terms_on_known_inputs():
    pred = {
        "waypoints": torch.zeros(2, 3, 4),
        "relative_pose": torch.zeros(2, 4),
        "distance": torch.tensor([1.0, 3.0]),
        "global_path": torch.zeros(2, 3, 4),
    }
    target = {
        "waypoints": torch.ones(2, 3, 4),  # D = 4 per pose, 3 poses -> 12 per sample
        "relative_pose": torch.full((2, 4), 2.0),  # D = 16
        "distance": torch.tensor([0.0, 1.0]),  # squared errors 1, 4 -> mean 2.5
        "global_path": torch.zeros(2, 3, 4),  # 0
    }
    terms = loss_terms(pred, target)
    assert float(terms["waypoints"]) == pytest.approx(12)
    assert float(terms["relative_pose"]) == pytest.approx(16)
    assert float(terms["distance"]) == pytest.approx(2.5)
    assert float(terms["global_path"]) == 0
    total, logged = pignav_loss(pred, target, {"relative_pose": 0.5, "distance": 0})
    assert float(total) == pytest.approx(12 + 8 + 0 + 0)
    assert logged["distance"] == pytest.approx(2.5)  # a switched-off term is still logged


def test_only_present_heads_and_unknown_weight():
    pred = {"waypoints": torch.zeros(1, 2, 4)}
    target = {"waypoints": torch.zeros(1, 2, 4), "distance": torch.zeros(1)}
    total, logged = pignav_loss(pred, target)
    assert set(logged) == {"waypoints"} and float(total) == 0
    with pytest.raises(ConfigError, match="unknown heads"):
        pignav_loss(pred, target, {"speed": 1.0})


def _three_samples(**flags):
    """Predictions and targets of three samples: pose errors D = 4 per pose (sample 0) and 4 * 81 (samples 1, 2),
    predicted distances 1, 5, 2 against 3; `flags` add per-sample masks (negative=, backward=, cross=)."""
    pred = {"waypoints": torch.zeros(3, 2, 4), "relative_pose": torch.zeros(3, 4),
            "distance": torch.tensor([1.0, 5.0, 2.0])}
    target = {
        "waypoints": torch.stack([torch.ones(2, 4), torch.full((2, 4), 9.0), torch.full((2, 4), 9.0)]),
        "relative_pose": torch.stack([torch.full((4,), 2.0), torch.full((4,), 9.0), torch.full((4,), 9.0)]),
        "distance": torch.tensor([3.0, 3.0, 3.0]),
        **{k: torch.tensor(v) for k, v in flags.items()},
    }
    return pred, target


def test_negatives_count_only_below_their_distance_bound():
    pred, target = _three_samples(negative=[0.0, 1.0, 1.0])
    terms = loss_terms(pred, target)
    # positive: (1 - 3)^2 = 4; negative above its bound (5 >= 3): 0; negative below it (2 < 3): 1 -> mean 5/3
    assert float(terms["distance"]) == pytest.approx(5 / 3)
    # pose terms over the positive sample only (the negatives' zero targets would give 2 * 4 * 81 each)
    assert float(terms["waypoints"]) == pytest.approx(8)
    assert float(terms["relative_pose"]) == pytest.approx(16)
    # without negatives in the batch, the same as no mask
    target["negative"] = torch.zeros(3)
    assert float(loss_terms(pred, target)["distance"]) == pytest.approx((4 + 4 + 1) / 3)


def test_waypoint_weights_weight_each_waypoint():
    pred = {"waypoints": torch.zeros(2, 3, 4), "global_path": torch.zeros(2, 3, 4)}
    target = {"waypoints": torch.stack([torch.ones(3, 4), torch.full((3, 4), 2.0)]),  # D = 4 / 16 per pose
              "global_path": torch.ones(2, 3, 4)}
    terms = loss_terms(pred, target, [3.0, 1.0, 0.0])
    # sample 1: 4 * (3 + 1 + 0) = 16; sample 2: 16 * 4 = 64 -> mean 40
    assert float(terms["waypoints"]) == pytest.approx(40)
    assert float(terms["global_path"]) == pytest.approx(12)  # the global path is not weighted
    unweighted = float(loss_terms(pred, target)["waypoints"])
    assert float(loss_terms(pred, target, [1, 1, 1])["waypoints"]) == pytest.approx(unweighted)
    total, _ = pignav_loss(pred, target, {"global_path": 0}, waypoint_weights=[3.0, 1.0, 0.0])
    assert float(total) == pytest.approx(40)


@pytest.mark.parametrize("bad, match", [([1.0, 2.0], "predicts 3 waypoints"), ([1, -1, 1], ">= 0"),
                                        ([0, 0, 0], "not all 0"), ([1, float("nan"), 1], "finite"),
                                        ("abc", "list of numbers"), ("123", "list of numbers")])
def test_waypoint_weights_errors(bad, match):
    pred = {"waypoints": torch.zeros(1, 3, 4)}
    with pytest.raises(ConfigError, match=match):
        loss_terms(pred, {"waypoints": torch.zeros(1, 3, 4)}, bad)


def test_pose_weights_weight_each_component_in_every_pose_term():
    """Errors of 1 in x, 2 in y, 3 in cos, 4 in sin: D = 1 + 4 + 9 + 16 = 30 per pose; weights (1, 4, 0, 2) make it
    1 + 16 + 0 + 32 = 49 in waypoints, relative pose and global path alike; the distance term is untouched."""
    err = torch.tensor([1.0, 2.0, 3.0, 4.0])
    pred = {"waypoints": torch.zeros(2, 3, 4), "relative_pose": torch.zeros(2, 4), "global_path": torch.zeros(2, 3, 4),
            "distance": torch.zeros(2)}  # fmt: skip
    target = {"waypoints": err.expand(2, 3, 4), "relative_pose": err.expand(2, 4), "global_path": err.expand(2, 3, 4),
              "distance": torch.ones(2)}  # fmt: skip
    plain = loss_terms(pred, target)
    weighted = loss_terms(pred, target, pose_weights=[1, 4, 0, 2])
    assert float(plain["relative_pose"]) == pytest.approx(30) and float(weighted["relative_pose"]) == pytest.approx(49)
    assert float(weighted["waypoints"]) == pytest.approx(3 * 49)
    assert float(weighted["global_path"]) == pytest.approx(3 * 49)
    assert float(weighted["distance"]) == float(plain["distance"]) == pytest.approx(1)
    both = loss_terms(pred, target, [2.0, 1.0, 0.0], [1, 4, 0, 2])  # with per-waypoint weights: 49 * (2 + 1 + 0)
    assert float(both["waypoints"]) == pytest.approx(147)
    ones = loss_terms(pred, target, pose_weights=[1, 1, 1, 1])
    assert all(float(ones[k]) == pytest.approx(float(plain[k])) for k in plain)
    total, _ = pignav_loss(pred, target, {"waypoints": 0, "global_path": 0, "distance": 0}, pose_weights=(1, 4, 0, 2))
    assert float(total) == pytest.approx(49)


@pytest.mark.parametrize("bad, match", [([1, 1, 1], "has 3 values .* give 4, one each for x, y, cos, sin"),
                                        ([1, -1, 1, 1], ">= 0"), ([0, 0, 0, 0], "not all 0"),
                                        ([1, float("inf"), 1, 1], "finite"), ("1414", "list of numbers")])
def test_pose_weights_errors(bad, match):
    with pytest.raises(ConfigError, match=match):
        loss_terms({"relative_pose": torch.zeros(1, 4)}, {"relative_pose": torch.zeros(1, 4)}, pose_weights=bad)


@pytest.mark.parametrize("bad, match", [({"distance": -1.0}, ">= 0"), ({"distance": float("nan")}, ">= 0"),
                                        ({"distance": "0.2"}, "a number"), ({"speed": 1.0}, "unknown heads")])
def test_loss_weights_errors(bad, match):
    with pytest.raises(ConfigError, match=match):
        check_loss_weights(bad)
    with pytest.raises(ConfigError, match=match):
        pignav_loss({"waypoints": torch.zeros(1, 2, 4)}, {"waypoints": torch.zeros(1, 2, 4)}, bad)


def test_loss_weights_that_switch_off_every_term_of_the_model():
    assert check_loss_weights({"distance": 0, "waypoints": 2}, ("waypoints", "distance")) == {"distance": 0.0,
                                                                                             "waypoints": 2.0}
    with pytest.raises(ConfigError, match="nothing would train"):
        check_loss_weights({"waypoints": 0}, ("waypoints",))
    check_loss_weights({"waypoints": 0}, ("waypoints", "distance"))  # distance keeps its default weight 1
    import numpy as np

    assert check_loss_weights({"distance": np.float32(0.5), "waypoints": torch.tensor(2)}) == {"distance": 0.5,
                                                                                              "waypoints": 2.0}


def test_backward_samples_count_only_in_the_distance_term_exactly():
    pred, target = _three_samples(negative=[0.0, 0.0, 1.0], backward=[0.0, 1.0, 0.0])
    terms = loss_terms(pred, target)
    # plain (1 - 3)^2 = 4; backward exact, above the target too: (5 - 3)^2 = 4; negative below its bound: 1
    assert float(terms["distance"]) == pytest.approx(9 / 3)
    # pose terms over the plain sample only
    assert float(terms["waypoints"]) == pytest.approx(8)
    assert float(terms["relative_pose"]) == pytest.approx(16)
    del target["negative"]  # a backward mask alone
    assert float(loss_terms(pred, target)["waypoints"]) == pytest.approx((8 + 2 * 4 * 81) / 2)


def test_cross_samples_count_only_in_the_distance_term_exactly():
    pred, target = _three_samples(negative=[0.0, 0.0, 1.0], backward=[0.0, 0.0, 0.0], cross=[0.0, 1.0, 0.0])
    terms = loss_terms(pred, target)
    # plain (1 - 3)^2 = 4; cross exact, above the target too: (5 - 3)^2 = 4; negative below its bound: 1
    assert float(terms["distance"]) == pytest.approx(9 / 3)
    assert float(terms["waypoints"]) == pytest.approx(8)  # pose terms over the plain sample only
    assert float(terms["relative_pose"]) == pytest.approx(16)
    target["backward"] = torch.tensor([1.0, 0.0, 0.0])  # with a backward sample too, only the negative is left
    assert float(loss_terms(pred, target)["waypoints"]) == pytest.approx(0)
    del target["negative"], target["backward"]  # a cross mask alone
    assert float(loss_terms(pred, target)["waypoints"]) == pytest.approx((8 + 2 * 4 * 81) / 2)
