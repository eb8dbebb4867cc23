"""Does a checkpoint look at its goal image? An open-loop check in one scene.

    python -m pignav_demo.diagnose --model pignav-sim-apt0 --scene 0

Renders N random free poses, then scores (a) one observation against the N goal images and (b) the N
observations against one goal, each in a single ``step_batch`` call, and prints how much each output varies
(standard deviation over the batch). A policy that steers toward its goal must vary its *lateral* outputs with
the goal; one that learned only the average action ("straight ahead") varies the distance but not the sides.

It also measures **steering agreement** (``--pairs N``): from N random positions toward goals 1.5-8 m away by
the shortest path, posed as the benchmark poses its episodes (the start faces the path's first leg within
+-90 deg, the goal image faces along its last leg), the
angle between the model's first 0.5 m of waypoints and the A* expert's. Reported: the median angle error and
the share of pairs within 30 degrees, beside the same numbers for "always straight ahead", the baseline a
policy that ignores its goal gets. This is the open-loop number that predicts closed-loop success best. The same
two medians are given for the pairs whose goal the start sees (``in_view_*``: within the camera's field of view,
nothing on the straight line), the ones a policy that matches its two images can steer without a search.

``--pinned N`` (closed loop) runs the first N benchmark episodes of ``--level`` and looks at every *pinned* step:
a move blocked within its first centimetre, so neither pose nor frame changes. For each it reports where the
blocking wall is (the direction of steepest clearance decrease, robot frame, degrees: 0 ahead, +-90 beside),
whether that direction is inside the camera's field of view, and the angles between the policy's first waypoint,
the wall and the expert's first move from the same pose.

``--frozen EVAL_JSON`` (no model needed) counts, per level of a ``pignav-demo eval --json`` file, the failed
episodes whose robot ended *frozen*: the same pose for the last 40 steps.

``--in-view EVAL_JSON`` (no model needed) splits each level's episodes of an eval file by whether the goal is in the
camera's view at the start (within its field of view from the camera's mount, no wall or furniture on the straight
line) and counts the solved ones of each group: a policy that homes on what it sees but cannot search solves at
most the first.

``--goal-nodes EVAL_JSON`` (no model needed) takes a ``--mode topomap`` eval file and its cached map and reports how
far the node the navigator localised each goal image to lies from the true goal, and the success rate of the
episodes whose goal node is within / beyond 1.5 m of it.

``--map-scores N`` (open loop, with the scene's cached or newly built map) asks how well the distance head
localises, one direction against both: for the first N episodes of ``--level`` it localises each goal image in
the map (the node `set_goal` would pick, scoring node -> goal only, and the mean of both directions) and, at 4
states along each episode's shortest path (facing along it), the robot (the best node, observation -> node,
node -> observation, and the mean). Reported: median error and share beyond 1.5 m of each, beside the nearest
node facing within 45 degrees (the best a view can do), the goal node `TopoNavigator.set_goal` picks (the single
best node, ``goal_consensus=1``, and with neighbours' consensus, the default), and how often a goal more than 4 m
away by the path is predicted within 2.5 m (what ``NavigatorConfig.direct_map_distance`` guards against).
``--seed`` is the episode seed (the benchmark's is 0).

``--near-goal N`` (open loop) asks whether the policy knows when it has arrived: at 0.25, 0.5, ... 2 m before each
goal along the shortest path it reports the predicted distance to the goal image (mean of both directions) and
the first waypoint's length.

``--routes N`` (the map only, no policy step) measures the map's routes between the true nearest nodes of the first
N episodes' starts and goals: their length over the shortest path (median, 90th percentile) and the share of their
hops that head toward an image facing away from the direction of travel, for the tour and its loop closures alone,
with the odometry links, and with the navigator's ``reverse_penalty`` too.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np


def world_for(scene: int, policy, image_size: int, camera=None):
    """The world these checks render: through `camera` (a `CameraConfig`), else the camera `policy`'s checkpoint
    records (the standard robot camera when it records none), as `pignav-demo eval` renders it."""
    from .benchmark import policy_camera
    from .robot import World

    return World(scene, camera=camera if camera is not None else policy_camera(policy, image_size)[0])


def goal_sensitivity(policy, scene: int = 0, n: int = 24, seed: int = 0, image_size: int = 96,
                     camera=None) -> dict:
    """Standard deviations of the outputs when only the goal varies, and when only the observation varies."""
    from .expert import Planner

    rng = np.random.default_rng(seed)
    with world_for(scene, policy, image_size, camera) as world:
        planner = Planner(world.grid)
        poses = []
        while len(poses) < n:
            xy = planner.sample_free(rng)
            poses.append((float(xy[0]), float(xy[1]), float(rng.uniform(-np.pi, np.pi))))
        obs = [world.render(p) for p in poses]
        goals = [world.render_goal(p) for p in poses]

    def stats(out) -> dict:  # a checkpoint without some head (e.g. waypoints only) reports what it has
        res = {"waypoint5_y_m": float(out.waypoints[:, 4, 1].std())}
        if out.relative_pose is not None:
            res["relative_pose_x_m"] = float(out.relative_pose[:, 0].std())
            res["relative_pose_y_m"] = float(out.relative_pose[:, 1].std())
        if out.distance is not None:
            res["distance_m"] = float(np.std(out.distance))
        return res

    return {"scene": scene, "n": n, "seed": seed,
            "goal_varies": stats(policy.step_batch(obs[0], goals)),
            "obs_varies": stats(policy.step_batch(obs, goals[0]))}


def steering_agreement(policy, scene: int = 0, n: int = 64, seed: int = 0, image_size: int = 96,
                       lo: float = 1.5, hi: float = 8.0, camera=None) -> dict:
    """Model vs expert heading of the first 0.5 m, from random poses to random goals (see the module doc)."""
    import math

    from .benchmark import sample_range_episodes
    from .expert import Expert, Planner, world_to_robot
    from .robot import wrap_angle

    rng = np.random.default_rng(np.random.SeedSequence([seed, scene, 7]))
    with world_for(scene, policy, image_size, camera) as world:
        planner = Planner(world.grid)
        expert = Expert(planner, spacing=0.25)
        obs, goals, want, bearing, seen = [], [], [], [], []
        for ep in sample_range_episodes(planner, scene, lo, hi, n, rng, level="steering"):
            seen.append(goal_visible(world.grid, ep.start, ep.goal, world.camera.forward_m, world.camera.hfov_deg / 2))
            wp = expert.waypoints(ep.start, ep.goal[:2], n=2)
            want.append(math.atan2(wp[1, 1], wp[1, 0]))
            gx, gy = world_to_robot(ep.start, np.asarray(ep.goal)[None, :2])[0]
            bearing.append(math.atan2(gy, gx))
            obs.append(world.render(ep.start))
            goals.append(world.render_goal(ep.goal))
    out = policy.step_batch(obs, goals)
    got = np.arctan2(out.waypoints[:, 1, 1], out.waypoints[:, 1, 0])
    want, seen = np.asarray(want), np.asarray(seen, bool)
    err = np.degrees(np.abs(wrap_angle(got - want)))
    straight = np.degrees(np.abs(want))
    # does the model know where the goal is? its relative pose's bearing vs the true (straight-line) bearing
    err_b = np.full(len(bearing), np.nan)
    if out.relative_pose is not None:
        got_b = np.arctan2(out.relative_pose[:, 1], out.relative_pose[:, 0])
        err_b = np.degrees(np.abs(wrap_angle(got_b - np.asarray(bearing))))
    return {"scene": scene, "pairs": n, "seed": seed, "goal_range_m": [lo, hi],
            "median_error_deg": float(np.median(err)), "within_30deg": float(np.mean(err < 30)),
            "straight_ahead_median_error_deg": float(np.median(straight)),
            "straight_ahead_within_30deg": float(np.mean(straight < 30)),
            "relative_pose_bearing_median_error_deg": None if np.isnan(err_b).all() else float(np.median(err_b)),
            "goal_bearing_median_deg": float(np.median(np.degrees(np.abs(bearing)))),
            # the pairs whose goal the start sees (`goal_visible`): the ones an image-matching policy can steer
            "in_view_pairs": int(np.sum(seen)),
            "in_view_median_error_deg": float(np.median(err[seen])) if any(seen) else None,
            "in_view_straight_ahead_median_error_deg": float(np.median(straight[seen])) if any(seen) else None}


def angle_diff_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Absolute differences of angles given in degrees, wrapped into [0, 180]."""
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


