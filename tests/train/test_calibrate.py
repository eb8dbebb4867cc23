"""`pignav calibrate`: the pairs it measures, the checkpoint it writes, and what it refuses."""

import json

import numpy as np
import pytest
import torch

from pignav_sdk import PigNavConfig, Policy
from pignav_sdk.calibration import DistanceCalibration, fit_distance_calibration
from pignav_sdk.cli import main as cli_main
from pignav_sdk.errors import ConfigError, InvalidInputError
from pignav_sdk.train.calibrate import calibrate, distance_pairs
from pignav_sdk.train.dataset import load_trajectories, read_traj_data
from pignav_sdk.train.trainer import build_model

TINY = dict(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)


@pytest.fixture
def checkpoint(tmp_path):
    """A tiny checkpoint whose distance head reads a spread of distances (a fresh one reads ~0 everywhere)."""
    policy = Policy.from_config(PigNavConfig(**TINY), seed=0)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in policy.model.parameters():
            p.add_(torch.randn(p.shape, generator=gen) * 0.3)
        policy.model.heads.distance.mlp[-1].bias.add_(9.0)  # readings about 1-2 m instead of below 0
    return policy.save_pretrained(tmp_path / "ckpt")


def test_true_distances_are_the_path_lengths_between_the_frames(gnm_dataset, checkpoint):
    policy = Policy.from_pretrained(checkpoint)
    pred, true = distance_pairs(policy, [str(gnm_dataset)], samples=64, split="all", max_goal_frames=8,
                                progress=False)  # fmt: skip
    assert pred.shape == true.shape == (64,)
    assert np.all(pred >= 0)
    # the fixture's frames are 0.25 m apart on every trajectory: path lengths are multiples of it, up to 8 frames
    steps = true / 0.25
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-4)
    assert true.max() <= 8 * 0.25 + 1e-6 and len(np.unique(np.round(steps))) > 3
    # and they agree with the trajectories' own positions (a straight segment of each is 0.25 m a frame)
    traj = load_trajectories(gnm_dataset)[0]
    seg = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1)
    np.testing.assert_allclose(seg, 0.25, atol=1e-6)


