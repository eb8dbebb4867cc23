"""The PyBullet world: rendering, goal images without the robot, collisions, depth and range scan."""

import numpy as np
import pytest
from pignav_demo.robot import CameraConfig, CollisionError, World, WorldError


@pytest.fixture(scope="module")
def world():
    w = World(0, image_size=64)
    yield w
    w.close()


def _corridor_pose(world):
    r = world.scene.description.rooms[0]
    assert r.kind == "corridor"
    return np.array([r.rect[0] + 1.5, (r.rect[1] + r.rect[3]) / 2, 0.0])


def test_render_shape_and_content(world):
    world.set_pose(_corridor_pose(world))
    img = world.render()
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert img.std() > 10  # textured, not a blank frame
    assert (img == 255).all(axis=2).mean() < 0.01  # nothing missing (TinyRenderer background is white)


def test_render_is_deterministic(world):
    pose = _corridor_pose(world)
    assert np.array_equal(world.render(pose), world.render(pose))


def test_goal_image_hides_robot(world):
    pose = _corridor_pose(world)
    # put the robot 1.4 m in front of the goal camera, where it would fill the view
    world.set_pose(pose + np.array([1.4, 0.0, 0.0]))
    with_robot = world._render(pose, hide_robot=False)
    goal = world.render_goal(pose)
    changed = np.abs(with_robot.astype(int) - goal.astype(int)).sum(axis=2) > 30
    assert changed.mean() > 0.02  # the robot is visible when it is not hidden
    world.set_pose(pose + np.array([6.0, 0.0, 0.0]))  # far away / elsewhere
    assert np.array_equal(goal, world.render_goal(pose))
    np.testing.assert_allclose(world.pose[:2], pose[:2] + [6.0, 0.0])  # the robot is put back


def test_cannot_pass_through_wall(world):
    d = world.scene.description
    corridor = d.rooms[0]
    # drive north out of the corridor at an x where the north wall has no doorway
    doors = [dr.rect for dr in d.doors]
    for x in np.arange(corridor.rect[0] + 0.8, corridor.rect[2] - 0.8, 0.1):
        y_wall = corridor.rect[3]
        ymid = (corridor.rect[1] + corridor.rect[3]) / 2
        no_door = not any(r[0] - 0.5 < x < r[2] + 0.5 and abs((r[1] + r[3]) / 2 - y_wall) < 0.1 for r in doors)
        if no_door and world.is_free(x, ymid) and world.is_free(x, ymid + 0.3):
            break
    start = np.array([x, ymid, np.pi / 2])
    world.set_pose(start)
    res = world.move_to((x, y_wall + 2.0, np.pi / 2))
    assert res.collided
    assert res.pose[1] < y_wall - world.robot_radius + 0.02
    assert world.is_free(*res.pose[:2])
    assert 0 < res.distance < 2.0
    # many small steps do not tunnel either
    for _ in range(30):
        world.move_relative(0.25, 0.0, 0.0)
    assert world.pose[1] < y_wall


def test_slide_goes_along_the_wall_stop_does_not(world):
    """The default rule stops a move into a wall; the diagnostic ``slide`` rule keeps the part of the move
    along the wall (and the target's heading), never entering it."""
    d = world.scene.description
    corridor = d.rooms[0]
    y_wall, ymid = corridor.rect[3], (corridor.rect[1] + corridor.rect[3]) / 2
    for x in np.arange(corridor.rect[0] + 0.8, corridor.rect[2] - 1.2, 0.1):
        if not world.is_free(x, ymid):
            continue
        world.set_pose((x, ymid, np.pi / 2))
        pressed = world.move_to((x, y_wall + 1.0, np.pi / 2))  # drive north until the wall stops the robot
        y = pressed.pose[1]
        if pressed.collided and all(world.is_free(x + dx, y) for dx in np.arange(0.0, 0.45, 0.05)):
            break  # a straight, free stretch of wall east of x
    start = world.pose
    target = (start[0] + 0.3, start[1] + 0.3, np.pi / 4)  # 45 degrees into the wall
    stopped = world.move_to(target)
    assert stopped.collided and stopped.distance < 0.02  # pressed against the wall: no progress
    np.testing.assert_allclose(stopped.pose[:2], start[:2], atol=0.02)
    world.set_pose(start)
    slid = world.move_to(target, slide=True)
    assert slid.collided  # still a blocked move
    assert 0.25 < slid.pose[0] - start[0] <= 0.3 + 1e-9  # the eastward part of the move, along the wall
    assert abs(slid.pose[1] - start[1]) < 0.03 and world.is_free(*slid.pose[:2])
    assert slid.pose[2] == pytest.approx(np.pi / 4)  # a circle turns freely
    assert slid.distance == pytest.approx(np.hypot(*(slid.pose[:2] - start[:2])), abs=0.03)