def heading_errors_deg(waypoints, targets) -> np.ndarray:
    """Per sample, the angle (degrees) between the directions of the 2nd waypoint of `waypoints` and of `targets`
    (both (B, N, >=2), robot frame): the open-loop steering error the eval scripts under models/ compare."""
    wp, tgt = np.asarray(waypoints, np.float64), np.asarray(targets, np.float64)
    a = np.degrees(np.arctan2(wp[:, 1, 1], wp[:, 1, 0]))
    b = np.degrees(np.arctan2(tgt[:, 1, 1], tgt[:, 1, 0]))
    return angle_diff_deg(a, b)


def pinned_states(policy, scene: int = 0, level: str = "easy", episodes: int = 25, seed: int = 0,
                  image_size: int = 96, camera=None) -> dict:
    """Closed-loop look at the steps where the policy's move is blocked at once (see the module docstring)."""
    import math

    from .benchmark import EpisodeRunner, sample_episodes, waypoints_from
    from .expert import Expert, Planner, world_to_robot

    world = world_for(scene, policy, image_size, camera)
    try:
        planner = Planner(world.grid)
        expert = Expert(planner, spacing=0.25, n_waypoints=1)
        runner = EpisodeRunner(world, policy, planner=planner)
        rows, eps_pinned = [], set()
        for ep in sample_episodes(planner, scene, level, episodes, seed):
            runner.reset(ep)
            while not runner.done:
                pose = world.pose
                info = runner.step()
                if not (info["collided"] and info["moved"] < 0.01):
                    continue
                wp = waypoints_from(info["output"])[0]
                exp = world_to_robot(pose, expert.waypoints_world(pose, ep.goal[:2], n=1))[0]
                gx, gy = world.grid.clearance_gradient(pose[0], pose[1])  # world frame -> robot frame below
                cy, sy = math.cos(pose[2]), math.sin(pose[2])
                away = math.degrees(math.atan2(-sy * gx + cy * gy, cy * gx + sy * gy))
                rows.append((away + 180.0, math.degrees(math.atan2(wp[1], wp[0])),
                             math.degrees(math.atan2(exp[1], exp[0]))))
                eps_pinned.add(ep.index)
        half_fov, forward = world.camera.hfov_deg / 2, world.camera.forward_m
    finally:
        world.close()
    out = {"level": level, "episodes": episodes, "episodes_with_pinned_steps": len(eps_pinned),
           "pinned_steps": len(rows)}
    if not rows:
        return out
    wall, pol, exp = (np.asarray(c) for c in zip(*rows, strict=True))
    wall = (wall + 180.0) % 360.0 - 180.0
    aw = np.abs(wall)
    out.update({
        "wall_direction_share": {"ahead <30": float(np.mean(aw < 30)), "30-60": float(np.mean((aw >= 30) & (aw < 60))),
                                 "60-120 (beside)": float(np.mean((aw >= 60) & (aw < 120))),
                                 "behind >=120": float(np.mean(aw >= 120))},
        "wall_in_camera_view_share": float(np.mean(aw <= half_fov)),
        # the contact point itself (on the robot's outline, toward the wall) as the camera sees it from its mount
        "contact_in_camera_view_share": float(np.mean(contact_visible(np.radians(aw), forward, half_fov))),
        "camera_half_fov_deg": float(half_fov),
        "camera_forward_m": float(forward),
        "policy_move_deg_median_abs": float(np.median(np.abs(pol))),
        "angle_policy_to_wall_deg_median": float(np.median(angle_diff_deg(pol, wall))),
        "angle_expert_to_wall_deg_median": float(np.median(angle_diff_deg(exp, wall))),
        "angle_policy_to_expert_deg_median": float(np.median(angle_diff_deg(pol, exp))),
    })
    return out


