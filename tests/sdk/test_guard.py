"""Guard: stop and slow-down zones from depth / scan, and the stuck-robot recovery state machine."""

import math

import numpy as np
import pytest

from pignav_sdk import ConfigError, Guard, GuardConfig, InvalidInputError, RangeScan, VelocityCommand
from pignav_sdk.guard import MODES, depth_to_points

DT = 0.1


def wall_depth(distance, h=48, w=64, camera_height=0.5, hfov=math.pi / 2):
    """Depth (metres along the optical axis) of a level camera facing a wall `distance` ahead over a floor."""
    fx = (w / 2) / math.tan(hfov / 2)
    down = (np.arange(h) - (h - 1) / 2) / fx  # ray slope below the horizon per row
    with np.errstate(divide="ignore"):
        floor = np.where(down > 0, camera_height / down, np.inf)
    return np.repeat(np.minimum(distance, floor)[:, None], w, axis=1).astype(np.float32)


def wall_scan(front=None, back=None, n=360):
    angles = np.linspace(-math.pi, math.pi, n, endpoint=False)
    ranges = np.full(n, np.inf)
    with np.errstate(divide="ignore"):
        if front is not None:
            fwd = np.cos(angles) > 0.2
            ranges[fwd] = front / np.cos(angles[fwd])
        if back is not None:
            bwd = np.cos(angles) < -0.2
            ranges[bwd] = back / -np.cos(angles[bwd])
    return RangeScan(angles=angles, ranges=ranges, range_max=8.0)


def cmd(v, w=0.0):
    return VelocityCommand(v, w, 0.0)


def test_depth_points_geometry():
    cfg = GuardConfig(camera_x=0.2, camera_height=0.5, depth_stride=1, min_obstacle_height=-10)
    depth = np.full((5, 64), np.nan, np.float32)
    depth[2, 31:33] = 2.0  # the two centre columns of the middle row
    depth[2, 63] = 1.0  # right edge: 45 degrees to the right (minus half a pixel)
    pts = depth_to_points(depth, cfg)
    assert len(pts) == 3
    np.testing.assert_allclose(pts[:2, 0], 2.2)
    np.testing.assert_allclose(pts[:2, 1], [2 / 32 * 0.5, -2 / 32 * 0.5], atol=1e-6)
    np.testing.assert_allclose(pts[2], [1.2, -31.5 / 32], atol=1e-6)
    floor_only = wall_depth(np.inf)
    assert len(depth_to_points(floor_only, GuardConfig())) == 0  # the floor is not an obstacle
    with pytest.raises(InvalidInputError, match=r"H x W array .* got shape \(4, 4, 3\)"):
        depth_to_points(np.zeros((4, 4, 3)), cfg)


def test_stops_before_a_wall_seen_by_depth():
    cfg = GuardConfig()
    guard = Guard(cfg)
    wall_x, x, modes = 2.5, 0.0, []
    for k in range(100):
        out = guard.filter(cmd(0.5, 0.1), depth=wall_depth(wall_x - x - cfg.camera_x), now=k * DT)
        modes.append(guard.state.mode)
        x += out.linear * DT
        assert x + cfg.front < wall_x  # never touches the wall
    gap = wall_x - x - cfg.front
    assert 0 < gap <= cfg.stop_margin + 1e-9
    assert guard.state.obstacle_distance == pytest.approx(gap, abs=1e-4)
    assert out.linear == 0.0 and out.angular == 0.1  # still free to turn away
    first = {m: modes.index(m) for m in ("drive", "slow", "stop")}
    assert first["drive"] < first["slow"] < first["stop"]
    assert set(modes[first["stop"] :]) == {"stop"}