def test_free_move_and_set_pose_errors(world):
    pose = _corridor_pose(world)
    world.set_pose(pose)
    res = world.move_relative(0.5, 0.0, 0.3)
    assert not res.collided and res.distance == pytest.approx(0.5)
    np.testing.assert_allclose(res.pose, pose + [0.5, 0.0, 0.3], atol=1e-9)
    wall = next(b for b in world.scene.description.boxes if b.name == "wall")
    with pytest.raises(CollisionError):
        world.set_pose((wall.center[0], wall.center[1], 0.0))
    with pytest.raises(WorldError):
        world.set_pose((1.0, 2.0))


def test_depth_and_range_scan(world):
    pose = _corridor_pose(world)
    world.set_pose(pose)
    depth = world.render_depth()
    assert depth.shape == (64, 64) and depth.dtype == np.float32
    assert 0.05 < depth.min() and depth.max() < 31
    angles, ranges = world.range_scan(n_beams=72)
    assert angles.shape == ranges.shape == (72,)
    assert (ranges <= 8.0).all() and ranges.min() > world.robot_radius
    # the nearest hit agrees with the occupancy grid's clearance (the grid is conservative by a cell)
    assert ranges.min() == pytest.approx(world.clearance(*pose[:2]), abs=0.12)


def test_grid_scan_sees_what_the_motion_rule_collides_with(world):
    # Beside a prop's grid footprint (a square around its mesh): the grid scan's nearest return is the grid's
    # clearance, in the footprint's direction.
    pose = None
    for prop in world.scene.description.props:  # a free pose just west of a footprint, as close as it may be
        if prop.footprint is None or pose is not None:
            continue
        x0, y0, x1, y1 = prop.footprint
        for dx in np.linspace(0.38, 0.6, 12):
            cand = (x0 - dx, (y0 + y1) / 2, 0.0)
            if world.is_free(*cand[:2]):
                pose = cand
                break
    assert pose is not None
    world.set_pose(pose)
    angles, ranges = world.grid_scan(n_beams=360, max_range_m=4.0)
    assert angles.shape == ranges.shape == (360,) and (ranges <= 4.0).all()
    assert ranges.min() == pytest.approx(world.clearance(*pose[:2]), abs=0.05)
    nearest = angles[np.argmin(ranges)]
    assert abs(nearest) < 0.3  # the footprint is ahead (east) of the robot
    # a pose in the open corridor: the same agreement with the walls
    world.set_pose(_corridor_pose(world))
    assert world.grid_scan()[1].min() == pytest.approx(world.clearance(*_corridor_pose(world)[:2]), abs=0.05)


def test_two_worlds_coexist():
    with World(1, image_size=32) as a, World(2, image_size=32) as b:
        assert a.client_id != b.client_id
        assert a.scene.digest() != b.scene.digest()
        a.render()
        b.render()
    with pytest.raises(WorldError, match="closed"):
        a.render()


def test_bad_camera():
    with pytest.raises(WorldError, match="image_size"):
        CameraConfig(image_size=3)