def in_camera_view(x, y, forward_m: float, half_fov_deg: float) -> np.ndarray:
    """Whether a camera `forward_m` ahead of the robot's centre has the robot-frame points (x, y) (metres) in its
    horizontal view: ahead of the camera, within half its field of view (walls in between not considered)."""
    dx, dy = np.asarray(x, float) - forward_m, np.abs(np.asarray(y, float))
    return (dx > 0) & (np.degrees(np.arctan2(dy, dx)) < half_fov_deg)


def contact_visible(bearing: np.ndarray, forward_m: float, half_fov_deg: float) -> np.ndarray:
    """Whether a camera `forward_m` ahead of the robot's centre sees the point of the robot's outline at `bearing`
    (radians off the heading): the point lies ahead of the camera, within half its field of view."""
    from .scene import ROBOT_RADIUS

    return in_camera_view(ROBOT_RADIUS * np.cos(bearing), ROBOT_RADIUS * np.sin(bearing), forward_m, half_fov_deg)


def print_json(obj, path: str | None = None) -> None:
    """Prints ``obj`` as indented JSON and, given ``path``, writes the same text there (its folder made if missing):
    the output of this module's checks and of the probes under ``models/*/eval/``."""
    text = json.dumps(obj, indent=1)
    print(text)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")


def paired_comparison(base_json: str, other_json: str) -> dict:
    """Episode by episode, two `pignav-demo eval --json` files of the same episodes: per level (and ``all``) the
    successes of each, how many episodes only ``other`` solves (``gained``) and only ``base`` solves (``lost``),
    and the two-sided exact sign test on gained against lost (``sign_test_p``: how likely a split at least that
    uneven is if neither run were better).

    The episodes both files hold are compared (same level and index): the benchmark draws a level's episodes in
    sequence, so a run of ``--episodes 20`` holds the first 20 of a run of 50 with the same scene and seed, and
    the two compare on those 20 (``episodes`` says how many).

    Raises:
        ValueError: if the files share no episode, or an episode of the same level and index starts elsewhere
            (another scene or seed).
    """
    runs = [json.loads(open(f).read())["episodes"] for f in (base_json, other_json)]
    keyed = [{(ep["level"], ep["index"]): ep for ep in eps} for eps in runs]
    common = [k for k in keyed[0] if k in keyed[1]]
    if not common or any(not np.allclose(keyed[0][k]["start"], keyed[1][k]["start"]) for k in common):
        raise ValueError("the two files do not hold the same episodes (run both with the same --scene, --seed "
                         "and --level)")
    out: dict[str, dict] = {}
    for key in common:
        a, b = (bool(k[key]["success"]) for k in keyed)
        for name in (key[0], "all"):
            row = out.setdefault(name, {"episodes": 0, "base_success": 0, "other_success": 0, "gained": 0, "lost": 0})
            row["episodes"] += 1
            row["base_success"] += a
            row["other_success"] += b
            row["gained"] += b and not a
            row["lost"] += a and not b
    for row in out.values():
        n, k = row["gained"] + row["lost"], max(row["gained"], row["lost"])
        tail = sum(math.comb(n, i) for i in range(k, n + 1)) / 2**n if n else 1.0
        row["sign_test_p"] = round(min(1.0, 2 * tail), 3)
    return out


