import math
import threading

import numpy as np
import pytest

from pignav_sdk import (
    CommandWatchdog,
    ConfigError,
    InvalidInputError,
    StepOutput,
    VelocityCommand,
    WaypointController,
)


def step_output(waypoints, distance=5.0, stamp=100.0):
    """A StepOutput whose waypoints are `waypoints` (list of (x, y)); yaw 0."""
    wp = np.zeros((10, 3), np.float32)
    wp[: len(waypoints), :2] = waypoints
    wp[len(waypoints) :, :2] = waypoints[-1]
    return StepOutput(wp, np.zeros(3, np.float32), distance, wp.copy(), 0.25, stamp)


def test_straight_ahead_drives_straight_at_the_speed_limit():
    ctrl = WaypointController(waypoint_index=1, max_linear=0.5, lookahead_time=1.0)
    cmd = ctrl.command(step_output([(0.5, 0.0), (1.0, 0.0)]))
    assert isinstance(cmd, VelocityCommand)
    assert cmd.angular == pytest.approx(0.0, abs=1e-9)
    assert cmd.linear == pytest.approx(0.5)  # 1 m in 1 s would be 1 m/s: limited to 0.5
    slow = ctrl.command(step_output([(0.1, 0.0), (0.3, 0.0)]))
    assert slow.linear == pytest.approx(0.3)  # below the limit: distance / lookahead_time
    v, w = cmd  # unpacks as (linear, angular)
    assert (v, w) == (cmd.linear, cmd.angular) and cmd.stamp == 100.0


def test_pure_pursuit_curvature_and_sign():
    ctrl = WaypointController(waypoint_index=0, max_linear=1.0, max_angular=5.0)
    left = ctrl.command(step_output([(1.0, 0.5)]))
    L2 = 1.0**2 + 0.5**2
    assert left.angular > 0  # waypoint to the left: turn counter-clockwise
    assert left.linear == pytest.approx(1.0)  # sqrt(1.25) m / 1 s, limited to 1 m/s
    assert left.angular == pytest.approx(left.linear * 2 * 0.5 / L2)  # w = v * 2y / L^2
    right = ctrl.command(step_output([(1.0, -0.5)]))
    assert right.angular == pytest.approx(-left.angular) and right.linear == pytest.approx(left.linear)


def test_angular_limit_keeps_the_curvature():
    ctrl = WaypointController(waypoint_index=0, max_linear=1.0, max_angular=0.2)
    cmd = ctrl.command(step_output([(1.0, 0.5)]))
    assert abs(cmd.angular) == pytest.approx(0.2)
    assert cmd.angular / cmd.linear == pytest.approx(2 * 0.5 / 1.25)  # same arc, driven slower


