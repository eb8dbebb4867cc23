import json

import pytest

from pignav_sdk import ConfigError, PigNavConfig, PreprocessConfig
from pignav_sdk.config import HEAD_NAMES


@pytest.mark.parametrize(
    ("size", "width", "depth", "heads"), [("tiny", 192, 12, 3), ("small", 384, 12, 6), ("base", 768, 12, 12)]
)
def test_size_presets(size, width, depth, heads):
    c = PigNavConfig(size=size)
    assert (c.width, c.depth, c.num_heads) == (width, depth, heads)
    assert (c.image_size, c.patch_size, c.grid_size, c.num_patches) == (224, 16, 14, 196)


def test_defaults_follow_the_paper():
    c = PigNavConfig()
    assert c.fusion == "early"
    assert c.heads == HEAD_NAMES == ("waypoints", "relative_pose", "distance", "global_path")
    assert c.num_waypoints == 10


def test_explicit_values_override_a_preset():
    c = PigNavConfig(size="tiny", depth=4, image_size=96)
    assert (c.width, c.depth, c.num_heads, c.grid_size) == (192, 4, 3, 6)


def test_heads_are_put_in_canonical_order():
    c = PigNavConfig(heads=["distance", "waypoints"])
    assert c.heads == ("waypoints", "distance")


@pytest.mark.parametrize(
    ("kwargs", "rule"),
    [
        (dict(size="huge"), "size must be one of"),
        (dict(size="custom"), "width must be set when size='custom'"),
        (dict(image_size=100), "image_size (100) must be a multiple of patch_size (16)"),
        (dict(image_size=0), "image_size must be a positive integer"),
        (dict(image_size=True), "image_size must be a positive integer"),
        (dict(image_size=96.0), "image_size must be a positive integer"),
        (dict(patch_size=-16), "patch_size must be a positive integer"),
        (dict(width=100), "width (100) must be divisible by num_heads (3)"),
        (dict(num_heads=0), "num_heads must be a positive integer"),
        (dict(num_waypoints=0), "num_waypoints must be a positive integer"),
        (dict(mlp_ratio=0), "mlp_ratio must be a number > 0"),
        (dict(mlp_ratio="4"), "mlp_ratio must be a number > 0"),
        (dict(fusion="middle"), "fusion must be one of ('early', 'late')"),
        (dict(heads=("waypoints", "depth")), "unknown head(s) ['depth']"),
        (dict(heads=("distance",)), "heads must include 'waypoints'"),
        (dict(heads=("waypoints", "waypoints")), "heads must not repeat"),
        (dict(heads="waypoints"), "heads must be a list or tuple of head names"),
        (dict(layer_scale=0.0), "layer_scale must be None or a number > 0"),
        (dict(metric_waypoint_spacing=0), "metric_waypoint_spacing must be a finite number > 0"),
        (dict(metric_waypoint_spacing=float("nan")), "metric_waypoint_spacing must be a finite number > 0"),
        (dict(preprocess="imagenet"), "preprocess must be a PreprocessConfig"),
    ],
)
def test_validation_messages_state_the_rule(kwargs, rule):
    with pytest.raises(ConfigError) as info:
        PigNavConfig(**kwargs)
    assert rule in str(info.value)
    assert isinstance(info.value, ValueError)  # also catchable as a plain ValueError


@pytest.mark.parametrize(
    ("kwargs", "rule"),
    [
        (dict(mean=(0.5, 0.5)), "preprocess.mean needs 3 values"),
        (dict(std=(0.2, 0.0, 0.2)), "preprocess.std must be > 0"),
        (dict(mean="abc"), "preprocess.mean must be a sequence of 3 numbers"),
        (dict(std=(0.2, float("inf"), 0.2)), "preprocess.std values must be finite"),
        (dict(crop="random"), "preprocess.crop must be 'center' or 'none'"),
    ],
)
def test_preprocess_validation(kwargs, rule):
    with pytest.raises(ConfigError, match="preprocess") as info:
        PreprocessConfig(**kwargs)
    assert rule in str(info.value)


def test_json_round_trip():
    c = PigNavConfig(
        size="custom", width=48, depth=3, num_heads=4, image_size=64, patch_size=8, fusion="late",
        heads=("waypoints", "distance"), num_waypoints=5, head_hidden=16, layer_scale=1e-5,
        metric_waypoint_spacing=0.3,
        preprocess=PreprocessConfig(mean=(0.5, 0.5, 0.5), std=(0.5, 0.5, 0.5), crop="none"),
    )  # fmt: skip
    text = c.to_json()
    data = json.loads(text)  # plain JSON: lists, numbers, strings
    assert data["heads"] == ["waypoints", "distance"] and data["preprocess"]["crop"] == "none"
    assert PigNavConfig.from_json(text) == c
    assert PigNavConfig.from_dict(c.to_dict()) == c
    assert PigNavConfig.from_json(PigNavConfig().to_json()) == PigNavConfig()


def test_replace_validates_again():
    c = PigNavConfig(size="tiny", image_size=96)
    assert c.replace(image_size=128).image_size == 128
    with pytest.raises(ConfigError, match="multiple of patch_size"):
        c.replace(image_size=100)


def test_unknown_fields_are_refused():
    data = PigNavConfig().to_dict()
    with pytest.raises(ConfigError, match=r"unknown field\(s\) \['dropout'\]"):
        PigNavConfig.from_dict({**data, "dropout": 0.1})
    data["preprocess"]["interpolation"] = "cubic"
    with pytest.raises(ConfigError, match=r"preprocess: unknown field\(s\) \['interpolation'\]"):
        PigNavConfig.from_dict(data)


@pytest.mark.parametrize(("text", "problem"), [("{", "not valid JSON"), ("[1, 2]", "expected a JSON object")])
def test_from_json_refuses_non_objects(text, problem):
    with pytest.raises(ConfigError, match=problem):
        PigNavConfig.from_json(text)


def test_config_is_immutable_and_hashable():
    c = PigNavConfig()
    with pytest.raises(AttributeError):
        c.width = 3
    assert hash(c) == hash(PigNavConfig())