def frozen_failures(eval_json: str, last: int = 40, stuck_m: float = 0.5) -> dict:
    """Per level: episodes, failures, failures whose last `last` poses are all the same (``failed_frozen``) or
    whose last `last` positions are all within `stuck_m` of one another (``failed_stuck``: e.g. sliding to and
    fro in a corner);
    when the episodes carry them, the failures' median distance driven (m) and the share of their steps whose
    move was blocked."""
    data = json.loads(open(eval_json).read())
    out: dict[str, dict] = {}
    driven: dict[str, list] = {}
    blocked: dict[str, list] = {}
    for ep in data["episodes"]:
        row = out.setdefault(ep["level"], {"episodes": 0, "failed": 0, "failed_frozen": 0, "failed_stuck": 0})
        row["episodes"] += 1
        if ep["success"]:
            continue
        row["failed"] += 1
        tail = np.asarray(ep["trajectory"], np.float64)[-last:]
        row["failed_frozen"] += int(len(tail) == last and np.ptp(tail, axis=0).max() < 1e-6)
        apart = np.linalg.norm(tail[:, None, :2] - tail[None, :, :2], axis=-1).max() if len(tail) else 0.0
        row["failed_stuck"] += int(len(tail) == last and apart <= stuck_m)
        if "path_length" in ep and "collisions" in ep and "steps" in ep:
            driven.setdefault(ep["level"], []).append(ep["path_length"])
            blocked.setdefault(ep["level"], []).append((ep["collisions"], ep["steps"]))
    for level, row in out.items():
        if driven.get(level):
            row["failed_driven_m_median"] = round(float(np.median(driven[level])), 3)
            hits, steps = np.sum(blocked[level], axis=0)
            row["failed_blocked_share"] = round(float(hits / max(steps, 1)), 3)
    return out


def goal_visible(grid, start, goal, forward_m: float, half_fov_deg: float) -> bool:
    """Whether the goal position is in view from the pose ``start`` (x, y, yaw): in the view of a camera ``forward_m``
    ahead of the robot's centre (`in_camera_view`), and no occupied cell of ``grid`` (an `OccupancyGrid`: walls,
    furniture) on the straight line from the camera to it."""
    from .expert import world_to_robot

    x, y, yaw = (float(v) for v in start[:3])
    gx, gy = float(goal[0]), float(goal[1])
    rx, ry = world_to_robot((x, y, yaw), np.array([[gx, gy]]))[0]
    if not in_camera_view(rx, ry, forward_m, half_fov_deg):
        return False
    cx, cy = x + forward_m * math.cos(yaw), y + forward_m * math.sin(yaw)
    t = np.linspace(0.0, 1.0, max(2, int(math.hypot(gx - cx, gy - cy) / (grid.resolution / 2)) + 1))
    r, c = grid.world_to_cell(cx + t * (gx - cx), cy + t * (gy - cy))
    h, w = grid.shape
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    return bool(inside.all() and not grid.occupied[r, c].any())


def goal_in_view(eval_json: str) -> dict:
    """Per level of an eval file: how many episodes start with the goal *in view* (its position within the
    camera's horizontal field of view, seen from the camera's mount, with no wall or furniture footprint of the
    scene's occupancy grid on the straight line to it) and how many of those and of the others were solved. A
    policy that can only home on what it sees solves at most the first group; the second needs a search. The
    camera is the eval file's ``config["camera"]`` (older files: the standard robot camera)."""
    from .scene import generate_scene

    data = json.loads(open(eval_json).read())
    from .robot import CameraConfig

    cam = data.get("config", {}).get("camera") or {"hfov_deg": CameraConfig.hfov_deg,
                                                   "forward_m": CameraConfig.forward_m}
    hfov, fwd = float(cam["hfov_deg"]), float(cam["forward_m"])
    grid = generate_scene(int(data["config"]["scene"])).occupancy()
    out: dict[str, dict] = {}
    for ep in data["episodes"]:
        row = out.setdefault(ep["level"], {"episodes": 0, "in_view": 0, "in_view_solved": 0, "out_of_view": 0,
                                           "out_of_view_solved": 0})
        key = "in_view" if goal_visible(grid, ep["start"], ep["goal"], fwd, hfov / 2) else "out_of_view"
        row["episodes"] += 1
        row[key] += 1
        row[key + "_solved"] += int(bool(ep["success"]))
    out["camera"] = {"hfov_deg": hfov, "forward_m": fwd}
    return out


