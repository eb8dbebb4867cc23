"""pignav_sdk.viz_meshcat: what a StepOutput turns into in a meshcat scene.

meshcat's Visualizer normally talks to a meshcat-server over ZMQ; any object with ``send(command)`` can stand
in for the window, so these tests record the commands instead (no server, no ports).
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

meshcat = pytest.importorskip("meshcat")

from pignav_sdk import StepOutput  # noqa: E402
from pignav_sdk.viz_meshcat import draw_step_output, pose_matrix  # noqa: E402


class RecordingWindow:
    def __init__(self):
        self.commands = []

    def send(self, command):
        self.commands.append(command.lower())


def _vis():
    w = RecordingWindow()
    return meshcat.Visualizer(window=w), w


def _output(with_extras=True) -> StepOutput:
    wps = np.stack([0.25 * np.arange(1, 11), 0.05 * np.arange(1, 11), np.full(10, 0.1)], 1).astype(np.float32)
    gp = np.stack([0.5 * np.arange(1, 11), np.zeros(10), np.zeros(10)], 1).astype(np.float32)
    rel = np.array([5.0, 0.0, 0.3], np.float32)
    return StepOutput(wps, rel if with_extras else None, 5.0 if with_extras else None,
                      gp if with_extras else None, 0.25, 0.0)


def _find(commands, kind, path):
    hits = [c for c in commands if c["type"] == kind and c["path"] == path]
    assert hits, f"no {kind} at {path}; got {[(c['type'], c['path']) for c in commands]}"
    return hits[-1]


def _positions(cmd) -> np.ndarray:
    """(N, 3) float32 positions of a Points / LineSegments object command."""
    geom = cmd["object"]["geometries"][0]
    packed = geom["data"]["attributes"]["position"]
    arr = np.frombuffer(packed["array"].data, dtype=np.float32)
    return arr.reshape(-1, packed["itemSize"])


def test_pose_matrix():
    T = pose_matrix((1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(T @ [1, 0, 0, 1], [1.0, 3.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_array_equal(pose_matrix(np.eye(4)), np.eye(4))
    with pytest.raises(ValueError, match="robot_pose must be"):
        pose_matrix((1.0, 2.0))


def test_draw_step_output_draws_waypoints_global_path_and_goal_in_the_robot_frame():
    vis, w = _vis()
    out = _output()
    draw_step_output(vis["pignav"], out, robot_pose=(1.0, 2.0, 0.5))
    T = _find(w.commands, "set_transform", "/meshcat/pignav")
    np.testing.assert_allclose(np.asarray(T["matrix"]).reshape(4, 4).T, pose_matrix((1.0, 2.0, 0.5)), atol=1e-6)
    pts = _positions(_find(w.commands, "set_object", "/meshcat/pignav/waypoints/points"))
    np.testing.assert_allclose(pts[:, :2], out.waypoints[:, :2], atol=1e-6)  # robot frame, metres
    line = _positions(_find(w.commands, "set_object", "/meshcat/pignav/waypoints/line"))
    np.testing.assert_allclose(line[0, :2], [0.0, 0.0])  # starts at the robot
    assert len(line) == 2 * 10  # 10 segments
    gp = _positions(_find(w.commands, "set_object", "/meshcat/pignav/global_path/line"))
    np.testing.assert_allclose(gp[-1, :2], out.global_path[-1, :2], atol=1e-6)
    disc = _find(w.commands, "set_transform", "/meshcat/pignav/relative_pose/disc")
    np.testing.assert_allclose(np.asarray(disc["matrix"]).reshape(4, 4).T[:2, 3], [5.0, 0.0], atol=1e-6)


def test_draw_step_output_without_optional_heads_deletes_stale_drawings():
    vis, w = _vis()
    draw_step_output(vis["p"], _output(with_extras=False))
    assert any(c["type"] == "delete" and c["path"] == "/meshcat/p/global_path" for c in w.commands)
    assert any(c["type"] == "delete" and c["path"] == "/meshcat/p/relative_pose" for c in w.commands)
    assert not any(c["type"] == "set_transform" and c["path"] == "/meshcat/p" for c in w.commands)


def test_batched_output_is_refused_with_a_hint():
    vis, _ = _vis()
    out = _output()
    batched = StepOutput(out.waypoints[None], None, None, None, 0.25, 0.0)
    with pytest.raises(ValueError, match=r"index a batched output first"):
        draw_step_output(vis["p"], batched)


def test_missing_meshcat_gives_a_clear_error(monkeypatch):
    from pignav_sdk import viz_meshcat

    monkeypatch.setitem(sys.modules, "meshcat", None)
    monkeypatch.setitem(sys.modules, "meshcat.geometry", None)
    with pytest.raises(ImportError, match="pip install meshcat"):
        viz_meshcat.draw_waypoints(object(), np.zeros((10, 3)))
