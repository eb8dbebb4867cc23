"""`pignav-demo pairs`: frames of other drives nearby, with the path the robot drives between them."""

import json
import math
import pickle

import numpy as np
import pytest
from pignav_demo.cli import main as demo_main
from pignav_demo.expert import Planner, path_length, resample
from pignav_demo.pairs import PairsConfig, make_pairs, path_metres
from pignav_demo.scene import generate_scene

from pignav_sdk import InvalidInputError


@pytest.fixture(scope="module")
def planner():
    return Planner(generate_scene(0).occupancy(), cache_size=64)


def _across_a_wall(planner, rng):
    """Two free points under 1.2 m apart whose path is over 3 m (a wall between them)."""
    for _ in range(20000):
        a = planner.sample_free(rng)
        b = a + rng.uniform(-1.2, 1.2, 2)
        if (np.hypot(*(b - a)) < 1.2 and planner.is_plannable(*b) and not planner._los(a, b, planner.robot_free)
                and planner.geodesic_distance(a, b) > 3):  # fmt: skip
            return a, b
    raise AssertionError("scene 0 has no wall between free points 1.2 m apart")


def _write(root, trajectories, scene=0, frame="world: x east, y north, yaw CCW from +x (radians); metres"):
    """A dataset.json and traj_data.pkl per trajectory (positions only: the tool reads no images)."""
    rows = []
    for k, pos in enumerate(trajectories):
        name = f"s{scene:04d}_t{k:05d}"
        (root / name).mkdir(parents=True)
        with open(root / name / "traj_data.pkl", "wb") as f:
            pickle.dump({"position": np.asarray(pos, float), "yaw": np.zeros(len(pos))}, f)
        rows.append({"name": name, "scene": scene, "frames": len(pos)})
    (root / "dataset.json").write_text(json.dumps({"frame": frame, "metric_waypoint_spacing": 0.25,
                                                   "trajectories": rows}))  # fmt: skip
    return root


def test_pairs_cross_drives_and_measure_the_path_around_walls(planner, tmp_path):
    rng = np.random.default_rng(0)
    a, b = _across_a_wall(planner, rng)
    drives = []
    for _ in range(3):  # drives through the apartment, frames every 0.25 m
        path = planner.shortest_path(planner.sample_free(rng), planner.sample_free(rng))
        drives.append(resample(path, np.arange(0, path_length(path), 0.25)))
    data = _write(tmp_path / "d", [*drives, [a, a + 0.01], [b, b + 0.01]])
    meta = make_pairs(PairsConfig(str(data), max_distance=2.0, per_frame=3, seed=1), progress=False)
    names, positions = meta["trajectories"], []
    for n in names:
        with open(data / n / "traj_data.pkl", "rb") as f:
            positions.append(pickle.load(f)["position"])
    assert meta["summary"]["pairs"] == len(meta["pairs"]) > 20
    for ta, i, tb, j, d in meta["pairs"]:
        p, q = positions[ta][i], positions[tb][j]
        assert ta != tb  # across drives, never along one
        assert np.hypot(*(q - p)) <= 2.0 + 1e-9  # near in a straight line
        assert d == pytest.approx(path_metres(planner, p, q), abs=1e-3)
        assert d >= np.hypot(*(q - p)) - 1e-3  # a path is never shorter than the straight line
    wall = [d for ta, _, tb, _, d in meta["pairs"] if {names[ta], names[tb]} == {names[3], names[4]}]
    assert wall and min(wall) > 3  # the two frames either side of the wall: the path around it, not the gap
    assert meta["summary"]["longer_than_max_distance"] >= 1 and 0 < meta["summary"]["straight_share"] < 1
    again = make_pairs(PairsConfig(str(data), max_distance=2.0, per_frame=3, seed=1), progress=False)
    assert again["pairs"] == meta["pairs"]  # same seed, same pairs


def test_path_metres_is_the_straight_line_where_the_robot_fits(planner):
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = planner.sample_free(rng)
        q = p + rng.uniform(-0.3, 0.3, 2)
        if planner._los(p, q, planner.robot_free):
            assert path_metres(planner, p, q) == pytest.approx(math.hypot(*(q - p)))
            # and the robot does fit there: clear of every obstacle by its radius all along the segment
            s = np.linspace(0, 1, 50)[:, None]
            line = p + s * (q - p)
            assert planner.grid.clearance_at(line[:, 0], line[:, 1]).min() > planner.robot_radius
            return
    raise AssertionError("no clear straight line found")


def test_pairs_cli_writes_beside_dataset_json_and_keeps_an_existing_file(planner, tmp_path, capsys):
    rng = np.random.default_rng(2)
    path = planner.shortest_path(planner.sample_free(rng), planner.sample_free(rng))
    pts = resample(path, np.arange(0, path_length(path), 0.25))
    data = _write(tmp_path / "d", [pts, pts + 0.1])
    assert demo_main(["pairs", str(data), "--quiet", "--per-frame", "2"]) == 0
    assert "pairs of" in capsys.readouterr().out
    written = json.loads((data / "pairs.json").read_text())
    assert written["options"] == {"max_distance_m": 3.0, "per_frame": 2, "seed": 0} and written["pairs"]
    assert demo_main(["pairs", str(data), "--quiet"]) == 2  # an existing file is kept
    assert "--force" in capsys.readouterr().err
    assert json.loads((data / "pairs.json").read_text()) == written
    assert demo_main(["pairs", str(data), "--quiet", "--force", "--seed", "5"]) == 0
    assert demo_main(["pairs", str(data), "--quiet", "--max-distance", "0"]) == 2
    assert "max_distance" in capsys.readouterr().err


def test_pairs_refuse_datasets_without_a_shared_world_frame(tmp_path):
    pts = [[0.0, 0.0], [0.25, 0.0]]
    odometry = _write(tmp_path / "o", [pts, pts], frame="odometry")
    with pytest.raises(InvalidInputError, match="shared world frame"):
        make_pairs(PairsConfig(str(odometry)), progress=False)
    with pytest.raises(InvalidInputError, match="no dataset.json"):
        make_pairs(PairsConfig(str(tmp_path / "nowhere")), progress=False)
    with pytest.raises(InvalidInputError, match="per_frame"):
        PairsConfig(str(odometry), per_frame=0)