def failure_headings(eval_json: str, ahead_m: float = 1.0, apart_deg: float = 45.0) -> dict:
    """Per level, at the last pose of each failed episode of an eval file: how far the robot's heading is from
    the straight line to the goal and from its route (the shortest path's point `ahead_m` metres on), medians
    in degrees; and, where those two directions are more than `apart_deg` apart (a wall in between), how many
    robots face closer to the straight line (homing through the wall) than to the route."""
    import math

    from .expert import Planner, PlanningError
    from .robot import World, wrap_angle

    data = json.loads(open(eval_json).read())
    out: dict[str, dict] = {}
    angles: dict[str, list] = {}
    with World(data["config"]["scene"], image_size=16) as world:
        planner = Planner(world.grid)
        for ep in data["episodes"]:
            if ep["success"]:
                continue
            if not ep.get("trajectory"):
                raise ValueError(f"episode {ep.get('level')} {ep.get('index')} has no trajectory")
            x, y, yaw = ep["trajectory"][-1]
            goal = np.asarray(ep["goal"][:2], np.float64)
            row = out.setdefault(ep["level"], {"failed": 0, "unplanned": 0, "apart": 0, "apart_facing_goal_line": 0})
            row["failed"] += 1
            try:
                path = planner.shortest_path((x, y), goal)
            except PlanningError:
                row["unplanned"] += 1  # no route from where the robot ended: left out of the angles
                continue
            along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]
            ahead = path[min(int(np.searchsorted(along, ahead_m)), len(path) - 1)]
            to_goal = math.atan2(goal[1] - y, goal[0] - x)
            to_route = math.atan2(ahead[1] - y, ahead[0] - x)
            off_goal, off_route = (abs(math.degrees(float(wrap_angle(yaw - a)))) for a in (to_goal, to_route))
            angles.setdefault(ep["level"], []).append((off_goal, off_route))
            if abs(math.degrees(float(wrap_angle(to_goal - to_route)))) > apart_deg:
                row["apart"] += 1
                row["apart_facing_goal_line"] += int(off_goal < off_route)
    for level, row in out.items():
        if angles.get(level):
            a = np.asarray(angles[level])
            row["heading_off_goal_line_deg_median"] = round(float(np.median(a[:, 0])), 1)
            row["heading_off_route_deg_median"] = round(float(np.median(a[:, 1])), 1)
    return out


def goal_node_errors(eval_json: str, near: float = 1.5) -> dict:
    """Per level of a topomap eval: goal-node localisation error (m) and SR split at `near` metres, and each failed
    episode's goal-node error and final distance (``failures``)."""
    from pathlib import Path

    data = json.loads(open(eval_json).read())
    map_info = data.get("config", {}).get("map")
    if not map_info:
        raise ValueError("not a --mode topomap eval (no config.map)")
    graph = json.loads((Path(map_info["path"]) / "graph.json").read_text())
    poses = np.asarray([n["pose"] for n in graph["nodes"]], np.float64)
    out: dict[str, dict] = {}
    by_level: dict[str, list] = {}
    failures: dict[str, list] = {}
    for i, ep in enumerate(data["episodes"]):
        goal = np.asarray(ep["goal"][:2], np.float64)
        err = float(np.hypot(*(poses[ep["navigator"]["goal_node"], :2] - goal)))
        nearest = float(np.hypot(*(poses[:, :2] - goal).T).min())
        by_level.setdefault(ep["level"], []).append((err, nearest, bool(ep["success"])))
        if not ep["success"]:
            final = ep.get("final_distance")
            failures.setdefault(ep["level"], []).append(
                {"index": ep.get("index", i), "goal_node_error_m": round(err, 3),
                 "final_distance_m": None if final is None else round(float(final), 3)})
    for level, rows in by_level.items():
        err, nearest, ok = (np.asarray(c) for c in zip(*rows, strict=True))
        close = err <= near
        out[level] = {"episodes": len(rows), "goal_node_error_m_median": float(np.median(err)),
                      "nearest_node_m_median": float(np.median(nearest)),
                      f"goal_node_beyond_{near}m": int((~close).sum()),
                      f"sr_goal_node_within_{near}m": float(ok[close].mean()) if close.any() else None,
                      f"sr_goal_node_beyond_{near}m": float(ok[~close].mean()) if (~close).any() else None,
                      "failures": failures.get(level, [])}
    return out


def pose_along(path, at: float) -> np.ndarray:
    """``(x, y, yaw)`` at `at` metres along a polyline (N, 2), facing along it."""
    path = np.asarray(path, np.float64)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    k = min(max(int(np.searchsorted(along, at, side="right")) - 1, 0), len(seg) - 1)
    xy = path[k] + (path[k + 1] - path[k]) * ((at - along[k]) / max(seg[k], 1e-9))
    return np.array([*xy, np.arctan2(*(path[k + 1] - path[k])[::-1])])


