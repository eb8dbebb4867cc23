import numpy as np
import pytest
from pignav_demo.diagnose import goal_sensitivity

from pignav_sdk import PigNavConfig, Policy


def test_goal_sensitivity_reports_every_output():
    policy = Policy.from_config(PigNavConfig(size="custom", width=32, depth=1, num_heads=2, image_size=32,
                                             patch_size=8, head_hidden=32), seed=0)
    res = goal_sensitivity(policy, scene=0, n=4, image_size=32)
    for key in ("goal_varies", "obs_varies"):
        assert set(res[key]) == {"relative_pose_x_m", "relative_pose_y_m", "waypoint5_y_m", "distance_m"}
        assert all(v >= 0 for v in res[key].values())
    # a random-init model still reacts to its inputs a little: the spread is not exactly zero
    assert res["obs_varies"]["relative_pose_x_m"] > 0


def test_steering_agreement_compares_with_the_expert():
    from pignav_demo.diagnose import steering_agreement

    policy = Policy.from_config(PigNavConfig(size="custom", width=32, depth=1, num_heads=2, image_size=32,
                                             patch_size=8, head_hidden=32), seed=0)
    res = steering_agreement(policy, scene=0, n=6, image_size=32)
    assert res["pairs"] == 6 and 0 <= res["within_30deg"] <= 1
    assert 0 <= res["median_error_deg"] <= 180 and 0 <= res["straight_ahead_median_error_deg"] <= 180
    # starts face the first leg within +-90 deg: the expert must turn for most pairs
    assert res["straight_ahead_median_error_deg"] > 10
    # the in-view split: a part of the same pairs; with a 170 deg camera at least as many are in view
    assert 0 <= res["in_view_pairs"] <= 6
    from pignav_demo.robot import CameraConfig

    wide = steering_agreement(policy, scene=0, n=6, image_size=32, camera=CameraConfig(image_size=32, hfov_deg=170))
    assert wide["in_view_pairs"] >= res["in_view_pairs"] and wide["straight_ahead_median_error_deg"] == (
        res["straight_ahead_median_error_deg"])  # the same pairs, seen wider
    assert wide["in_view_pairs"] >= 1 and 0 <= wide["in_view_median_error_deg"] <= 180


def test_a_waypoints_only_checkpoint_is_diagnosed_too():
    from pignav_demo.diagnose import steering_agreement

    policy = Policy.from_config(PigNavConfig(size="custom", width=32, depth=1, num_heads=2, image_size=32,
                                             patch_size=8, head_hidden=32, heads=("waypoints",)), seed=0)
    assert set(goal_sensitivity(policy, scene=0, n=3, image_size=32)["goal_varies"]) == {"waypoint5_y_m"}
    res = steering_agreement(policy, scene=0, n=3, image_size=32)
    assert res["relative_pose_bearing_median_error_deg"] is None and 0 <= res["median_error_deg"] <= 180


class _Straight:
    """Always 10 waypoints straight ahead, 0.25 m apart: drives into the first wall and stays pinned there."""

    def step(self, obs, goal):
        from types import SimpleNamespace

        import numpy as np

        wps = np.zeros((10, 3))
        wps[:, 0] = 0.25 * np.arange(1, 11)
        return SimpleNamespace(waypoints=wps)


def test_pinned_states_find_the_wall_the_robot_is_pressed_against():
    from pignav_demo.diagnose import pinned_states

    res = pinned_states(_Straight(), scene=0, level="easy", episodes=3, image_size=32)
    assert res["pinned_steps"] > 10 and res["episodes_with_pinned_steps"] >= 1
    shares = res["wall_direction_share"]
    assert abs(sum(shares.values()) - 1) < 1e-9
    # a robot driving straight ahead can only be blocked by something in front of its side line...
    assert shares["behind >=120"] == 0
    # ...toward which its (straight) move points
    assert res["angle_policy_to_wall_deg_median"] < 90 and res["policy_move_deg_median_abs"] < 1e-6
    assert 0 <= res["wall_in_camera_view_share"] <= 1 and res["camera_half_fov_deg"] == 45


