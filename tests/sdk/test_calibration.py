"""Distance calibration: the piecewise-linear map, its fit, its place in the config, and Policy applying it."""

import json

import numpy as np
import pytest

from pignav_sdk import PigNavConfig, Policy
from pignav_sdk.calibration import (
    DistanceCalibration,
    compose_onto_reference,
    distance_errors,
    fit_distance_calibration,
)
from pignav_sdk.errors import ConfigError

CAL = DistanceCalibration((0.0, 1.0, 2.0), (0.0, 0.5, 2.0))


def test_map_is_piecewise_linear_through_the_knots_by_hand():
    # (0, 0) - (1, 0.5) - (2, 2): slope 0.5 then 1.5; above 2 m the last ratio, 2 / 2 = 1
    got = CAL([0.0, 0.5, 1.0, 1.5, 2.0, 3.0, -0.2])
    np.testing.assert_allclose(got, [0.0, 0.25, 0.5, 1.25, 2.0, 3.0, 0.0], atol=1e-6)
    assert got.dtype == np.float32
    steep = DistanceCalibration((0.0, 2.0), (0.0, 1.0))  # halves: above the last knot too
    np.testing.assert_allclose(steep([1.0, 4.0, 10.0]), [0.5, 2.0, 5.0], atol=1e-6)


def test_inverse_undoes_the_map():
    d = np.array([0.0, 0.3, 1.0, 1.7, 2.5, 6.0])
    np.testing.assert_allclose(CAL(CAL.inverse(d)), d, atol=1e-5)
    flat = DistanceCalibration((0.0, 1.0, 2.0, 3.0), (0.0, 1.0, 1.0, 2.0))
    assert flat.inverse(1.0) == pytest.approx(1.0)  # a flat stretch answers with its first knot


@pytest.mark.parametrize("pred, true, message", [
    ((0.5, 1.0), (0.0, 1.0), "first knot must be"),
    ((0.0, 1.0, 1.0), (0.0, 1.0, 2.0), "strictly increasing"),
    ((0.0, 1.0), (0.0, 1.0, 2.0), "as many"),
    ((0.0, 1.0, 2.0), (0.0, 2.0, 1.0), "non-decreasing"),
    ((0.0, 1.0), (0.0, 0.0), "end above 0"),
    ((0.0, "far"), (0.0, 1.0), "list of numbers"),
    ((0.0, float("nan")), (0.0, 1.0), "finite"),
    ((0.0,), (0.0,), "2..64 knots"),
])  # fmt: skip
def test_bad_knots_are_refused_with_the_rule(pred, true, message):
    with pytest.raises(ConfigError, match=message):
        DistanceCalibration(pred, true)


def test_from_dict_names_unknown_and_missing_fields():
    with pytest.raises(ConfigError, match="unknown field"):
        DistanceCalibration.from_dict({"predicted": [0, 1], "true": [0, 1], "slope": 2})
    with pytest.raises(ConfigError, match="missing"):
        DistanceCalibration.from_dict({"predicted": [0, 1]})
    with pytest.raises(ConfigError, match="JSON object"):
        DistanceCalibration.from_dict([0, 1])


def test_fit_recovers_a_head_that_reads_double():
    rng = np.random.default_rng(0)
    true = rng.uniform(0, 4, 3000)
    pred = 2.0 * true + rng.normal(0, 0.05, true.size)  # reads twice the truth, a little noise
    cal = fit_distance_calibration(pred, true, knots=10)
    assert np.all(np.diff(cal.true) >= 0) and np.all(np.diff(cal.predicted) > 0)
    for d in (0.5, 1.0, 2.0, 3.0):
        assert cal(2 * d) == pytest.approx(d, abs=0.06)
    rows = distance_errors(cal(pred), true, bins=(0.0, 2.0, 4.0))
    assert all(abs(r["median_error_m"]) < 0.05 for r in rows)
    raw = distance_errors(pred, true, bins=(0.0, 2.0, 4.0))
    assert raw[1]["median_error_m"] > 2.5  # the raw head's error there is about +3 m


def test_fit_is_monotone_where_the_data_is_not():
    # the truth dips in the middle: the fit pools it, never decreasing
    pred = np.repeat(np.arange(1.0, 7.0), 50)
    true = np.repeat([1.0, 2.0, 1.5, 1.5, 3.0, 4.0], 50)
    cal = fit_distance_calibration(pred, true, knots=6)
    assert np.all(np.diff(cal.true) >= 0)
    assert cal(2.0) == pytest.approx(cal(3.0), abs=0.2) and cal(2.0) < 2.0


