"""Benchmark: SR/SPL arithmetic, deterministic episodes, the oracle solves everything, a real Policy runs."""

import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from pignav_demo.benchmark import (
    LEVELS,
    BenchmarkError,
    Episode,
    EpisodeResult,
    EpisodeRunner,
    OraclePolicy,
    RandomPolicy,
    evaluate,
    load_policy,
    sample_episodes,
    spl,
    summarize,
)


def _ep(level, d, idx=0):
    return Episode(0, level, idx, (0.0, 0.0, 0.0), (d, 0.0, 0.0), d, np.zeros((2, 2)))


def test_spl_arithmetic_by_hand():
    assert spl(True, 4.0, 4.0) == 1.0
    assert spl(True, 4.0, 8.0) == 0.5
    assert spl(True, 4.0, 3.5) == 1.0  # stopping inside the success radius does not beat the shortest path
    assert spl(False, 4.0, 4.0) == 0.0
    rs = [EpisodeResult(_ep("easy", 3.0, 0), True, 12, 3.0, 0, 0.2, np.zeros((1, 3))),
          EpisodeResult(_ep("easy", 3.0, 1), True, 20, 6.0, 2, 0.4, np.zeros((1, 3))),
          EpisodeResult(_ep("easy", 2.0, 2), False, 100, 9.0, 5, 3.0, np.zeros((1, 3))),
          EpisodeResult(_ep("easy", 2.5, 3), True, 10, 2.5, 1, 0.1, np.zeros((1, 3)))]
    lv = summarize(rs)["easy"]
    assert lv["sr"] == 0.75
    assert lv["spl"] == pytest.approx((1.0 + 0.5 + 0.0 + 1.0) / 4)
    assert lv["episodes"] == 4 and lv["collisions"] == 8 and lv["mean_steps"] == pytest.approx(35.5)


def test_episode_sampling_deterministic_and_in_bins(planner):
    for level, (lo, hi) in LEVELS.items():
        a = sample_episodes(planner, 0, level, 4, seed=3)
        b = sample_episodes(planner, 0, level, 4, seed=3)
        assert [e.to_dict() for e in a] == [e.to_dict() for e in b]
        assert all(lo <= e.geodesic < hi for e in a)
        assert all(planner.is_plannable(*e.start[:2]) and planner.is_plannable(*e.goal[:2]) for e in a)
    c = sample_episodes(planner, 0, "easy", 4, seed=4)
    assert [e.to_dict() for e in c] != [e.to_dict() for e in sample_episodes(planner, 0, "easy", 4, seed=3)]


def test_bad_level_and_count(planner):
    with pytest.raises(BenchmarkError, match="unknown level"):
        sample_episodes(planner, 0, "extreme", 2)
    with pytest.raises(BenchmarkError, match="positive"):
        sample_episodes(planner, 0, "easy", 0)


def test_oracle_scores_perfectly(world):
    res = evaluate(OraclePolicy(), scene=0, episodes=2, seed=0, progress=False, world=world)
    for level in LEVELS:
        assert res["levels"][level]["sr"] == 1.0
        assert res["levels"][level]["spl"] >= 0.95
        assert res["levels"][level]["collisions"] == 0
    assert res["config"]["blocked_move"] == "stop"  # the benchmark's rule unless --slide
    json.dumps(res)  # serialisable


def test_slide_diagnostic_stays_free_and_is_recorded(world):
    res = evaluate(RandomPolicy(seed=0), scene=0, levels=("hard",), episodes=1, max_steps=30, progress=False,
                   world=world, slide=True)
    assert res["config"]["blocked_move"] == "slide (diagnostic)"
    runner = EpisodeRunner(world, RandomPolicy(seed=0), max_steps=30, slide=True)
    r = runner.run(sample_episodes(runner.planner, 0, "hard", 1, seed=0)[0])
    assert r.collisions > 0  # a random walk hits walls, and slides along them
    assert all(world.is_free(*p[:2]) for p in r.trajectory)


def test_random_policy_runs_and_collisions_do_not_end_episode(world, planner):
    ep = sample_episodes(planner, 0, "hard", 1, seed=0)[0]
    runner = EpisodeRunner(world, RandomPolicy(seed=0), planner=planner, max_steps=30)
    r = runner.run(ep)
    assert r.steps == 30 or r.success
    assert r.trajectory.shape == (r.steps + 1, 3)
    assert all(world.is_free(*p[:2]) for p in r.trajectory)


def test_runner_moves_at_most_one_spacing(world, planner):
    ep = sample_episodes(planner, 0, "medium", 1, seed=1)[0]

    class FarPolicy:  # asks for a 5 m jump straight ahead
        def step(self, obs, goal):
            assert obs.shape == goal.shape == (32, 32, 3)
            return SimpleNamespace(waypoints=np.array([[5.0, 0.0, 0.0]] * 10, np.float32))

    runner = EpisodeRunner(world, FarPolicy(), planner=planner, max_steps=3)
    runner.reset(ep)
    info = runner.step()
    assert info["moved"] <= 0.25 + 1e-9


def test_unknown_model_lists_available():
    with pytest.raises(BenchmarkError, match="available: oracle, random"):
        load_policy("no-such-model")


def test_policy_needs_step(world):
    with pytest.raises(BenchmarkError, match="step"):
        EpisodeRunner(world, object())


def test_sdk_policy_runs_an_episode(world, planner):
    sdk = pytest.importorskip("pignav_sdk")
    if not hasattr(sdk, "Policy"):
        pytest.skip("pignav_sdk.Policy not available yet")
    policy = sdk.Policy.from_config(sdk.PigNavConfig(size="tiny", image_size=32), seed=0)
    ep = sample_episodes(planner, 0, "easy", 1, seed=0)[0]
    r = EpisodeRunner(world, policy, planner=planner, max_steps=3).run(ep)
    assert r.steps <= 3 and r.trajectory.shape[1] == 3


def test_cli_eval_oracle(tmp_path):
    out = tmp_path / "r.json"
    plots = tmp_path / "plots"
    r = subprocess.run([sys.executable, "-m", "pignav_demo.cli", "eval", "--model", "oracle", "--level", "easy",
                        "--episodes", "1", "--json", str(out), "--plots", str(plots), "--quiet",
                        "--image-size", "32"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["levels"]["easy"]["sr"] == 1.0
    assert set(res["episodes"][0]) >= {"start", "goal", "geodesic", "success", "spl", "steps", "trajectory"}
    assert (plots / "easy_000.png").is_file()
    assert "SR" in r.stdout


def test_cli_unknown_model_one_line():
    r = subprocess.run([sys.executable, "-m", "pignav_demo.cli", "eval", "--model", "nope", "--episodes", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    err = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert len(err) == 1 and "available" in err[0]