def test_frozen_failures_counts_robots_that_ended_still(tmp_path):
    import json

    from pignav_demo.diagnose import frozen_failures, main

    still = [[1.0, 2.0, 0.5]] * 60
    moving = [[0.01 * i, 0.0, 0.0] for i in range(60)]  # 0.39 m over the last 40 steps: stuck, not frozen
    driving = [[0.1 * i, 0.0, 0.0] for i in range(60)]
    eps = [{"level": "easy", "success": False, "trajectory": still},
           {"level": "easy", "success": False, "trajectory": moving},
           {"level": "easy", "success": False, "trajectory": driving},
           {"level": "easy", "success": True, "trajectory": still},
           {"level": "hard", "success": False, "trajectory": still[:10]}]  # too short to tell
    f = tmp_path / "eval.json"
    f.write_text(json.dumps({"episodes": eps}))
    assert frozen_failures(str(f)) == {"easy": {"episodes": 4, "failed": 3, "failed_frozen": 1, "failed_stuck": 2},
                                       "hard": {"episodes": 1, "failed": 1, "failed_frozen": 0, "failed_stuck": 0}}
    for ep, (length, hits) in zip(eps, [(0.5, 59), (0.6, 10), (5.9, 0), (3.0, 0), (0.1, 9)], strict=True):
        ep.update(path_length=length, collisions=hits, steps=len(ep["trajectory"]))
    f.write_text(json.dumps({"episodes": eps}))
    easy = frozen_failures(str(f))["easy"]
    assert easy["failed_driven_m_median"] == 0.6  # of the three failures
    assert easy["failed_blocked_share"] == round(69 / 180, 3)
    assert main(["--frozen", str(f)]) == 0
    import pytest

    with pytest.raises(SystemExit):
        main(["--frozen", str(tmp_path / "missing.json")])


def test_goal_node_errors_measure_goal_localisation(tmp_path):
    import json

    import pytest
    from pignav_demo.diagnose import goal_node_errors, main

    (tmp_path / "map").mkdir()
    nodes = [{"id": i, "pose": [float(i), 0.0, 0.0]} for i in range(5)]  # a chain along x, 1 m apart
    (tmp_path / "map" / "graph.json").write_text(json.dumps({"nodes": nodes}))
    eps = [{"level": "medium", "goal": [1.1, 0.0, 0.0], "success": True, "navigator": {"goal_node": 1}},   # 0.1 m
           {"level": "medium", "goal": [3.0, 0.0, 0.0], "success": False, "navigator": {"goal_node": 0}},  # 3 m
           {"level": "medium", "goal": [4.0, 0.2, 0.0], "success": False, "navigator": {"goal_node": 4}}]  # 0.2 m
    f = tmp_path / "eval.json"
    f.write_text(json.dumps({"config": {"map": {"path": str(tmp_path / "map")}}, "episodes": eps}))
    r = goal_node_errors(str(f))["medium"]
    assert r["episodes"] == 3 and r["goal_node_beyond_1.5m"] == 1
    assert r["goal_node_error_m_median"] == pytest.approx(0.2) and r["nearest_node_m_median"] == pytest.approx(0.1)
    assert r["sr_goal_node_within_1.5m"] == 0.5 and r["sr_goal_node_beyond_1.5m"] == 0.0
    assert [f["index"] for f in r["failures"]] == [1, 2]
    assert [f["goal_node_error_m"] for f in r["failures"]] == pytest.approx([3.0, 0.2])
    (tmp_path / "direct.json").write_text(json.dumps({"config": {}, "episodes": []}))
    with pytest.raises(SystemExit):  # a direct-mode eval has no map: a clear error, no traceback
        main(["--goal-nodes", str(tmp_path / "direct.json")])


@pytest.mark.slow
def test_map_scores_compare_one_direction_with_both(tmp_path):
    from pignav_demo.diagnose import map_scores, near_goal, route_stats

    policy = Policy.from_config(PigNavConfig(size="custom", width=32, depth=1, num_heads=2, image_size=32,
                                             patch_size=8, head_hidden=32), seed=0)
    res = map_scores(policy, scene=0, level="easy", episodes=2, image_size=32, states_per_episode=2,
                     map_dir=str(tmp_path))
    assert res["episodes"] == 2 and res["robot"]["states"] == 4 and res["map_nodes"] > 50
    assert (tmp_path / next(p.name for p in tmp_path.iterdir()) / "graph.json").is_file()  # built and cached
    for part in ("goal", "robot"):
        for name, row in res[part].items():
            if isinstance(row, dict):
                assert row["median_m"] >= 0 and 0 <= row["beyond_1.5m"] <= 1, (part, name)
    assert {"navigator_single_node", "navigator_consensus"} <= set(res["goal"])
    assert all(0 <= row["beyond_3m"] <= row["beyond_1.5m"] <= 1 for row in res["goal"].values())
    routes = route_stats(policy, scene=0, level="easy", episodes=2, image_size=32, map_dir=str(tmp_path))  # cached
    assert routes["episodes"] == 2 and routes["map_nodes"] == res["map_nodes"]
    rows = [v for v in routes.values() if isinstance(v, dict)]
    assert len(rows) == 3 and all(r["route_over_geodesic_median"] > 0.5 for r in rows)
    assert all(r["hops_facing_away"] is None or 0 <= r["hops_facing_away"] <= 1 for r in rows)
    near = near_goal(policy, scene=0, level="easy", episodes=2, image_size=32, distances=(0.5, 1.0))
    assert set(near["by_true_distance_m"]) == {"0.5", "1"}
    for row in near["by_true_distance_m"].values():
        assert row["states"] == 2 and row["predicted_median_m"] >= 0 and 0 <= row["share_predicted_below_0.25m"] <= 1
    far = res["far_goal_predicted_near"]
    assert 0 <= far["states_goal_beyond_4m"] <= res["robot"]["states"]


