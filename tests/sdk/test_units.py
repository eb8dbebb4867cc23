import math

import numpy as np
import pytest

from pignav_sdk.units import distance_to_metric, metric_to_pose4, pose4_to_metric, relative_poses


def test_pose4_to_metric_hand_computed():
    # [dx, dy, cos, sin] = [2, -1, 0, 1] at 0.25 m per unit: 0.5 m forward, 0.25 m to the right, facing left.
    out = pose4_to_metric(np.array([2.0, -1.0, 0.0, 1.0]), 0.25)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [0.5, -0.25, math.pi / 2], atol=1e-6)


def test_pose4_to_metric_keeps_leading_dims_and_uses_atan2():
    pose4 = np.array([[[1.0, 0.0, -1.0, 0.0], [0.0, 4.0, 0.6, -0.8]]])  # (1, 2, 4)
    out = pose4_to_metric(pose4, 0.5)
    assert out.shape == (1, 2, 3)
    np.testing.assert_allclose(out[0, 0], [0.5, 0.0, math.pi], atol=1e-6)
    np.testing.assert_allclose(out[0, 1], [0.0, 2.0, math.atan2(-0.8, 0.6)], atol=1e-6)


def test_metric_round_trip():
    pose = np.array([[1.2, -0.4, 2.5], [0.0, 0.3, -3.0]])
    pose4 = metric_to_pose4(pose, 0.3)
    np.testing.assert_allclose(pose4[0], [4.0, -4.0 / 3, math.cos(2.5), math.sin(2.5)], rtol=1e-6)
    np.testing.assert_allclose(pose4_to_metric(pose4, 0.3), pose, atol=1e-6)


@pytest.mark.parametrize(("normalised", "metres"), [(4.0, 1.0), (0.0, 0.0), (-3.0, 0.0)])
def test_distance_scaled_and_clamped_at_zero(normalised, metres):
    # A path length cannot be negative: a negative raw prediction becomes 0 m (documented).
    assert float(distance_to_metric(normalised, 0.25)) == metres


def test_relative_poses_robot_frame():
    # The robot at index 0 stands at (1, 1) facing world +y (yaw pi/2).
    positions = np.array([[1.0, 1.0], [1.0, 2.0], [0.0, 1.0], [2.0, 1.0]])
    yaws = np.array([math.pi / 2, math.pi / 2, math.pi, -math.pi / 2])
    rel = relative_poses(positions, yaws, 0)
    np.testing.assert_allclose(rel[0], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rel[1], [1, 0, 0], atol=1e-12)  # 1 m ahead
    np.testing.assert_allclose(rel[2], [0, 1, math.pi / 2], atol=1e-12)  # 1 m to the left, turned left
    np.testing.assert_allclose(abs(rel[3, 2]), math.pi, atol=1e-12)  # 1 m to the right, turned around
    np.testing.assert_allclose(rel[3, :2], [0, -1], atol=1e-12)