def test_scan_zones_forward_and_reverse():
    guard = Guard(GuardConfig())
    assert guard.filter(cmd(0.3), scan=wall_scan(front=0.4), now=0).linear == 0.0
    assert guard.state.mode == "stop" and guard.state.obstacle_distance == pytest.approx(0.1)
    assert guard.state.linear_scale == 0.0
    slow = guard.filter(cmd(0.3, -0.2), scan=wall_scan(front=0.7), now=0.1)
    assert guard.state.mode == "slow" and slow.linear == pytest.approx(0.09) and slow.angular == -0.2
    assert guard.state.linear_scale == pytest.approx(0.3)
    assert guard.filter(cmd(0.3), scan=wall_scan(front=1.2), now=0.2).linear == 0.3
    assert guard.state.mode == "drive"
    # Reversing looks behind: the wall in front does not matter, one behind does.
    assert guard.filter(cmd(-0.2), scan=wall_scan(front=0.4), now=0.3).linear == -0.2
    assert guard.filter(cmd(-0.2), scan=wall_scan(front=0.4, back=0.35), now=0.4).linear == 0.0
    assert "behind" in guard.state.reason
    # Turning in place is never blocked.
    assert tuple(guard.filter(cmd(0.0, 0.5), scan=wall_scan(front=0.31), now=0.5)) == (0.0, 0.5)


def test_min_points_and_custom_polygon():
    one_point = RangeScan(angles=[0.0], ranges=[0.35])
    guard = Guard(GuardConfig(min_points=3))
    assert guard.filter(cmd(0.3), scan=one_point, now=0).linear == 0.3  # a lone return is noise
    tri = ((0.0, -0.3), (1.0, 0.0), (0.0, 0.3))
    guard = Guard(GuardConfig(min_points=1, stop_polygon=tri, slowdown_polygon=tri))
    assert guard.filter(cmd(0.3), scan=RangeScan(angles=[0.0], ranges=[0.9]), now=0).linear == 0.0
    assert guard.filter(cmd(0.3), scan=RangeScan(angles=[0.4], ranges=[0.9]), now=0).linear == 0.3  # outside
    assert guard.filter(cmd(-0.3), scan=RangeScan(angles=[math.pi], ranges=[0.9]), now=0).linear == 0.0  # mirrored


def simulate_stuck(guard, *, can_back_up=True, can_turn=True, seconds=20.0, use_pose=True):
    """A robot that cannot move forward (wedged), commanded forward; integrates what the guard sends."""
    pose = np.zeros(3)
    log = []
    for k in range(int(seconds / DT)):
        out = guard.filter(cmd(0.3), pose=pose if use_pose else None, remaining=None if use_pose else 5.0, now=k * DT)
        log.append((k * DT, guard.state.mode, out, pose.copy()))
        if out.linear < 0 and can_back_up:
            pose[:2] += out.linear * DT * np.array([math.cos(pose[2]), math.sin(pose[2])])
        if can_turn:
            pose[2] += out.angular * DT
    return log


def test_stuck_robot_backs_up_rotates_and_hands_back():
    cfg = GuardConfig()
    guard = Guard(cfg)
    log = simulate_stuck(guard, seconds=14.0)
    modes = [m for _, m, _, _ in log]
    t_backup = log[modes.index("backup")][0]
    t_rotate = log[modes.index("rotate")][0]
    t_back = next(t for t, m, _, _ in log if m == "drive" and t > t_rotate)
    assert t_backup == pytest.approx(cfg.stuck_time, abs=DT + 1e-9)
    assert t_rotate - t_backup == pytest.approx(cfg.backup_distance / cfg.backup_speed, abs=2 * DT)
    assert t_back - t_rotate == pytest.approx(cfg.rotate_angle / cfg.rotate_speed, abs=2 * DT)
    assert all(o.linear == -cfg.backup_speed and o.angular == 0 for _, m, o, _ in log if m == "backup")
    assert all(o.linear == 0 and abs(o.angular) == cfg.rotate_speed for _, m, o, _ in log if m == "rotate")
    _, _, out, pose = next(entry for entry in log if entry[0] == t_back)
    assert tuple(out) == (0.3, 0.0)  # handed back to the policy
    assert math.hypot(pose[0], pose[1]) == pytest.approx(cfg.backup_distance, abs=0.02)
    assert abs(pose[2]) == pytest.approx(cfg.rotate_angle, abs=0.07)
    states = [m for m in modes if m != "drive"]
    assert states == ["backup"] * states.count("backup") + ["rotate"] * states.count("rotate")  # one recovery
    assert guard.recoveries == 1