def test_failure_headings_measure_where_stuck_robots_face(tmp_path):
    import json

    from pignav_demo.diagnose import failure_headings
    from pignav_demo.scene import generate_scene

    corridor = generate_scene(0).description.rooms[0]
    assert corridor.kind == "corridor"
    y = (corridor.rect[1] + corridor.rect[3]) / 2
    x0, x1 = corridor.rect[0] + 1.5, corridor.rect[0] + 4.0  # a straight, free stretch of the corridor
    goal = [x1, y, 0.0]
    ten = np.radians(10)
    eps = [{"level": "easy", "success": False, "goal": goal, "trajectory": [[x0, y, 0.0]]},  # faces the goal
           {"level": "easy", "success": False, "goal": goal, "trajectory": [[x0, y, ten]]},  # 10 deg off
           {"level": "easy", "success": False, "goal": goal, "trajectory": [[x0, y, np.pi]]},  # faces away
           {"level": "easy", "success": True, "goal": goal, "trajectory": [[x1, y, 0.0]]},
           # in the corridor below the kitchen (its door is ~3 m east): the goal line goes north through the
           # wall, the route east along the corridor; one robot faces the wall, one the route
           {"level": "medium", "success": False, "goal": [7.0, 7.0, 0.0], "trajectory": [[7.0, 4.25, np.pi / 2]]},
           {"level": "medium", "success": False, "goal": [7.0, 7.0, 0.0], "trajectory": [[7.0, 4.25, 0.0]]}]
    f = tmp_path / "eval.json"
    f.write_text(json.dumps({"config": {"scene": 0}, "episodes": eps}))
    res = failure_headings(str(f))
    easy, medium = res["easy"], res["medium"]
    assert easy["failed"] == 3 and easy["apart"] == 0 and easy["unplanned"] == 0  # straight corridor: they agree
    assert easy["heading_off_goal_line_deg_median"] == pytest.approx(10, abs=1)  # median of 0, 10, 180
    assert easy["heading_off_route_deg_median"] == pytest.approx(10, abs=5)
    assert medium["apart"] == 2 and medium["apart_facing_goal_line"] == 1  # only the one facing the wall
    eps[0]["trajectory"] = []
    f.write_text(json.dumps({"config": {"scene": 0}, "episodes": eps}))
    with pytest.raises(ValueError, match="no trajectory"):
        failure_headings(str(f))


def test_paired_comparison_counts_gains_losses_and_the_sign_test(tmp_path):
    import json

    from pignav_demo.diagnose import main, paired_comparison

    def write(name, successes):
        eps = [{"level": lv, "index": i, "start": [float(i), 0.0, 0.0], "success": ok}
               for lv, oks in successes.items() for i, ok in enumerate(oks)]
        (tmp_path / name).write_text(json.dumps({"episodes": eps}))
        return str(tmp_path / name)

    base = write("a.json", {"easy": [True, False, False, False, True], "hard": [False, True]})
    other = write("b.json", {"easy": [True, True, True, True, False], "hard": [False, True]})
    res = paired_comparison(base, other)
    assert res["easy"] == {"episodes": 5, "base_success": 2, "other_success": 4, "gained": 3, "lost": 1,
                           "sign_test_p": 0.625}  # 2 * P(X >= 3), X ~ Bin(4, 1/2) = 2 * 5/16
    assert res["hard"]["gained"] == res["hard"]["lost"] == 0 and res["hard"]["sign_test_p"] == 1.0
    assert res["all"]["episodes"] == 7 and res["all"]["gained"] == 3
    # a shorter run of the same episodes compares on the episodes both hold
    prefix = write("c.json", {"easy": [True, True, True]})
    res = paired_comparison(base, prefix)
    assert set(res) == {"easy", "all"} and res["easy"]["episodes"] == 3
    assert (res["easy"]["gained"], res["easy"]["lost"]) == (2, 0)
    elsewhere = tmp_path / "d.json"  # same indices, other starts: another scene or seed
    elsewhere.write_text(json.dumps({"episodes": [{"level": "easy", "index": 0, "start": [9.0, 9.0, 0.0],
                                                   "success": True}]}))
    disjoint = write("e.json", {"medium": [True]})
    for bad in (str(elsewhere), disjoint):
        with pytest.raises(ValueError, match="same episodes"):
            paired_comparison(base, bad)
    with pytest.raises(SystemExit):  # the CLI turns it into a one-line usage error
        main(["--compare", base, disjoint])