def near_goal(policy, scene: int = 0, level: str = "hard", episodes: int = 50, seed: int = 0,
              image_size: int = 96, distances=(0.25, 0.5, 0.75, 1.0, 1.5, 2.0), camera=None) -> dict:
    """The last metres: at each of `distances` metres before each episode's goal along its shortest path (facing
    along it), the predicted distance to the goal image (both directions, as the navigator scores it) against the
    true remaining path, and how far the first waypoint steps. A policy that calls a goal 1 m away "reached"
    stops short of it: ``share_predicted_below_0.25m`` per true distance."""
    from .benchmark import sample_episodes
    from .expert import Planner

    world = world_for(scene, policy, image_size, camera)
    rows = []
    try:
        planner = Planner(world.grid)
        for ep in sample_episodes(planner, scene, level, episodes, seed):
            g = policy.prepare(world.render_goal(ep.goal))
            length = float(np.linalg.norm(np.diff(ep.shortest_path, axis=0), axis=1).sum())
            for d in distances:
                if d >= length:
                    continue
                pose = pose_along(ep.shortest_path, length - d)
                o = policy.prepare(world.render(tuple(pose)))
                out = policy.step_batch(o, g)
                back = float(policy.step_batch(g, o).distance[0])
                step = float(np.hypot(*np.asarray(out.waypoints)[0, 0, :2]))
                rows.append((d, (float(out.distance[0]) + back) / 2, step))
    finally:
        world.close()
    r = np.asarray(rows, np.float64)
    res: dict = {"scene": scene, "level": level, "episodes": episodes, "by_true_distance_m": {}}
    for d in distances:
        m = r[:, 0] == d
        if m.any():
            res["by_true_distance_m"][f"{d:g}"] = {
                "states": int(m.sum()), "predicted_median_m": round(float(np.median(r[m, 1])), 3),
                "share_predicted_below_0.25m": round(float(np.mean(r[m, 1] < 0.25)), 3),
                "first_waypoint_median_m": round(float(np.median(r[m, 2])), 3)}
    return res


def map_scores(policy, scene: int = 0, level: str = "hard", episodes: int = 50, seed: int = 0,
               image_size: int = 96, states_per_episode: int = 4, near: float = 1.5,
               map_dir: str | None = None, camera=None) -> dict:
    """Goal and robot localisation errors of the distance head in the scene's map (see the module docstring)."""
    from pignav_sdk import NavigatorConfig, TopoNavigator
    from pignav_sdk.topomap import model_inputs

    from .benchmark import sample_episodes
    from .expert import Planner
    from .explore import load_or_build_map

    world = world_for(scene, policy, image_size, camera)
    try:
        planner = Planner(world.grid)
        topomap, _, _ = load_or_build_map(world, policy, map_dir=map_dir, planner=planner)
        poses = np.asarray(topomap.poses, np.float64)
        nodes = model_inputs(policy, topomap.images)

        def both_ways(image) -> tuple[np.ndarray, np.ndarray]:  # (image -> nodes, nodes -> image) distances
            one = policy.prepare(image)
            fwd = [np.asarray(policy.step_batch(one, nodes[s : s + 64]).distance) for s in range(0, len(nodes), 64)]
            bwd = [np.asarray(policy.step_batch(nodes[s : s + 64], one).distance) for s in range(0, len(nodes), 64)]
            return np.concatenate(fwd), np.concatenate(bwd)

        def err(scores: np.ndarray, pose: np.ndarray) -> float:
            return float(np.hypot(*(poses[int(np.argmin(scores)), :2] - pose[:2])))

        def bound(pose: np.ndarray) -> float:  # the nearest node facing within 45 degrees
            facing = np.abs((poses[:, 2] - pose[2] + np.pi) % (2 * np.pi) - np.pi) < np.pi / 4
            d = np.hypot(*(poses[:, :2] - pose[:2]).T)
            return float(d[facing].min()) if facing.any() else float("inf")

        # the navigator's own goal localisation: the single best node, and with neighbours' consensus (default)
        single = TopoNavigator(policy, topomap, NavigatorConfig(goal_consensus=1))
        consensus = TopoNavigator(policy, topomap, NavigatorConfig())

        def nav_err(nav: TopoNavigator, image, pose: np.ndarray) -> float:
            return float(np.hypot(*(poses[nav.set_goal(image), :2] - pose[:2])))

        goal_rows, robot_rows, far = [], [], []
        for ep in sample_episodes(planner, scene, level, episodes, seed):
            goal = np.asarray(ep.goal, np.float64)
            g_img = world.render_goal(ep.goal)
            to_goal, from_goal = both_ways(g_img)  # goal -> nodes, nodes -> goal
            goal_rows.append((err(from_goal, goal), err((to_goal + from_goal) / 2, goal), bound(goal),
                              nav_err(single, g_img, goal), nav_err(consensus, g_img, goal)))
            g_one = policy.prepare(g_img)
            length = float(np.linalg.norm(np.diff(ep.shortest_path, axis=0), axis=1).sum())
            for f in (np.arange(states_per_episode) + 0.5) / states_per_episode:
                at = f * length
                pose = pose_along(ep.shortest_path, at)
                img = world.render(tuple(pose))
                fwd, bwd = both_ways(img)
                robot_rows.append((err(fwd, pose), err(bwd, pose), err((fwd + bwd) / 2, pose), bound(pose)))
                o = policy.prepare(img)
                pred = float(policy.step_batch(o, g_one).distance[0])
                back = float(policy.step_batch(g_one, o).distance[0])
                far.append((length - at, pred, (pred + back) / 2))
    finally:
        world.close()

    def stats(values) -> dict:
        v = np.asarray(values, np.float64)
        return {"median_m": round(float(np.median(v)), 3), f"beyond_{near}m": round(float(np.mean(v > near)), 3),
                "beyond_3m": round(float(np.mean(v > 3.0)), 3)}

    g, r, f = np.asarray(goal_rows), np.asarray(robot_rows), np.asarray(far)
    is_far = f[:, 0] > 4.0
    return {
        "scene": scene, "level": level, "episodes": len(g), "map_nodes": len(poses),
        "goal": {"node_to_goal": stats(g[:, 0]), "both_directions_mean": stats(g[:, 1]),
                 "nearest_node_facing_45deg": stats(g[:, 2]), "navigator_single_node": stats(g[:, 3]),
                 "navigator_consensus": stats(g[:, 4])},
        "robot": {"states": len(r), "obs_to_node": stats(r[:, 0]), "node_to_obs": stats(r[:, 1]),
                  "both_directions_mean": stats(r[:, 2]), "nearest_node_facing_45deg": stats(r[:, 3])},
        "far_goal_predicted_near": {
            "states_goal_beyond_4m": int(is_far.sum()),
            "share_predicted_within_2.5m_obs_to_goal": round(float(np.mean(f[is_far, 1] < 2.5)), 3)
            if is_far.any() else None,
            "share_predicted_within_2.5m_both_directions": round(float(np.mean(f[is_far, 2] < 2.5)), 3)
            if is_far.any() else None,
        },
    }