@pytest.mark.parametrize("mode", ["pure_pursuit", "pd"])
def test_limits_are_respected(mode):
    ctrl = WaypointController(waypoint_index=0, max_linear=0.3, max_angular=0.4, mode=mode, kp=10.0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        cmd = ctrl.command(step_output([tuple(rng.uniform(-3, 3, 2))]))
        assert 0.0 <= cmd.linear <= 0.3 + 1e-9  # max_reverse = 0: never backwards
        assert abs(cmd.angular) <= 0.4 + 1e-9


def test_turn_in_place_when_the_waypoint_is_behind_or_far_to_the_side():
    ctrl = WaypointController(waypoint_index=0, max_angular=0.8)
    behind_left = ctrl.command(step_output([(-1.0, 0.2)]))
    assert behind_left.linear == 0.0 and behind_left.angular == pytest.approx(0.8)
    behind_right = ctrl.command(step_output([(-1.0, -0.2)]))
    assert behind_right.linear == 0.0 and behind_right.angular == pytest.approx(-0.8)
    side = ctrl.command(step_output([(0.2, 1.0)]))  # bearing 79 deg > rotate_threshold 60 deg
    assert side.linear == 0.0 and side.angular == pytest.approx(0.8)
    # Even with a threshold above 90 deg, a waypoint behind never leaves the robot standing still.
    wide = WaypointController(waypoint_index=0, rotate_threshold=math.pi)
    cmd = wide.command(step_output([(-1.0, 0.3)]))
    assert cmd.linear == 0.0 and cmd.angular > 0


def test_reverse_when_allowed():
    ctrl = WaypointController(waypoint_index=0, max_linear=0.5, max_reverse=0.2)
    cmd = ctrl.command(step_output([(-1.0, 0.0)]))
    assert cmd.linear == pytest.approx(-0.2) and cmd.angular == pytest.approx(0.0, abs=1e-9)


def test_stop_distance():
    ctrl = WaypointController(stop_distance=0.3)
    assert tuple(ctrl.command(step_output([(1.0, 0.2)], distance=0.29))) == (0.0, 0.0)
    assert ctrl.command(step_output([(1.0, 0.2)], distance=0.31)).linear > 0
    no_head = step_output([(1.0, 0.2)], distance=None)  # waypoint-only checkpoints: ignored
    assert ctrl.command(no_head).linear > 0
    assert WaypointController().command(step_output([(1.0, 0.2)], distance=0.0)).linear > 0  # default: off


def test_waypoint_at_the_robot_gives_zero():
    assert tuple(WaypointController(waypoint_index=0).command(step_output([(0.0, 0.0)]))) == (0.0, 0.0)


def test_pd_mode():
    ctrl = WaypointController(waypoint_index=0, mode="pd", kp=1.5, kd=0.1, max_angular=10.0)
    first = ctrl.command(step_output([(1.0, 0.5)], stamp=10.0))
    bearing = math.atan2(0.5, 1.0)
    assert first.angular == pytest.approx(1.5 * bearing)  # no derivative on the first command
    second = ctrl.command(step_output([(1.0, 0.2)], stamp=10.5))
    b2 = math.atan2(0.2, 1.0)
    assert second.angular == pytest.approx(1.5 * b2 + 0.1 * (b2 - bearing) / 0.5)
    ctrl.reset()
    assert ctrl.command(step_output([(1.0, 0.2)], stamp=11.0)).angular == pytest.approx(1.5 * b2)
    straight = ctrl.command(step_output([(1.0, 0.0)], stamp=11.5))
    assert straight.linear == pytest.approx(0.5)


def test_waypoint_index_beyond_n_uses_the_last():
    wp = [(0.1 * (i + 1), 0.0) for i in range(10)]
    wp[-1] = (1.0, 0.4)
    out = step_output(wp)
    assert WaypointController(waypoint_index=20).command(out).angular > 0
    assert WaypointController(waypoint_index=0).command(out).angular == pytest.approx(0.0, abs=1e-9)


def test_batched_output_is_refused():
    out = step_output([(1.0, 0.0)])
    batched = StepOutput(out.waypoints[None], None, None, None, 0.25, 0.0)
    with pytest.raises(InvalidInputError, match=r"single-step StepOutput.*out\[i\]"):
        WaypointController().command(batched)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(mode="mpc"), "mode must be 'pure_pursuit' or 'pd'"),
        (dict(max_linear=0), "max_linear must be > 0"),
        (dict(max_angular=-1), "max_angular must be > 0"),
        (dict(max_reverse=-0.1), "max_reverse must be >= 0"),
        (dict(lookahead_time=0), "lookahead_time must be > 0"),
        (dict(waypoint_index=-1), "waypoint_index must be an integer >= 0"),
        (dict(rotate_threshold=0), "rotate_threshold must be in (0, pi]"),
        (dict(stop_distance=-1), "stop_distance must be None or >= 0"),
    ],
)
def test_controller_validation(kwargs, message):
    with pytest.raises(ConfigError) as info:
        WaypointController(**kwargs)
    assert message in str(info.value)


class FakeClock:
    def __init__(self, t=0.0):
        self.t = t

    def __call__(self):
        return self.t


def test_watchdog_returns_the_newest_command_then_zero_after_the_timeout():
    clock = FakeClock(100.0)
    dog = CommandWatchdog(timeout=0.5, clock=clock)
    assert dog.current() == (0.0, 0.0) and dog.is_stale()  # nothing received yet
    dog.update(VelocityCommand(0.4, 0.1, stamp=100.0))
    clock.t = 100.3
    assert dog.current() == (0.4, 0.1) and not dog.is_stale()
    dog.update(VelocityCommand(0.2, -0.3, stamp=100.2))  # newer
    dog.update(VelocityCommand(9.0, 9.0, stamp=100.1))  # arrives late, older: ignored
    assert dog.current() == (0.2, -0.3)
    clock.t = 100.7  # 0.5 s after the newest stamp: still fresh
    assert dog.current() == (0.2, -0.3)
    clock.t = 100.71
    assert dog.current() == (0.0, 0.0) and dog.is_stale()
    assert dog.current(now=100.5) == (0.2, -0.3)  # an explicit time overrides the clock
    dog.update(VelocityCommand(0.1, 0.0, stamp=100.71))
    assert dog.current() == (0.1, 0.0)


def test_watchdog_with_controller_output():
    clock = FakeClock(5.0)
    dog = CommandWatchdog(timeout=0.25, clock=clock)
    dog.update(WaypointController().command(step_output([(1.0, 0.0), (1.0, 0.0)], stamp=5.0)))
    assert dog.current()[0] > 0
    clock.t = 5.3
    assert dog.current() == (0.0, 0.0)


def test_watchdog_validation_and_threads():
    with pytest.raises(ConfigError, match="timeout must be > 0"):
        CommandWatchdog(timeout=0)
    clock = FakeClock(0.0)
    dog = CommandWatchdog(timeout=1.0, clock=clock)

    def writer(k):
        for i in range(200):
            dog.update(VelocityCommand(float(k), float(i), stamp=i * 1e-3))

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    v, w = dog.current()
    assert w == 199.0 and v in (0.0, 1.0, 2.0, 3.0)  # the newest stamp won