def test_cli_n_zero_skips_the_goal_check_and_one_is_refused():
    import json
    import subprocess
    import sys

    bad = subprocess.run([sys.executable, "-m", "pignav_demo.diagnose", "--n", "1"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--n needs at least 2 poses" in bad.stderr.splitlines()[-1]
    ok = subprocess.run([sys.executable, "-m", "pignav_demo.diagnose", "--n", "0", "--pairs", "0"],
                        capture_output=True, text=True)  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout) == {"scene": 0}


def test_heading_errors_compare_the_second_waypoints_direction():
    from pignav_demo.diagnose import angle_diff_deg, heading_errors_deg, pose_along

    assert angle_diff_deg(np.array([170.0, -10.0]), np.array([-170.0, 350.0])).tolist() == pytest.approx([20, 0])
    wp = np.zeros((3, 4, 3))
    tgt = np.zeros((3, 4, 3))
    wp[:, 1, :2] = [[1, 0], [0, 1], [-1, 0.001]]        # 2nd waypoint: ahead, left, (just left of) behind
    tgt[:, 1, :2] = [[1, 1], [0, -1], [-1, -0.001]]     # 45 deg off, opposite, across the wrap at 180 deg
    wp[:, 0, :2] = tgt[:, 0, :2] = [5, 5]               # the 1st waypoint is not what is compared
    assert heading_errors_deg(wp, tgt) == pytest.approx([45, 180, 0.1146], abs=1e-3)
    pose = pose_along(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]), 3.0)  # 1 m up the second leg, facing it
    assert pose == pytest.approx([2.0, 1.0, np.pi / 2])


def test_goal_in_view_splits_the_episodes_by_what_the_start_sees(tmp_path):
    import json
    import math

    from pignav_demo.diagnose import goal_in_view
    from pignav_demo.scene import generate_scene

    grid = generate_scene(0).occupancy()
    r, c = np.unravel_index(int(np.argmax(grid.clearance)), grid.shape)  # the roomiest free cell: 1 m around is free
    x, y = (float(v) for v in grid.cell_to_world(r, c))
    assert grid.clearance[r, c] > 1.2
    wall = np.argwhere(grid.occupied)[0]  # a goal beyond an obstacle: straight ahead, but the line is blocked
    wx, wy = (float(v) for v in grid.cell_to_world(*wall))

    def ep(goal, success, yaw=0.0):
        return {"level": "easy", "start": [x, y, yaw], "goal": [*goal, 0.0], "success": success, "geodesic": 1.0}

    episodes = [ep((x + 0.8, y), True),  # ahead
                ep((x + 0.5, y + 0.5), False),  # 45 deg left: inside 120 deg, outside 60 deg
                ep((x - 0.8, y), True),  # behind
                ep((wx, wy), False, yaw=math.atan2(wy - y, wx - x))]  # faced, but something on the way
    data = {"config": {"scene": 0, "camera": {"hfov_deg": 120.0, "forward_m": -0.35, "height_m": 0.55}},
            "episodes": episodes}
    (tmp_path / "wide.json").write_text(json.dumps(data))
    assert goal_in_view(str(tmp_path / "wide.json"))["easy"] == {
        "episodes": 4, "in_view": 2, "in_view_solved": 1, "out_of_view": 2, "out_of_view_solved": 1}
    data["config"]["camera"]["hfov_deg"] = 60.0
    (tmp_path / "narrow.json").write_text(json.dumps(data))
    assert goal_in_view(str(tmp_path / "narrow.json"))["easy"]["in_view"] == 1
