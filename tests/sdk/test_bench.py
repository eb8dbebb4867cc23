"""`pignav bench`: the naive reference is the same function, timing/deviation helpers, end-to-end JSON fields.

No timed assertions: machines are shared and noisy; only structure and consistency are checked.
"""

import json
import math

import numpy as np
import pytest
import torch

from pignav_sdk.bench import (
    NaiveReference,
    deviation,
    format_result,
    load_frame_pairs,
    markdown_table,
    matmul_peak_fn,
    run_benchmark,
    summarize,
    time_interleaved,
)
from pignav_sdk.cli import main
from pignav_sdk.policy import StepOutput

#: Fields the JSON of `pignav bench --json` documents (pignav_sdk/bench.py's module docstring).
TOP_FIELDS = {
    "model", "dtype", "batch", "frame", "setup_ms", "timings", "gflop_per_step", "steps_per_s", "achieved_gflops",
    "model_gflops", "peak_gflops", "peak_matmul", "achieved_over_peak", "speedup_vs_reference", "deviation",
    "deviation_frames", "machine",
}  # fmt: skip
TIMING_FIELDS = {"p50_ms", "p90_ms", "mean_ms", "n"}


@pytest.mark.parametrize("changes", [{}, {"fusion": "late"}, {"layer_scale": 0.5}, {"goal_embed": "pair"}])
def test_naive_reference_is_the_same_network(lively_policy, random_image, changes):
    policy = lively_policy(**changes)
    obs, _ = policy.preprocess([random_image(1), random_image(2)])
    goal, _ = policy.preprocess([random_image(3), random_image(4)])
    with torch.no_grad():
        expected = policy.model(obs, goal)
        got = NaiveReference(policy.model)(obs, goal)
    assert set(got) == set(expected)
    for name in expected:
        torch.testing.assert_close(got[name], expected[name], atol=1e-5, rtol=1e-4)


def test_summarize_and_interleaving():
    s = summarize([0.001 * i for i in range(1, 11)])
    assert s["n"] == 10 and s["p50_ms"] == pytest.approx(5.5) and s["p90_ms"] == pytest.approx(9.0)
    calls = {"a": 0, "b": 0}

    def bump(key):
        calls[key] += 1

    out = time_interleaved({"a": lambda: bump("a"), "b": lambda: bump("b")}, seconds=0.01, rounds=3, warmup=1)
    assert set(out) == {"a", "b"} and all(out[k]["n"] >= 3 for k in out)
    assert all(out[k]["p50_ms"] <= out[k]["p90_ms"] for k in out)


def test_deviation_in_centimetres():
    wp = np.zeros((2, 10, 3), np.float32)
    ref = StepOutput(wp, np.zeros((2, 3), np.float32), np.ones(2, np.float32), wp, 0.25, 0.0)
    moved = wp.copy()
    moved[1, 4, :2] = [0.03, 0.04]  # 5 cm off
    moved[..., 2] = np.radians(2.0)
    other = StepOutput(moved, np.zeros((2, 3), np.float32), np.array([1.0, 1.5], np.float32), wp, 0.25, 0.0)
    d = deviation(ref, other)
    assert d["waypoints_cm_max"] == pytest.approx(5.0, rel=1e-5)
    assert d["waypoints_cm_mean"] == pytest.approx(5.0 / 20, rel=1e-5)
    assert d["waypoints_yaw_deg_max"] == pytest.approx(2.0, rel=1e-4)
    assert d["distance_m_max"] == pytest.approx(0.5) and d["relative_pose_cm_max"] == 0.0


def _check_result(r, *, dtype, batch):
    assert TOP_FIELDS <= set(r)
    assert r["dtype"] == dtype and r["batch"] == batch
    assert r["kernels"].startswith(f"{dtype}: ")  # which Linear implementation ran
    for key in ("step", "preprocess", "model", "reference", "peak"):
        assert TIMING_FIELDS <= set(r["timings"][key]), key
        assert 0 < r["timings"][key]["p50_ms"] <= r["timings"][key]["p90_ms"]
    for key in ("gflop_per_step", "steps_per_s", "achieved_gflops", "peak_gflops", "speedup_vs_reference"):
        assert math.isfinite(r[key]) and r[key] > 0, key
    assert r["steps_per_s"] == pytest.approx(1000 / r["timings"]["step"]["p50_ms"])
    assert r["achieved_over_peak"] == pytest.approx(r["achieved_gflops"] / r["peak_gflops"])
    assert r["model"]["weights"] == "checkpoint" and r["model"]["params"] > 0
    assert len(r["machine"]["loadavg"]) == 2 and r["machine"]["threads"] >= 1


