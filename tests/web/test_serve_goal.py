"""Click ray -> goal pose: floor intersection, walls and furniture in the way, outside / blocked floor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pignav_demo.scene import Box, Room, SceneDescription
from pignav_demo.serve_goal import GoalPick, GoalRefusal, floor_hit, goal_from_click, ray_box_t


def _room_with_wall_and_table() -> SceneDescription:
    boxes = [
        Box((2.0, 2.0, -0.025), (4.0, 4.0, 0.05), "floor", obstacle=False, name="floor"),
        Box((4.0, 2.0, 1.25), (0.1, 4.0, 2.5), "wall", name="wall"),  # east wall at x = 4
        Box((1.0, 1.0, 0.375), (0.6, 0.6, 0.75), "wood", name="table"),
        Box((2.0, 2.0, 2.2), (0.5, 0.5, 0.1), "lamp", obstacle=False, name="lamp"),  # not an obstacle
    ]
    return SceneDescription(0, (0.0, 0.0, 4.0, 4.0), [Room("r", "living", (0.0, 0.0, 4.0, 4.0))], [], boxes, [], {})


def _free(x, y):
    return 0.5 <= x <= 3.5 and 0.5 <= y <= 3.5 and not (0.3 < x < 1.7 and 0.3 < y < 1.7)


def test_floor_hit_and_ray_box():
    np.testing.assert_allclose(floor_hit((1.0, 2.0, 4.0), (1.0, 0.0, -2.0)), [3.0, 2.0])
    assert floor_hit((0, 0, 1), (1, 0, 0)) is None  # parallel
    assert floor_hit((0, 0, 1), (0, 0, 1)) is None  # upwards
    assert floor_hit((0, 0, -1), (0, 0, -1)) is None  # below the floor
    assert ray_box_t((0, 0, 0), (1, 0, 0), (5, 0, 0), (2, 2, 2)) == pytest.approx(4.0)
    assert ray_box_t((0, 0, 0), (-1, 0, 0), (5, 0, 0), (2, 2, 2)) is None
    assert ray_box_t((5, 0, 0), (1, 0, 0), (5, 0, 0), (2, 2, 2)) == 0.0  # starts inside


def test_click_on_free_floor_gives_pose_facing_along_the_ray():
    desc = _room_with_wall_and_table()
    pick = goal_from_click((2.0, 1.0, 3.0), (0.0, 1.0, -2.0), desc, _free)  # lands at (2, 2.5)
    assert isinstance(pick, GoalPick)
    x, y, yaw = pick.pose
    assert (x, y) == pytest.approx((2.0, 2.5))
    assert yaw == pytest.approx(math.pi / 2)  # looking north, like the user
    # a non-obstacle box (the lamp) in the way does not block the click
    assert isinstance(goal_from_click((2.0, 2.0, 3.0), (0.01, 0.0, -1.0), desc, _free), GoalPick)


def test_click_on_wall_and_furniture_refused():
    desc = _room_with_wall_and_table()
    r = goal_from_click((2.0, 2.0, 2.0), (1.0, 0.0, -0.2), desc, _free)  # hits the wall at x = 3.95, z = 1.6
    assert isinstance(r, GoalRefusal) and "hit a wall" in r.message
    r = goal_from_click((1.0, 1.0, 3.0), (0.0, 0.0, -1.0), desc, _free)  # straight down onto the table
    assert isinstance(r, GoalRefusal) and "furniture (table)" in r.message


def test_click_outside_or_where_robot_does_not_fit_refused():
    desc = _room_with_wall_and_table()
    r = goal_from_click((-2.0, 2.0, 2.0), (0.0, 0.0, -1.0), desc, _free)
    assert isinstance(r, GoalRefusal) and "outside the apartment" in r.message
    r = goal_from_click((0.2, 3.0, 2.0), (0.0, 0.0, -1.0), desc, _free)  # floor, but too close to the wall
    assert isinstance(r, GoalRefusal) and "does not fit" in r.message and r.point == pytest.approx((0.2, 3.0))
    r = goal_from_click((2.0, 2.0, 2.0), (0.0, 0.0, 0.0), desc, _free)
    assert isinstance(r, GoalRefusal) and "no direction" in r.message
