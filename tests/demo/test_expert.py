"""Planner and expert: paths are collision-free, geodesic >= straight line, waypoints in the robot frame."""

import math

import numpy as np
import pytest
from pignav_demo.expert import Expert, Planner, PlanningError, path_length, robot_to_world, world_to_robot
from pignav_demo.scene import generate_scene


@pytest.fixture(scope="module")
def planner():
    return Planner(generate_scene(0).occupancy())


def test_paths_are_free_and_not_shorter_than_straight_line(planner):
    rng = np.random.default_rng(0)
    for _ in range(10):
        a, b = planner.sample_free(rng), planner.sample_free(rng)
        path = planner.shortest_path(a, b)
        np.testing.assert_allclose(path[0], a)
        np.testing.assert_allclose(path[-1], b)
        d = path_length(path)
        assert d >= np.hypot(*(a - b)) - 1e-9
        # never closer to obstacles than the robot's radius plus (most of) the margin
        s = np.linspace(0, d, int(d / 0.02) + 2)
        from pignav_demo.expert import resample

        pts = resample(path, s)
        clear = planner.grid.clearance_at(pts[:, 0], pts[:, 1])
        assert clear.min() > planner.robot_radius
        # smoothed path is not longer than the octile grid distance
        r, c = planner.snap(*a)
        assert d <= planner.distance_field(b)[r, c] + 0.2


def test_expert_waypoints_from_any_pose(planner):
    rng = np.random.default_rng(1)
    a, b = planner.sample_free(rng), planner.sample_free(rng)
    ex = Expert(planner, spacing=0.25)
    for yaw in (0.0, 2.0, -3.0):
        wps = ex.waypoints((a[0], a[1], yaw), b)
        assert wps.shape == (10, 3) and wps.dtype == np.float32
        steps = np.linalg.norm(np.diff(np.concatenate([[[0, 0]], wps[:, :2]]), axis=0), axis=1)
        assert np.all(steps <= 0.25 + 1e-5)
        world = robot_to_world((a[0], a[1], yaw), wps)
        # the yaw of each waypoint follows the path direction
        d = world[1, :2] - world[0, :2]
        assert abs(math.remainder(world[0, 2] - math.atan2(d[1], d[0]), 2 * math.pi)) < 0.5


def test_frame_conversions_are_inverse():
    pose = (1.0, -2.0, 0.7)
    pts = np.array([[3.0, 1.0, 0.2], [0.0, 0.0, -3.0]])
    np.testing.assert_allclose(robot_to_world(pose, world_to_robot(pose, pts)), pts, atol=1e-12)
    # a point 1 m ahead of a robot facing +y is at +1 in y
    np.testing.assert_allclose(robot_to_world((0, 0, math.pi / 2), np.array([[1.0, 0.0]])), [[0, 1]], atol=1e-12)


def test_unreachable_raises(planner):
    with pytest.raises(PlanningError):
        planner.snap(-50.0, -50.0)
