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


# -- clearance-keeping paths (the data-generation expert, --clearance-weight) ---------------------------


def _door_grid():
    """A 6 x 4 m room split by a wall at x = 3 m with a 1.3 m doorway centred at y = 2 m (walls all round)."""
    from pignav_demo.scene import OccupancyGrid

    res = 0.05
    occ = np.zeros((80, 120), bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[:, 59:61] = True
    occ[27:53, 59:61] = False  # y in [1.35, 2.65): 1.3 m wide
    return OccupancyGrid(occ, res, (0.0, 0.0))


def _clearance_along(planner, path):
    from pignav_demo.expert import resample

    d = path_length(path)
    pts = resample(path, np.linspace(0, d, int(d / 0.02) + 2))
    return pts, planner.grid.clearance_at(pts[:, 0], pts[:, 1])


def test_clearance_path_goes_through_the_middle_of_a_door():
    grid = _door_grid()
    tight, clear = Planner(grid), Planner(grid, clearance_weight=3.0, preferred_clearance=0.3)
    a, b = (1.0, 0.9), (5.0, 3.1)  # diagonal through the door: the shortest path grazes both frames
    got = {}
    for name, p in (("tight", tight), ("clear", clear)):
        path = p.shortest_path(a, b)
        pts, c = _clearance_along(p, path)
        assert c.min() > p.robot_radius + p.margin - 0.03  # both keep the robot free with the margin
        at_door = np.abs(pts[:, 0] - 3.0) < 0.5
        got[name] = (c[at_door].min(), np.abs(pts[np.abs(pts[:, 0] - 3.0) < 0.05, 1] - 2.0).max(), path_length(path))
    # the shortest path cuts through diagonally, grazing both frames at the margin (0.47 m from the frame's
    # edge); the clearance-keeping one crosses in the middle (the door's half-width is 0.65 m)
    assert got["tight"][0] < 0.5
    assert got["clear"][0] > 0.6 and got["clear"][1] < 0.08
    tight_len, clear_len = got["tight"][2], got["clear"][2]
    assert tight_len <= clear_len < 1.1 * tight_len


def test_clearance_planner_keeps_metric_fields_and_more_clearance(planner):
    clear = Planner(planner.grid, clearance_weight=3.0, preferred_clearance=0.3)
    rng = np.random.default_rng(3)
    near_tight = near_clear = 0.0
    for _ in range(8):
        a, b = planner.sample_free(rng), planner.sample_free(rng)
        # task sampling and difficulty bins read the metric field: identical with or without the cost
        np.testing.assert_array_equal(clear.distance_field(b), planner.distance_field(b))
        p0, p1 = planner.shortest_path(a, b), clear.shortest_path(a, b)
        np.testing.assert_allclose(p1[0], a)
        np.testing.assert_allclose(p1[-1], b)
        assert path_length(p1) >= path_length(p0) - 1e-6  # never shorter than the shortest path
        _, c0 = _clearance_along(planner, p0)
        _, c1 = _clearance_along(clear, p1)
        assert c1.min() > planner.robot_radius
        near_tight += float(np.mean(c0 < planner.robot_radius + 0.15))
        near_clear += float(np.mean(c1 < planner.robot_radius + 0.15))
    assert near_clear < 0.5 * near_tight


@pytest.mark.parametrize("kwargs", [{"clearance_weight": -1.0}, {"clearance_weight": "3"}, {"clearance_weight": True},
                                    {"preferred_clearance": 0.0}, {"preferred_clearance": 5.0}])
def test_clearance_options_are_checked(planner, kwargs):
    with pytest.raises(ValueError, match="clearance"):
        Planner(planner.grid, **kwargs)