def test_fit_refuses_too_few_or_bad_pairs():
    with pytest.raises(ConfigError, match="too few"):
        fit_distance_calibration([0.5, 1.0], [0.5, 1.0])
    with pytest.raises(ConfigError, match="same length"):
        fit_distance_calibration(np.ones(100), np.ones(99))
    with pytest.raises(ConfigError, match="finite"):
        fit_distance_calibration(np.full(100, np.nan), np.ones(100))
    with pytest.raises(ConfigError, match="every true distance is 0"):
        fit_distance_calibration(np.linspace(0, 2, 100), np.zeros(100))
    with pytest.raises(ConfigError, match="about the same"):
        fit_distance_calibration(np.full(100, 1e-4), np.linspace(0, 2, 100))


def test_onto_reference_is_the_reference_inverse_of_the_calibration_by_hand():
    # this head reads double everywhere (4 m for a true 2 m); the reference (CAL) reads double up to a true 0.5 m
    # (1 m), so up to a reading of 1 m the two agree: d -> true d / 2 -> the reference's reading 2 * d / 2 = d
    double = DistanceCalibration((0.0, 4.0), (0.0, 2.0))
    onto = compose_onto_reference(double, CAL, fit={"note": "by hand"})
    np.testing.assert_allclose(onto([0.0, 0.5, 1.0]), [0.0, 0.5, 1.0], atol=1e-5)
    # beyond: a reading of 3 m is a true 1.5 m, which the reference reads 1 + (1.5 - 0.5) / 1.5 = 1.667 m
    np.testing.assert_allclose(onto(3.0), 1.0 + 1.0 / 1.5, atol=1e-5)
    np.testing.assert_allclose(onto([2.0, 3.0, 4.0]), CAL.inverse(double([2.0, 3.0, 4.0])), atol=1e-5)
    # the reference's knot (true 0.5 m, this head's 1 m) is a knot of the composition: exact between the knots
    assert onto.predicted == (0.0, 1.0, 4.0)
    assert onto.fit == {"note": "by hand"}
    # onto itself: the identity
    same = compose_onto_reference(CAL, CAL)
    np.testing.assert_allclose(same(np.linspace(0, 5, 11)), np.linspace(0, 5, 11), atol=1e-5)


def test_errors_against_another_reading_are_binned_by_the_truth():
    true = np.array([0.2, 0.3, 1.5, 1.6])
    rows = distance_errors([0.5, 0.5, 2.0, 2.0], true, against=[0.4, 0.6, 1.0, 1.0])
    assert [r["pairs"] for r in rows[:3]] == [2, 0, 2]
    assert rows[0]["median_error_m"] == pytest.approx(0.0) and rows[2]["median_error_m"] == pytest.approx(1.0)
    assert rows[2]["median_against_m"] == pytest.approx(1.0) and rows[2]["median_true_m"] == pytest.approx(1.55)
    with pytest.raises(ConfigError, match="same length"):
        distance_errors([0.5], [0.2], against=[0.1, 0.2])


def test_config_carries_it_and_old_configs_are_unchanged(tiny_config):
    plain = tiny_config()
    assert "distance_calibration" not in plain.to_dict()  # config.json as before calibrations existed
    cal = tiny_config(distance_calibration={"predicted": [0, 1, 3], "true": [0, 0.5, 2.5], "fit": {"pairs": 9}})
    assert isinstance(cal.distance_calibration, DistanceCalibration)
    again = PigNavConfig.from_dict(json.loads(cal.to_json()))
    assert again.distance_calibration == cal.distance_calibration
    assert again.distance_calibration.fit == {"pairs": 9}
    with pytest.raises(ConfigError, match="distance head is off"):
        tiny_config(heads=("waypoints",), distance_calibration=CAL)


def test_policy_applies_it_and_saves_it(tmp_path, lively_policy, random_image):
    policy = lively_policy()
    obs, goals = random_image(1), [random_image(s) for s in range(2, 8)]
    raw = policy.step_batch(obs, goals).distance
    assert policy.distance_calibration is None
    policy.distance_calibration = CAL
    calibrated = policy.step_batch(obs, goals).distance
    np.testing.assert_allclose(calibrated, CAL(raw), atol=1e-6)
    assert float(policy.step(obs, goals[0]).distance) == pytest.approx(float(CAL(raw[0])), abs=1e-6)
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = Policy.from_pretrained(tmp_path / "ckpt")
    assert loaded.distance_calibration == CAL
    np.testing.assert_allclose(loaded.step_batch(obs, goals).distance, calibrated, atol=1e-6)
    loaded.distance_calibration = None  # back to the raw head
    np.testing.assert_allclose(loaded.step_batch(obs, goals).distance, raw, atol=1e-6)
    with pytest.raises(ConfigError, match="first knot"):
        loaded.distance_calibration = {"predicted": [1, 2], "true": [0, 1]}
    assert loaded.distance_calibration is None  # a refused value changes nothing