def test_stopped_at_a_wall_recovers_turning_toward_the_open_side():
    guard = Guard(GuardConfig())
    # A wall ahead and, closer, one on the right: after stopping, the robot backs up and turns left.
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = np.full(360, np.inf)
    ahead, right = np.abs(angles) < 0.6, (angles < -0.6) & (angles > -2.0)
    ranges[ahead] = 0.42 / np.cos(angles[ahead])
    ranges[right] = 0.5 / np.abs(np.sin(angles[right]))
    scan = RangeScan(angles=angles, ranges=ranges)
    pose, modes = np.zeros(3), []
    for k in range(120):
        out = guard.filter(cmd(0.3), scan=scan, pose=pose, now=k * DT)
        modes.append(guard.state.mode)
        pose[2] += out.angular * DT
        pose[:2] += out.linear * DT * np.array([math.cos(pose[2]), math.sin(pose[2])])
    assert modes[0] == "stop" and "backup" in modes and "rotate" in modes
    assert pose[2] == pytest.approx(GuardConfig().rotate_angle, abs=0.07)  # turned left, away from the wall
    assert guard.state.linear_scale is not None  # handed back to the policy (and the zones) afterwards


def test_a_stop_turns_toward_the_open_side_when_asked_to():
    # Pressed against a wall on the right, the policy still asks to drive straight on.
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = np.full(360, np.inf)
    right = (angles < -0.2) & (angles > -2.9)
    ranges[right] = 0.38 / np.abs(np.sin(angles[right]))
    scan = RangeScan(angles=angles, ranges=ranges)
    plain = Guard(GuardConfig(front=0.37, half_width=0.37, side_margin=0.1, stop_margin=0.3))
    assert plain.filter(cmd(0.5, 0.05), scan=scan, now=0.0).angular == 0.05  # default: the policy's own turn
    assert plain.state.mode == "stop"
    turning = Guard(GuardConfig(front=0.37, half_width=0.37, side_margin=0.1, stop_margin=0.3, stop_turn_speed=0.8))
    out = turning.filter(cmd(0.5, 0.05), scan=scan, now=0.0)
    assert turning.state.mode == "stop" and out.linear == 0.0
    assert out.angular == pytest.approx(0.8) and "turning left" in turning.state.reason  # away from the wall
    assert turning.filter(cmd(0.5, -1.0), scan=scan, now=0.1).angular == -1.0  # a turn of its own is kept
    with pytest.raises(ConfigError, match="stop_turn_speed"):
        GuardConfig(stop_turn_speed=-1.0)


def box_scan(x, y0, y1, n=720):
    """A scan of one straight edge x = `x` (robot frame) spanning y in [y0, y1]; nothing else in range."""
    ys = np.linspace(y0, y1, 40)
    angles = np.arctan2(ys, np.full_like(ys, x))
    return RangeScan(angles=angles, ranges=np.hypot(x, ys))