def test_run_benchmark_end_to_end(lively_policy, tmp_path):
    lively_policy().save_pretrained(tmp_path / "ckpt")
    threads = torch.get_num_threads()
    r = run_benchmark(str(tmp_path / "ckpt"), dtype="bfloat16", batch=4, frame_size=(48, 64), seconds=0.2,
                      rounds=2, peak_n=128, deviation_pairs=10, threads=1)  # fmt: skip
    _check_result(r, dtype="bfloat16", batch=4)  # 10 pairs: more than a float32 first block's 8
    assert r["machine"]["threads"] == 1 and torch.get_num_threads() == threads  # restored
    assert r["batch_over_single"] > 0 and r["batch_goals_per_s"] > 0
    assert r["timings"]["batch_prepared"]["n"] > 0 and r["batch_prepared_over_single"] > 0
    assert 0 < r["deviation"]["waypoints_cm_max"] < 5.0
    # one step per pair: the float32 first block of a small model's single steps
    assert 0 < r["deviation_step"]["waypoints_cm_max"] < 5.0
    assert r["deviation_step"]["waypoints_cm_mean"] != r["deviation"]["waypoints_cm_mean"]
    assert "block 0 float32 in calls of <= 8 samples" in r["kernels"] and "heads fused float32" in r["kernels"]
    json.dumps(r)  # JSON-able
    text = format_result(r)
    assert "p50" in text and "peak" in text and "speed-up" in text and "deviation" in text
    assert "one step per pair" in text and "one step_batch" in text
    assert ("bfloat16 is emulated" in text) == (not r["machine"]["native_bfloat16"])  # says when bf16 has no units
    table = markdown_table([r])
    assert "goals prepared beforehand" in text and "goals prepared" in table
    step_row, batch_row = table.splitlines()[2:4]
    assert f"| {r['deviation_step']['waypoints_cm_max']:.3f} |" in step_row
    assert f"| {r['deviation']['waypoints_cm_max']:.3f} |" in batch_row


def test_cli_bench_json_and_table(lively_policy, tmp_path, capsys):
    lively_policy().save_pretrained(tmp_path / "ckpt")
    out = tmp_path / "r.json"
    args = ["bench", "--size", str(tmp_path / "ckpt"), "--dtype", "int8", "--frame", "48x64", "--seconds", "0.1",
            "--peak-size", "128", "--threads", "1", "--json", str(out)]  # fmt: skip
    assert main(args) == 0
    r = json.loads(out.read_text())
    _check_result(r, dtype="int8", batch=1)
    assert r["deviation"]["waypoints_cm_max"] > 0
    capsys.readouterr()
    assert main(["bench", "--table", str(out), str(out)]) == 0
    table = capsys.readouterr().out.strip().splitlines()
    assert len(table) == 4 and all(line.count("|") == table[0].count("|") for line in table)
    assert "int8" in table[2]


def test_cli_bench_random_pair_preset(tmp_path, capsys):
    """--goal-embed pair builds a size preset with the pair goal embedding (random weights) and says so."""
    out = tmp_path / "pair.json"
    args = ["bench", "--size", "tiny", "--image-size", "32", "--patch-size", "8", "--depth", "1", "--goal-embed",
            "pair", "--frame", "48x64", "--seconds", "0.1", "--peak-size", "128", "--threads", "1", "--no-reference",
            "--json", str(out)]  # fmt: skip
    assert main(args) == 0
    r = json.loads(out.read_text())
    assert r["model"]["goal_embed"] == "pair" and r["model"]["depth"] == 1
    assert r["model"]["weights"].startswith("random")


def test_cli_bench_rejects_bad_frame(capsys):
    assert main(["bench", "--size", "tiny", "--frame", "640"]) == 2
    assert "--frame" in capsys.readouterr().err


def test_frame_pairs_from_trajectories(tmp_path, random_image):
    import cv2

    for t in range(3):
        folder = tmp_path / f"traj{t}"
        folder.mkdir()
        for i in range(12):  # 0.jpg ... 11.jpg; name order (0, 1, 10, 11, 2, ...) is not time order
            img = np.full((24, 32, 3), 20 * i, np.uint8)
            cv2.imwrite(str(folder / f"{i}.jpg"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    obs, goals = load_frame_pairs(tmp_path, 2)
    assert len(obs) == len(goals) == 2 and obs[0].shape == (24, 32, 3)
    assert abs(int(obs[0].mean()) - 20 * 3) <= 2 and abs(int(goals[0].mean()) - 20 * 9) <= 2  # frames 3 and 9


@pytest.mark.parametrize("dtype", ["float32", "bfloat16", "int8"])
def test_matmul_peak_computes_the_product_it_times(dtype):
    fn, gflop, kernel = matmul_peak_fn(dtype, 64)
    assert gflop == pytest.approx(2 * 64**3 / 1e9)
    out = fn()
    assert out.shape == (64, 64)
    if dtype == "int8":  # the kernel the int8 model paths run (oneDNN) where torch has it, not _int_mm's fallback
        from pignav_sdk.precision import _onednn_int8_works, int8_engine

        gen = torch.Generator().manual_seed(0)  # the operands, drawn as matmul_peak_fn draws them
        if _onednn_int8_works():  # uint8 activations times int8 weights, as a Linear's: x @ w.T, exact in float32
            assert kernel == "onednn.qlinear_pointwise"
            x = torch.randint(0, 256, (64, 64), dtype=torch.uint8, generator=gen).float()
            w = torch.randint(-127, 128, (64, 64), dtype=torch.int8, generator=gen).float()
            assert torch.equal(out, x @ w.T)
        elif int8_engine() is not None:  # torch.ao's quantized Linear, seeded: close to its float32 layer
            assert kernel.startswith("torch.ao dynamic quantized Linear")
            torch.manual_seed(0)
            linear = torch.nn.Linear(64, 64, bias=False)
            x = torch.randn(64, 64, generator=gen)
            expected = linear(x).detach()
            assert 0 < float((out - expected).abs().max()) < 0.05 * float(expected.abs().max())
        else:
            assert kernel == "torch._int_mm"
            a = torch.randint(-128, 128, (64, 64), dtype=torch.int8, generator=gen).long()
            b = torch.randint(-128, 128, (64, 64), dtype=torch.int8, generator=gen).long()
            assert torch.equal(out.long(), a @ b)
    else:
        assert kernel == "torch.mm" and out.dtype == getattr(torch, dtype)