def test_cli_writes_a_calibrated_copy_with_the_same_weights(tmp_path, gnm_dataset, checkpoint, capsys):
    out, report = tmp_path / "calibrated", tmp_path / "report.json"
    args = ["calibrate", str(checkpoint), "--data", str(gnm_dataset), "--split", "all", "--samples", "200",
            "--knots", "4", "--max-goal-frames", "10", "--quiet", "--out", str(out), "--json", str(report),
            "--plot", str(tmp_path / "cal.png")]
    assert cli_main(args) == 0
    printed = capsys.readouterr().out
    assert "median absolute error" in printed and "calibration (head's m -> true m)" in printed
    assert (tmp_path / "cal.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "model.safetensors").read_bytes() == (checkpoint / "model.safetensors").read_bytes()
    meta = json.loads((out / "config.json").read_text())
    assert meta["provenance"]["calibrated_from"] == str(checkpoint)
    cal = DistanceCalibration.from_dict(meta["config"]["distance_calibration"])
    assert cal.fit["pairs"] == 200 and cal.fit["split"] == "all"
    loaded = Policy.from_pretrained(out)
    assert loaded.distance_calibration == cal
    assert cli_main(["info", str(out)]) == 0
    assert "distance     calibrated (head's m -> true m): 0.00->0.00" in capsys.readouterr().out
    data = json.loads(report.read_text())
    assert {"calibration", "raw", "calibrated", "calibrated_held_out", "median_abs_error_m"} <= set(data)
    assert sum(r["pairs"] for r in data["raw"]) == 200
    # a second run into the same folder refuses, and leaves the first one as it was
    before = (out / "config.json").read_text()
    assert cli_main(args) == 2
    assert "not an empty folder" in capsys.readouterr().err
    assert (out / "config.json").read_text() == before


def test_cli_refuses_what_it_cannot_calibrate(tmp_path, gnm_dataset, capsys):
    no_head = Policy.from_config(PigNavConfig(**TINY, heads=("waypoints",)), seed=0).save_pretrained(tmp_path / "w")
    assert cli_main(["calibrate", str(no_head), "--data", str(gnm_dataset), "--split", "all", "--quiet"]) == 2
    assert "no distance head" in capsys.readouterr().err
    full = Policy.from_config(PigNavConfig(**TINY), seed=0).save_pretrained(tmp_path / "full")
    # the fixture's six trajectories: none falls in a 1 % validation split
    assert cli_main(["calibrate", str(full), "--data", str(gnm_dataset), "--val-fraction", "0.01", "--quiet"]) == 2
    assert "--split all" in capsys.readouterr().err
    assert cli_main(["calibrate", str(tmp_path / "missing"), "--data", str(gnm_dataset), "--quiet"]) == 2


def test_training_from_a_calibrated_checkpoint_drops_its_calibration(tmp_path, checkpoint):
    policy = Policy.from_pretrained(checkpoint)
    policy.distance_calibration = DistanceCalibration((0.0, 1.0), (0.0, 2.0))
    path = policy.save_pretrained(tmp_path / "cal")
    model, prov = build_model(None, str(path))
    assert model.config.distance_calibration is None  # it was fitted to a head that training changes
    assert prov["distance_calibration_dropped"] is True


def test_directions_read_the_same_pairs_swapped_and_averaged(gnm_dataset, checkpoint):
    policy = Policy.from_pretrained(checkpoint)
    kw = dict(samples=48, split="all", max_goal_frames=8, progress=False, seed=3)
    fwd, t1 = distance_pairs(policy, [str(gnm_dataset)], **kw)
    bwd, t2 = distance_pairs(policy, [str(gnm_dataset)], direction="backward", **kw)
    both, t3 = distance_pairs(policy, [str(gnm_dataset)], direction="both", **kw)
    np.testing.assert_array_equal(t1, t2)  # the same pairs, by the same seed
    np.testing.assert_array_equal(t1, t3)
    assert not np.allclose(fwd, bwd)  # swapping the images changes the reading
    np.testing.assert_allclose(both, (fwd + bwd) / 2, atol=1e-5)
    with pytest.raises(ConfigError, match="direction must be one of"):
        distance_pairs(policy, [str(gnm_dataset)], direction="sideways", **kw)


def test_onto_a_reference_maps_readings_to_what_the_reference_reports(tmp_path, gnm_dataset, checkpoint, capsys):
    policy = Policy.from_pretrained(checkpoint)
    kw = dict(samples=200, knots=4, split="all", max_goal_frames=10, progress=False)
    # onto itself: each knot where its truth curve rises maps to itself (a flat run of the curve, readings that
    # do not tell distances apart, maps to the run's start), and the report measures against its own readings
    same = calibrate(policy, [str(gnm_dataset)], reference=Policy.from_pretrained(checkpoint), **kw)
    np.testing.assert_allclose(same.reference, same.predicted, atol=1e-6)
    assert same.report["errors_against"] == "reference"
    own = fit_distance_calibration(same.predicted, same.true, knots=4)
    rising = [x for x, t0, t1 in zip(own.predicted[1:], own.true, own.true[1:], strict=False) if t1 > t0]
    assert rising
    np.testing.assert_allclose(same.calibration(rising), rising, atol=2e-3)
    # onto a copy that reports double (its calibration is what it reports): the same curve, doubled
    doubled = Policy.from_pretrained(checkpoint)
    doubled.distance_calibration = DistanceCalibration((0.0, 1.0), (0.0, 2.0))
    onto = calibrate(policy, [str(gnm_dataset)], reference=doubled, reference_name="doubled", **kw)
    np.testing.assert_allclose(onto.reference, 2 * onto.predicted, rtol=1e-4, atol=1e-4)
    d = np.linspace(0, 3, 31)
    np.testing.assert_allclose(onto.calibration(d), 2 * same.calibration(d), rtol=1e-3, atol=2e-3)
    assert onto.calibration.fit["onto_reference"] == "doubled"
    # the CLI writes it, says what it maps onto, and refuses a reference with no distance head
    out = tmp_path / "onto"
    ref = doubled.save_pretrained(tmp_path / "doubled")
    base = ["calibrate", str(checkpoint), "--data", str(gnm_dataset), "--split", "all", "--samples", "200",
            "--knots", "4", "--max-goal-frames", "10", "--quiet"]  # fmt: skip
    assert cli_main([*base, "--reference", str(ref), "--out", str(out), "--plot", str(tmp_path / "onto.png")]) == 0
    assert (tmp_path / "onto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "predicted - the reference's reading" in printed and f"-> {ref}'s m" in printed
    assert Policy.from_pretrained(out).distance_calibration.fit["onto_reference"] == str(ref)
    assert cli_main(["info", str(out)]) == 0
    assert f"calibrated (head's m -> {ref} reads, m)" in capsys.readouterr().out
    no_head = Policy.from_config(PigNavConfig(**TINY, heads=("waypoints",)), seed=0).save_pretrained(tmp_path / "w")
    assert cli_main([*base, "--reference", str(no_head)]) == 2
    assert "reference has no distance head" in capsys.readouterr().err
    context = Policy.from_config(PigNavConfig(**TINY, context_frames=1), seed=0).save_pretrained(tmp_path / "ctx")
    assert cli_main([*base, "--reference", str(context)]) == 2
    assert "context frames" in capsys.readouterr().err


def test_cross_reads_the_pairs_of_other_drives(tmp_path, gnm_dataset, checkpoint, capsys):
    pos = [read_traj_data(gnm_dataset / n / "traj_data.pkl")[0] for n in ("traj_000", "traj_001")]
    metres = {i: float(np.linalg.norm(pos[0][i] - pos[1][i])) + 0.3 for i in range(0, 30, 2)}
    rows = [[0, i, 1, i, d] for i, d in metres.items()]
    (gnm_dataset / "pairs.json").write_text(json.dumps({"trajectories": ["traj_000", "traj_001"], "pairs": rows}))
    policy = Policy.from_pretrained(checkpoint)
    pred, true = distance_pairs(policy, [str(gnm_dataset)], samples=60, split="all", progress=False, cross=True)
    assert pred.shape == (60,) and set(np.round(true, 4)) <= {round(d, 4) for d in metres.values()}  # only pairs
    assert len(np.unique(np.round(true, 4))) > 5  # many of them, not one
    along, _ = distance_pairs(policy, [str(gnm_dataset)], samples=60, split="all", progress=False)
    assert not np.allclose(pred, along)  # another goal than along the drive
    report = tmp_path / "cross.json"
    args = ["calibrate", str(checkpoint), "--data", str(gnm_dataset), "--split", "all", "--samples", "120",
            "--knots", "4", "--quiet", "--cross", "--direction", "both", "--json", str(report)]
    assert cli_main(args) == 0
    fit = json.loads(report.read_text())["calibration"]["fit"]
    assert fit["pairs_from"] == "pairs.json" and fit["direction"] == "both"
    # at 0.4, traj_001 is in the validation split and traj_000 is not: no pair has both frames there
    with pytest.raises(InvalidInputError, match="both frames in the 'val' split"):
        distance_pairs(policy, [str(gnm_dataset)], samples=10, split="val", val_fraction=0.4, progress=False,
                       cross=True)  # fmt: skip