def test_a_stop_steers_to_the_nearest_clear_heading_when_asked_to():
    # An obstacle edge ahead and to the right (a door jamb): straight on is blocked, 30 deg left is clear.
    zone = dict(front=0.37, half_width=0.37, side_margin=0.1, stop_margin=0.3, slowdown_ratio=0.5)
    scan = box_scan(0.6, -0.47, -0.3)
    plain = Guard(GuardConfig(**zone))
    assert plain.filter(cmd(0.5), scan=scan, now=0.0).linear == 0.0 and plain.state.mode == "stop"
    assert plain.state.steer is None
    steering = Guard(GuardConfig(**zone, steer_angle=math.radians(45), steer_time=0.5))
    out = steering.filter(cmd(0.5), scan=scan, now=0.0)
    assert steering.state.mode == "steer" and "+30 deg" in steering.state.reason
    assert steering.state.mode in MODES  # the documented list of modes names every one the guard reports
    assert steering.state.steer == pytest.approx(math.radians(30))  # 15 deg is still blocked: the nearest clear
    assert out.linear == pytest.approx(0.25) and out.angular == pytest.approx(math.radians(30) / 0.5)
    assert steering.state.linear_scale == pytest.approx(0.5)
    # The same edge on the left: steer right.
    steering.filter(cmd(0.5), scan=box_scan(0.6, 0.3, 0.47), now=0.1)
    assert steering.state.steer == pytest.approx(-math.radians(30))
    # A wall across the whole way ahead: no heading within 45 deg is clear, so it stops.
    out = steering.filter(cmd(0.5), scan=box_scan(0.5, -2.0, 2.0), now=0.2)
    assert steering.state.mode == "stop" and out.linear == 0.0 and steering.state.steer is None
    # A jamb seen by a depth camera alone: the turned zones are partly out of its view, so it stops; the same
    # points as a scan steer.
    cfg = GuardConfig(**zone, steer_angle=math.radians(45))
    depth = wall_depth(0.55)
    depth[:, : 2 * depth.shape[1] // 3] = np.inf  # only the right third of the view holds the jamb
    pts = depth_to_points(depth, cfg)
    as_scan = RangeScan(angles=np.arctan2(pts[:, 1], pts[:, 0]), ranges=np.hypot(pts[:, 0], pts[:, 1]))
    depth_only, scanned = Guard(cfg), Guard(cfg)
    depth_only.filter(cmd(0.5), depth=depth, now=0.0)
    scanned.filter(cmd(0.5), scan=as_scan, now=0.0)
    assert depth_only.state.mode == "stop" and depth_only.state.steer is None
    assert scanned.state.mode == "steer" and scanned.state.steer > 0
    with pytest.raises(ConfigError, match="steer_angle"):
        GuardConfig(steer_angle=math.pi / 2)
    with pytest.raises(ConfigError, match="steer_step"):
        GuardConfig(steer_step=0.0)
    full = Guard(GuardConfig(**zone, steer_angle=math.radians(45), steer_ratio=1.0))  # steer at full speed
    assert full.filter(cmd(0.5), scan=scan, now=0.0).linear == pytest.approx(0.5) and full.state.mode == "steer"
    with pytest.raises(ConfigError, match="steer_ratio"):
        GuardConfig(steer_ratio=0.0)


def test_recovery_from_a_progress_signal_runs_on_time():
    cfg = GuardConfig()
    log = simulate_stuck(Guard(cfg), use_pose=False, seconds=12.0)
    modes = [m for _, m, _, _ in log]
    assert modes.count("backup") == pytest.approx(cfg.backup_distance / cfg.backup_speed / DT, abs=1)
    assert modes.count("rotate") == pytest.approx(cfg.rotate_angle / cfg.rotate_speed / DT, abs=1)
    assert modes[-1] == "drive"


def test_gives_up_after_max_recoveries_until_reset():
    guard = Guard(GuardConfig(max_recoveries=2))
    log = simulate_stuck(guard, can_back_up=False, can_turn=False, seconds=60.0)
    assert log[-1][1] == "failed" and tuple(log[-1][2]) == (0.0, 0.0)
    assert "gave up after 2 recoveries" in guard.state.reason
    guard.reset()
    assert tuple(guard.filter(cmd(0.3), pose=(0, 0, 0), now=100.0)) == (0.3, 0.0)


def test_no_recovery_when_the_policy_asks_to_stand_still_or_the_robot_moves():
    guard = Guard()
    for k in range(200):  # arrived: the policy commands zero, the robot stands
        guard.filter(cmd(0.0), pose=(1.0, 2.0, 0.0), now=k * DT)
        assert guard.state.mode == "drive"
    guard = Guard()
    for k in range(200):  # driving along normally
        guard.filter(cmd(0.3), pose=(0.3 * k * DT, 0.0, 0.0), now=k * DT)
        assert guard.state.mode == "drive"
    guard = Guard()  # RGB only, no pose, no progress signal: passes through
    assert all(guard.filter(cmd(0.3), now=k * DT).linear == 0.3 for k in range(200))


def test_config_validation_says_the_rule():
    with pytest.raises(ConfigError, match="slow-down zone contains the stop zone"):
        GuardConfig(stop_margin=0.5, slowdown_margin=0.2)
    with pytest.raises(ConfigError, match=r"hfov must be in \(0, pi\) radians"):
        GuardConfig(hfov=90)
    with pytest.raises(ConfigError, match="stop_polygon"):
        GuardConfig(stop_polygon=((0, 0), (1, 0)))
    with pytest.raises(ConfigError, match="slowdown_ratio"):
        GuardConfig(slowdown_ratio=0.0)
    with pytest.raises(InvalidInputError, match="same length"):
        RangeScan(angles=[0.0, 1.0], ranges=[1.0])
    with pytest.raises(InvalidInputError, match="VelocityCommand"):
        Guard().filter((0.3, 0.0))