def route_stats(policy, scene: int = 0, level: str = "hard", episodes: int = 50, seed: int = 0,
                image_size: int = 96, map_dir: str | None = None, camera=None) -> dict:
    """How long the map's routes are against the shortest path, and how many of their hops head toward an image
    facing away, from the true nearest nodes (position, and heading at 0.3 m per radian) of each episode's start
    and goal: the tour and its loop closures alone, with the odometry links, and with the navigator's
    ``reverse_penalty`` as well. No policy step: only the map (cached, or built with ``policy``)."""
    from .benchmark import sample_episodes
    from .expert import Planner
    from .explore import load_or_build_map
    from .navstack import navigator_config

    world = world_for(scene, policy, image_size, camera)
    try:
        planner = Planner(world.grid)
        topomap, _, _ = load_or_build_map(world, policy, map_dir=map_dir, planner=planner)
        eps = sample_episodes(planner, scene, level, episodes, seed)
    finally:
        world.close()
    P = np.asarray(topomap.poses, np.float64)
    links = [(e.a, e.b) for e in topomap.edges if e.kind == "closure" and e.evidence.get("rule") == "odometry"]
    penalty = navigator_config().reverse_penalty
    variants = {"tour_and_closures": (links, 1.0), "with_links": ((), 1.0),
                f"with_links_reverse_penalty_{penalty:g}": ((), penalty)}

    def nearest(pose) -> int:
        d = np.hypot(*(P[:, :2] - np.asarray(pose[:2])).T)
        return int(np.argmin(d + 0.3 * np.abs(np.remainder(P[:, 2] - pose[2] + np.pi, 2 * np.pi) - np.pi)))

    out: dict = {"scene": scene, "level": level, "episodes": len(eps), "map_nodes": len(topomap),
                 "odometry_links": len(links)}
    for name, (blocked, pen) in variants.items():
        ratios, away = [], []
        for ep in eps:
            s, g = nearest(ep.start), nearest(ep.goal)
            _, nxt, metres = topomap.routes_to(g, blocked=blocked, reverse_penalty=pen)
            if not np.isfinite(metres[s]):
                ratios.append(np.inf)
                continue
            path = [s]
            while path[-1] != g:
                path.append(int(nxt[path[-1]]))
            ends = np.hypot(*(P[s, :2] - np.asarray(ep.start[:2]))) + np.hypot(*(P[g, :2] - np.asarray(ep.goal[:2])))
            ratios.append((metres[s] + ends) / ep.geodesic)
            away.extend(topomap.hop_faces_away(a, b) for a, b in zip(path[:-1], path[1:], strict=True))
        r = np.asarray(ratios)
        out[name] = {"route_over_geodesic_median": round(float(np.median(r)), 3),
                     "route_over_geodesic_p90": round(float(np.percentile(r, 90)), 3),
                     "hops_facing_away": round(float(np.mean(away)), 3) if away else None}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0", help="bundled checkpoint name or directory")
    ap.add_argument("--scene", type=int, default=0, help="scene seed (default 0)")
    ap.add_argument("--n", type=int, default=24,
                    help="random poses for the goal-sensitivity check (default 24; at least 2, or 0: skip it)")
    ap.add_argument("--seed", type=int, default=0,
                    help="pose sampling seed (default 0); with --map-scores, the episode seed")
    ap.add_argument("--pairs", type=int, default=64,
                    help="start/goal pairs for the steering-agreement check (default 64; 0: skip it)")
    ap.add_argument("--goal-range", type=float, nargs=2, default=(1.5, 8.0), metavar=("LO", "HI"),
                    help="geodesic start-goal distance of the steering pairs, metres (default 1.5 8)")
    ap.add_argument("--pinned", type=int, default=0, metavar="N",
                    help="closed loop: look at the pinned steps (moves blocked at once) of the first N benchmark "
                         "episodes of --level (default 0: skip)")
    ap.add_argument("--level", default="easy", choices=["easy", "medium", "hard"],
                    help="benchmark level for --pinned (default easy)")
    ap.add_argument("--frozen", default=None, metavar="EVAL_JSON",
                    help="only count the failed episodes of a `pignav-demo eval --json` file that ended frozen "
                         "(same pose for the last 40 steps) or stuck (within 0.5 m), with their distance driven "
                         "and share of blocked moves, and exit")
    ap.add_argument("--in-view", default=None, metavar="EVAL_JSON",
                    help="only count, per level of a `pignav-demo eval --json` file, the episodes whose goal is in "
                         "the camera's view at the start (within its field of view, nothing on the straight line) "
                         "and how many of those and of the others were solved, and exit")
    ap.add_argument("--headings", default=None, metavar="EVAL_JSON",
                    help="only measure, at the last pose of each failed episode of a `pignav-demo eval --json` "
                         "file, the heading's angle to the straight line to the goal and to the route, and exit")
    ap.add_argument("--compare", nargs=2, default=None, metavar=("BASE_JSON", "OTHER_JSON"),
                    help="only compare two `pignav-demo eval --json` files of the same scene and seed episode by "
                         "episode, on the episodes both hold (gained, lost, exact sign test per level), and exit")
    ap.add_argument("--goal-nodes", default=None, metavar="EVAL_JSON",
                    help="only report, for a `--mode topomap` eval file (its map still cached), how far the goal "
                         "node lies from each true goal, and exit")
    ap.add_argument("--map-scores", type=int, default=0, metavar="N",
                    help="only measure goal and robot localisation in the scene's map, one direction against both, "
                         "over the first N episodes of --level (default 0: skip), and exit")
    ap.add_argument("--routes", type=int, default=0, metavar="N",
                    help="only measure the map's routes (length against the shortest path, hops toward images facing "
                         "away) for the first N episodes of --level, with and without odometry links and the "
                         "navigator's reverse_penalty (default 0: skip), and exit")
    ap.add_argument("--near-goal", type=int, default=0, metavar="N",
                    help="only measure the last metres: predicted distance and first waypoint at 0.25-2 m before "
                         "the goals of the first N episodes of --level (default 0: skip), and exit")
    from .cli import _add_camera

    _add_camera(ap, recorded=True)
    ap.add_argument("--json", default=None, metavar="OUT", help="also write the results to this JSON file")
    args = ap.parse_args(argv)
    # the checks of an eval file: no model needed
    for flag, path, fn, needs in (
        ("--goal-nodes", args.goal_nodes, goal_node_errors, "a `pignav-demo eval --mode topomap --json` file whose map "
                                                            "is cached"),
        ("--frozen", args.frozen, frozen_failures, "a `pignav-demo eval --json` file"),
        ("--headings", args.headings, failure_headings, "a `pignav-demo eval --json` file"),
        ("--in-view", args.in_view, goal_in_view, "a `pignav-demo eval --json` file"),
        ("--compare", args.compare, paired_comparison, "two `pignav-demo eval --json` files of the same episodes"),
    ):
        if path:
            try:
                res = fn(*path) if isinstance(path, list) else fn(path)
            except (OSError, ValueError, KeyError) as e:
                ap.error(f"{flag} needs {needs}: {e}")
            print_json(res, args.json)
            return 0
    from pignav_sdk import Policy

    from .benchmark import BenchmarkError, cli_camera

    if args.n == 1 or args.n < 0:
        ap.error(f"--n needs at least 2 poses (a standard deviation), or 0 to skip the check; got {args.n}")
    policy = Policy.from_pretrained(args.model)
    try:  # the camera the checkpoint was trained with, unless overridden (as eval renders it)
        camera = cli_camera(policy, 96, args)
    except BenchmarkError as e:
        ap.error(str(e))
    cam = {"camera": camera}
    if args.near_goal > 0:  # on its own: the last metres
        res = near_goal(policy, args.scene, args.level, args.near_goal, args.seed, **cam)
    elif args.routes > 0:  # on its own: the map's routes
        res = route_stats(policy, args.scene, args.level, args.routes, args.seed, **cam)
    elif args.map_scores > 0:  # on its own: the map checks
        res = map_scores(policy, args.scene, args.level, args.map_scores, args.seed, **cam)
    else:
        res = goal_sensitivity(policy, args.scene, args.n, args.seed, **cam) if args.n else {"scene": args.scene}
        if args.pinned > 0:
            res["pinned"] = pinned_states(policy, args.scene, args.level, args.pinned, args.seed, **cam)
        if args.pairs > 0:
            lo, hi = args.goal_range
            if not 0 <= lo < hi:
                ap.error(f"--goal-range needs 0 <= LO < HI, got {lo} {hi}")
            res["steering"] = steering_agreement(policy, args.scene, args.pairs, args.seed, lo=lo, hi=hi, **cam)
    print_json(res, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
