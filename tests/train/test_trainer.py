import json

import numpy as np
import pytest
from safetensors.torch import load_file

from pignav_sdk import ConfigError, PigNavConfig, Policy
from pignav_sdk.cli import main as cli_main
from pignav_sdk.train import TrainConfig, Trainer, train
from pignav_sdk.train.dataset import read_traj_data

TINY = PigNavConfig(size="custom", width=32, depth=2, num_heads=2, image_size=32, patch_size=8, head_hidden=32)


def cfg(data, out, **kw):
    base = dict(data=[str(data)], out=str(out), epochs=1, batch_size=8, lr=1e-3, warmup_steps=1,
                val_fraction=0.0, bf16="off", save_every=1000)
    base.update(kw)
    return TrainConfig(**base)


def test_two_steps_lower_the_loss(gnm_dataset, tmp_path):
    tr = Trainer(cfg(gnm_dataset, tmp_path / "run", augment=False), TINY, progress=False)
    batch = tr.train_set.batch(np.arange(8), np.random.default_rng(0))
    before = tr.train_step(batch)["loss"]
    tr.train_step(batch)
    after = tr.train_step(batch)["loss"]
    assert after < before


def test_resume_gives_identical_state(gnm_dataset, tmp_path):
    straight = train(cfg(gnm_dataset, tmp_path / "a", max_steps=4), TINY, progress=False)
    train(cfg(gnm_dataset, tmp_path / "b", max_steps=2), TINY, progress=False)  # "killed" after 2 steps
    state = json.loads((tmp_path / "b" / "last" / "trainer_state.json").read_text())
    assert state["global_step"] == 2
    resumed = train(cfg(gnm_dataset, tmp_path / "b", max_steps=4), TINY, progress=False)
    a, b = load_file(straight / "model.safetensors"), load_file(resumed / "model.safetensors")
    assert a.keys() == b.keys()
    for k in a:
        assert (a[k] == b[k]).all(), k
    # the trainer's checkpoints are ordinary save_pretrained directories
    policy = Policy.from_pretrained(resumed)
    out = policy.step(np.zeros((40, 40, 3), np.uint8), np.zeros((40, 40, 3), np.uint8))
    assert out.waypoints.shape == (10, 3)


def test_checkpoints_record_the_code_that_started_and_resumed_them(gnm_dataset, tmp_path, monkeypatch):
    import pignav_sdk.train.trainer as trainer_mod

    def code(commit):
        monkeypatch.setattr(trainer_mod, "code_version", lambda: {"pignav_sdk": "0.1.0", "git_commit": commit})

    def provenance():
        return json.loads((tmp_path / "r" / "last" / "config.json").read_text())["provenance"]

    code("a" * 40)
    train(cfg(gnm_dataset, tmp_path / "r", max_steps=1), TINY, progress=False)
    assert provenance()["code"]["git_commit"] == "a" * 40 and "code_resumed" not in provenance()
    train(cfg(gnm_dataset, tmp_path / "r", max_steps=2), TINY, progress=False)  # resumed under the same code
    assert "code_resumed" not in provenance()
    code("b" * 40)
    for steps in (3, 4):  # resumed twice under other code: recorded once, the start kept
        train(cfg(gnm_dataset, tmp_path / "r", max_steps=steps), TINY, progress=False)
    assert provenance()["code"]["git_commit"] == "a" * 40
    assert provenance()["code_resumed"] == [{"pignav_sdk": "0.1.0", "git_commit": "b" * 40}]


def test_epoch_checkpoints_log_and_validation(gnm_dataset, tmp_path):
    out = tmp_path / "run"
    train(cfg(gnm_dataset, out, epochs=2, steps_per_epoch=3, val_fraction=0.5), TINY, progress=False)
    assert (out / "epoch_001" / "model.safetensors").is_file() and (out / "epoch_002" / "config.json").is_file()
    rows = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    val_rows = [r for r in rows if "val_loss" in r]
    assert len(val_rows) == 2 and all(r["val_wp1_err_m"] >= 0 for r in val_rows)
    assert {"val_waypoints", "val_distance", "val_global_path", "val_relative_pose"} <= set(val_rows[0])
    assert all(r["val_loss_mean_target"] > 0 for r in val_rows)


def test_mean_target_reference_is_the_best_constant(gnm_dataset, tmp_path):
    """val_loss_mean_target is the loss of predicting the held-out targets' mean: a model whose heads output exactly
    that constant scores it, and any other constant scores worse."""
    import torch

    tr = Trainer(cfg(gnm_dataset, tmp_path / "run", val_fraction=0.5), TINY, progress=False)
    val = tr.validate()
    reference = val["val_loss_mean_target"]
    rng = np.random.default_rng([0, 999])
    order = rng.permutation(len(tr.val_set))[: min(1024, len(tr.val_set))]
    batches = [tr.val_set.batch(order[s : s + 8], rng) for s in range(0, len(order), 8)]
    targets = {k: torch.cat([b.targets[k] for b in batches]) for k in batches[0].targets}
    mean = {k: v.mean(0) for k, v in targets.items() if k != "negative"}

    class Constant(torch.nn.Module):
        def __init__(self, shift):
            super().__init__()
            self.shift, self.config = shift, TINY

        def forward(self, obs, goal, context=None):
            return {k: (v + self.shift).expand(len(obs), *v.shape) for k, v in mean.items()}

    tr.model = Constant(0.0)
    same = tr.validate()
    assert same["val_loss"] == pytest.approx(reference, rel=1e-5)
    for head in TINY.heads:  # and each head's term alone
        assert same[f"val_{head}"] == pytest.approx(val[f"val_{head}_mean_target"], rel=1e-5)
    tr.model = Constant(0.1)
    assert tr.validate()["val_loss"] > reference * 1.001


def test_finetune_from_checkpoint_and_waypoint_only(gnm_dataset, tmp_path):
    base = Policy.from_config(TINY.replace(heads=("waypoints",)), seed=3)
    base.save_pretrained(tmp_path / "base")
    out = train(cfg(gnm_dataset, tmp_path / "ft", max_steps=2, init=str(tmp_path / "base")), None, progress=False)
    ft = Policy.from_pretrained(out)
    assert ft.config.heads == ("waypoints",)
    assert json.loads((out / "config.json").read_text())["provenance"]["init"] == str(tmp_path / "base")


def test_cli_train_and_resume_errors(gnm_dataset, tmp_path, capsys):
    args = ["train", "--data", str(gnm_dataset), "--out", str(tmp_path / "c"), "--size", "custom", "--width", "32",
            "--depth", "1", "--num-heads", "2", "--image-size", "32", "--patch-size", "8", "--epochs", "1",
            "--max-steps", "1", "--batch-size", "4", "--bf16", "off"]
    assert cli_main(args) == 0
    assert cli_main(args) == 2  # the folder holds a run: refuses to overwrite it
    assert "--resume" in capsys.readouterr().err
    assert cli_main([*args, "--resume", "--max-steps", "2"]) == 0
    assert cli_main(["train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "d")]) == 2
    with pytest.raises(SystemExit):
        cli_main(["train", "--help"])


def test_training_with_negatives(gnm_dataset, tmp_path):
    meta = json.loads((gnm_dataset / "dataset.json").read_text())
    names = sorted(p.parent.name for p in gnm_dataset.glob("*/traj_data.pkl"))
    meta.update(frame="world", trajectories=[{"name": n, "scene": 0} for n in names])
    (gnm_dataset / "dataset.json").write_text(json.dumps(meta))
    tr = Trainer(cfg(gnm_dataset, tmp_path / "run", negative_prob=0.5, negative_min_distance=1.0), TINY,
                 progress=False)
    batch = tr.train_set.batch(np.arange(16), np.random.default_rng(0))
    assert 0 < float(batch.targets["negative"].sum()) < 16
    assert np.isfinite(tr.train_step(batch)["loss"])
    with pytest.raises(Exception, match="negative_prob"):
        cfg(gnm_dataset, tmp_path / "x", negative_prob=2.0)


def _tiny_train_args(data, out) -> list[str]:
    """`pignav train` arguments for a one-step run of a tiny model (OUT at index 4)."""
    return ["train", "--data", str(data), "--out", str(out), "--size", "custom", "--width", "32", "--depth", "1",
            "--num-heads", "2", "--image-size", "32", "--patch-size", "8", "--max-steps", "1", "--batch-size", "4",
            "--bf16", "off"]


def test_waypoint_weights_train_and_are_checked_early(gnm_dataset, tmp_path, capsys):
    w = [4.0, 2.0] + [1.0] * 8
    out = train(cfg(gnm_dataset, tmp_path / "w", max_steps=2, waypoint_weights=w), TINY, progress=False)
    prov = json.loads((out / "config.json").read_text())["provenance"]
    assert prov["train_config"]["waypoint_weights"] == w  # recorded with the recipe
    with pytest.raises(Exception, match="predicts 10 waypoints"):
        Trainer(cfg(gnm_dataset, tmp_path / "x", waypoint_weights=[1.0, 2.0]), TINY, progress=False)
    args = _tiny_train_args(gnm_dataset, tmp_path / "c")
    assert cli_main([*args, "--waypoint-weights", "4,2,1,1,1,1,1,1,1,1"]) == 0
    assert cli_main([*args[:4], str(tmp_path / "e"), *args[5:], "--waypoint-weights", "4;2"]) == 2
    assert "comma-separated numbers" in capsys.readouterr().err


def test_pose_weights_train_are_recorded_and_checked(gnm_dataset, tmp_path, capsys):
    """--pose-weights reaches the loss (the same batch, another loss), is recorded with the recipe, and a bad value
    is refused before any data is read."""
    held = dict(max_steps=1, val_fraction=0.5)
    plain = Trainer(cfg(gnm_dataset, tmp_path / "p", **held), TINY, progress=False)
    weighted = Trainer(cfg(gnm_dataset, tmp_path / "q", pose_weights=[1, 4, 1, 4], **held), TINY, progress=False)
    a, b = plain.validate(), weighted.validate()  # the same weights (same seed), the same held-out pairs
    assert b["val_relative_pose"] > a["val_relative_pose"] > 0  # y and sin errors counted 4 times
    out = train(cfg(gnm_dataset, tmp_path / "w", max_steps=2, pose_weights=[1, 4, 1, 4]), TINY, progress=False)
    prov = json.loads((out / "config.json").read_text())["provenance"]
    assert prov["train_config"]["pose_weights"] == [1.0, 4.0, 1.0, 4.0]
    with pytest.raises(Exception, match="one each for x, y, cos, sin"):
        cfg(gnm_dataset, tmp_path / "x", pose_weights=[1.0, 2.0])
    args = _tiny_train_args(gnm_dataset, tmp_path / "c")
    assert cli_main([*args, "--pose-weights", "1,4,1,4"]) == 0
    assert cli_main([*args[:4], str(tmp_path / "e"), *args[5:], "--pose-weights", "1;4"]) == 2
    assert "4 comma-separated numbers" in capsys.readouterr().err


def test_backward_prob_trains_is_recorded_and_checked(gnm_dataset, tmp_path, capsys):
    out = train(cfg(gnm_dataset, tmp_path / "b", max_steps=2, backward_prob=0.5), TINY, progress=False)
    prov = json.loads((out / "config.json").read_text())["provenance"]
    assert prov["train_config"]["backward_prob"] == 0.5
    with pytest.raises(Exception, match="backward_prob must be in"):
        cfg(gnm_dataset, tmp_path / "x", backward_prob=1.5)
    args = _tiny_train_args(gnm_dataset, tmp_path / "c")
    assert cli_main([*args, "--backward-prob", "0.3"]) == 0
    assert cli_main([*args, "--resume", "--max-steps", "3", "--backward-prob", "0.6"]) == 2  # a resumed run keeps it
    assert "backward_prob" in capsys.readouterr().err


def test_cross_prob_trains_is_recorded_and_checked(gnm_dataset, tmp_path, capsys):
    pos = [read_traj_data(gnm_dataset / n / "traj_data.pkl")[0] for n in ("traj_000", "traj_001")]
    pairs = [[0, i, 1, i, float(np.linalg.norm(pos[0][i] - pos[1][i])) + 0.2] for i in range(0, 30, 2)]
    (gnm_dataset / "pairs.json").write_text(json.dumps({"trajectories": ["traj_000", "traj_001"], "pairs": pairs}))
    out = train(cfg(gnm_dataset, tmp_path / "x", max_steps=2, cross_prob=0.5), TINY, progress=False)
    prov = json.loads((out / "config.json").read_text())["provenance"]
    assert prov["train_config"]["cross_prob"] == 0.5
    with pytest.raises(Exception, match="cross_prob must be in"):
        cfg(gnm_dataset, tmp_path / "y", cross_prob=-0.1)
    args = _tiny_train_args(gnm_dataset, tmp_path / "c")
    assert cli_main([*args, "--cross-prob", "0.3"]) == 0
    assert cli_main([*args, "--resume", "--max-steps", "3"]) == 2  # a resumed run keeps it (0.3, not the default)
    assert "cross_prob" in capsys.readouterr().err
    (gnm_dataset / "pairs.json").unlink()
    assert cli_main([*_tiny_train_args(gnm_dataset, tmp_path / "d"), "--cross-prob", "0.3"]) == 2
    assert "pignav-demo pairs" in capsys.readouterr().err


def test_validation_metres_use_each_datasets_spacing(gnm_dataset, tmp_path):
    """wp1_err_m / dist_err_m convert each sample by its own dataset's spacing: a model that predicts zeros is as
    many metres off whatever spacing the data are normalised by."""
    import torch

    class Zeros(torch.nn.Module):
        config = TINY

        def forward(self, obs, goal, context=None):
            return {"waypoints": torch.zeros(len(obs), 10, 4), "distance": torch.zeros(len(obs))}

    errs = []
    for spacing in (0.25, 0.5):
        tr = Trainer(cfg(f"{gnm_dataset}:{spacing}", tmp_path / f"s{spacing}", val_fraction=0.5), TINY,
                     progress=False)  # fmt: skip
        tr.model = Zeros()
        val = tr.validate()
        errs.append((val["val_wp1_err_m"], val["val_dist_err_m"]))
    assert errs[0][0] > 0.05 and errs[0][1] > 0.1
    assert errs[1] == pytest.approx(errs[0], rel=1e-5)


def test_loss_weights_are_checked_before_decoding(gnm_dataset, tmp_path, capsys):
    from pignav_sdk import ConfigError

    with pytest.raises(ConfigError, match=">= 0"):
        cfg(gnm_dataset, tmp_path / "a", loss_weights={"distance": -1})
    with pytest.raises(ConfigError, match="nothing would train"):
        Trainer(cfg(gnm_dataset, tmp_path / "b", loss_weights={"waypoints": 0}), TINY.replace(heads=("waypoints",)),
                progress=False)  # fmt: skip
    assert not (gnm_dataset / ".pignav_cache").exists()  # refused before a frame was decoded
    args = ["train", "--data", str(gnm_dataset), "--out", str(tmp_path / "c"), "--size", "custom", "--width", "32",
            "--depth", "1", "--num-heads", "2", "--image-size", "32", "--patch-size", "8", "--max-steps", "1"]
    assert cli_main([*args, "--loss-weights", "{distance: 0.2}"]) == 2
    assert "not JSON" in capsys.readouterr().err
    assert cli_main([*args, "--loss-weights", "[0.2]"]) == 2
    assert "JSON object" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_spacing_of_the_trained_model(gnm_dataset, tmp_path, capsys):
    """--spacing sets the metres per output unit of the trained model, from a checkpoint --init too; frames at
    another spacing than the model's, with no --spacing, get a warning."""
    from pignav_sdk import ConfigError

    base = Policy.from_config(TINY, seed=3)
    base.save_pretrained(tmp_path / "base")
    common = dict(max_steps=1, init=str(tmp_path / "base"))
    train(cfg(f"{gnm_dataset}:0.5", tmp_path / "a", **common), None, progress=False)
    assert "0.5 m apart but the model outputs units of 0.25 m" in capsys.readouterr().err
    out = train(cfg(f"{gnm_dataset}:0.5", tmp_path / "b", spacing=0.5, **common), None, progress=False)
    assert "warning" not in capsys.readouterr().err
    assert Policy.from_pretrained(out).config.metric_waypoint_spacing == 0.5
    train(cfg(gnm_dataset, tmp_path / "c", **common), None, progress=False)  # 0.25 frames, 0.25 model: silent
    assert "warning" not in capsys.readouterr().err
    with pytest.raises(ConfigError, match="keeps them"):
        Trainer(cfg(f"{gnm_dataset}:0.5", tmp_path / "b", spacing=0.25, max_steps=2), None, progress=False)
    with pytest.raises(ConfigError, match="spacing must be"):
        cfg(gnm_dataset, tmp_path / "d", spacing=0)
    args = ["train", "--data", f"{gnm_dataset}:0.5", "--out", str(tmp_path / "e"), "--init", str(tmp_path / "base"),
            "--max-steps", "1", "--batch-size", "4", "--bf16", "off", "--spacing", "0.5"]
    assert cli_main(args) == 0 and "warning" not in capsys.readouterr().err
    assert Policy.from_pretrained(tmp_path / "e" / "last").config.metric_waypoint_spacing == 0.5


def test_resume_refuses_options_that_change_the_run(gnm_dataset, tmp_path, capsys):
    """A resumed run keeps its loss, samples and schedule: other weights, lr, seed or data are refused before any
    step, naming what differs; the run's checkpoint is left as it was; the same options resume, --max-steps may
    change."""
    out = tmp_path / "run"
    train(cfg(gnm_dataset, out, max_steps=1, pose_weights=[1, 2, 25, 25]), TINY, progress=False)
    before = (out / "last" / "model.safetensors").read_bytes()
    with pytest.raises(ConfigError, match=r"trained with --pose-weights 1,2,25,25 \(now --pose-weights unset\); "):
        train(cfg(gnm_dataset, out, max_steps=2), TINY, progress=False)
    with pytest.raises(ConfigError, match=r"with --lr 0.001 \(now --lr 0.0003\), --seed 0 \(now --seed 4\); "):
        train(cfg(gnm_dataset, out, max_steps=2, pose_weights=[1, 2, 25, 25], lr=3e-4, seed=4), TINY, progress=False)
    twice = cfg(gnm_dataset, out, max_steps=2, pose_weights=(1, 2, 25, 25))
    twice.data = [str(gnm_dataset)] * 2  # the same folder twice: twice the samples
    with pytest.raises(ConfigError, match=r"training samples, \d+ when .* started"):
        train(twice, TINY, progress=False)
    assert (out / "last" / "model.safetensors").read_bytes() == before
    train(cfg(gnm_dataset, out, max_steps=2, pose_weights=(1, 2, 25, 25)), TINY, progress=False)
    assert json.loads((out / "last" / "trainer_state.json").read_text())["global_step"] == 2
    weights = ["--loss-weights", '{"distance": 0.5}', "--pose-weights", "1,2,25,25", "--waypoint-weights",
               "5.49,1.5,1,1,1,1,1,1,1,1"]
    args = [*_tiny_train_args(gnm_dataset, tmp_path / "c"), *weights]
    assert cli_main(args) == 0
    assert cli_main([*args, "--resume", "--max-steps", "2"]) == 0
    assert cli_main([*args, "--resume", "--max-steps", "3", "--loss-weights", '{"distance": 0.2}']) == 2
    err = capsys.readouterr().err
    assert "--loss-weights '{\"distance\":0.5}' (now --loss-weights '{\"distance\":0.2}')" in err
    assert "--pose-weights" not in err and "--waypoint-weights" not in err


def test_val_data_is_a_fixed_validation_set(gnm_dataset, make_gnm_dataset, tmp_path, capsys):
    """--val-data validates on every trajectory of other folders and trains on all of --data: runs on different data
    score one model alike (their validation losses compare); a folder in both, a missing one, or --val-fraction
    beside it is refused; a resumed run keeps its set, also one saved before the option existed."""
    other = make_gnm_dataset(tmp_path / "other", num_traj=3, seed=7)
    third = make_gnm_dataset(tmp_path / "third", num_traj=4, seed=9)
    held = Trainer(cfg(gnm_dataset, tmp_path / "h", val_fraction=0.5), TINY, progress=False)
    fixed = Trainer(cfg(gnm_dataset, tmp_path / "a", val_data=[str(other)]), TINY, progress=False)
    assert len(fixed.train_set.trajectories) == 6 > len(held.train_set.trajectories)  # --data in full
    assert {t.name.split("#")[0] for t in fixed.val_set.trajectories} == {f"traj_{k:03d}" for k in range(3)}
    two = cfg(gnm_dataset, tmp_path / "b", val_data=str(other))
    two.data = [str(gnm_dataset), str(third)]
    more = Trainer(two, TINY, progress=False)
    assert len(more.train_set.trajectories) == 10  # other training data, the same validation set
    more.model.load_state_dict(fixed.model.state_dict())
    assert more.validate() == fixed.validate()
    assert fixed.validate() != held.validate()
    with pytest.raises(ConfigError, match="also in data: a validation set must be one the model is not trained on"):
        cfg(gnm_dataset, tmp_path / "c", val_data=[f"{gnm_dataset}:0.5"])
    with pytest.raises(ConfigError, match="at least one dataset folder"):
        cfg(gnm_dataset, tmp_path / "c", val_data=[])
    with pytest.raises(ConfigError, match="give one of them"):
        cfg(gnm_dataset, tmp_path / "c", val_data=[str(other)], val_fraction=0.1)
    with pytest.raises(ConfigError, match=r"--val-data\): \[.*nowhere'\] is not a folder"):
        cfg(gnm_dataset, tmp_path / "c", val_data=[str(tmp_path / "nowhere")])
    args = [*_tiny_train_args(gnm_dataset, tmp_path / "cli"), "--epochs", "1", "--steps-per-epoch", "1", "--val-data",
            str(other)]
    assert cli_main([*args, "--val-fraction", "0.1"]) == 2
    assert "give one of them" in capsys.readouterr().err
    assert cli_main(args) == 0
    rows = [json.loads(line) for line in (tmp_path / "cli" / "log.jsonl").read_text().splitlines()]
    assert any("val_loss" in r for r in rows)
    config = tmp_path / "cli" / "last" / "config.json"
    saved = json.loads(config.read_text())
    assert saved["provenance"]["train_config"]["val_data"] == [str(other)]
    assert saved["provenance"]["train_config"]["val_fraction"] == 0.0
    assert cli_main([*args[:-2], "--val-data", str(third), "--resume", "--max-steps", "2"]) == 2
    assert f"--val-data {other} (now --val-data {third})" in capsys.readouterr().err
    del saved["provenance"]["train_config"]["val_data"]  # as a run saved before --val-data existed
    config.write_text(json.dumps(saved))
    assert cli_main([*args, "--resume", "--max-steps", "2"]) == 2
    assert f"--val-data unset (now --val-data {other})" in capsys.readouterr().err
    saved["provenance"]["train_config"]["val_data"] = [str(other) + "/"]  # the same folder, written otherwise
    config.write_text(json.dumps(saved))
    assert cli_main([*args, "--resume", "--max-steps", "2"]) == 0


def test_cli_like_trains_a_checkpoints_shape_from_random_weights(gnm_dataset, tmp_path, capsys):
    args = _tiny_train_args(gnm_dataset, tmp_path / "a")
    assert cli_main([*args, "--spacing", "0.5", "--seed", "1"]) == 0
    src = tmp_path / "a" / "last"
    src_meta = json.loads((src / "config.json").read_text())
    like = ["train", "--data", str(gnm_dataset), "--max-steps", "1", "--batch-size", "4", "--bf16", "off",
            "--like", str(src)]
    assert cli_main([*like, "--out", str(tmp_path / "b")]) == 0  # no shape option: the checkpoint's whole shape
    meta = json.loads((tmp_path / "b" / "last" / "config.json").read_text())
    assert meta["config"] == src_meta["config"]  # width 32, depth 1, 32 px, patch 8, spacing 0.5
    assert meta["provenance"]["init"] == "random" and meta["provenance"]["train_config"]["like"] == str(src)
    assert meta["weights"]["sha256"] != src_meta["weights"]["sha256"]  # its weights were not loaded...
    assert cli_main([*args[:4], str(tmp_path / "s"), *args[5:], "--spacing", "0.5"]) == 0
    same = json.loads((tmp_path / "s" / "last" / "config.json").read_text())  # ...it is that shape given by hand
    assert meta["weights"]["sha256"] == same["weights"]["sha256"]
    assert cli_main([*like, "--out", str(tmp_path / "c"), "--depth", "2", "--heads", "waypoints"]) == 0
    changed = json.loads((tmp_path / "c" / "last" / "config.json").read_text())["config"]
    assert changed == {**src_meta["config"], "depth": 2, "heads": ["waypoints"]}
    # an option given at its default's value (patch 16, all heads) changes the shape too; not given, it does not
    assert cli_main([*like, "--out", str(tmp_path / "p"), "--patch-size", "16", "--heads",
                     "waypoints,relative_pose,distance,global_path"]) == 0  # fmt: skip
    patched = json.loads((tmp_path / "p" / "last" / "config.json").read_text())["config"]
    assert patched == {**src_meta["config"], "patch_size": 16}
    capsys.readouterr()
    assert cli_main([*like, "--out", str(tmp_path / "t"), "--size", "tiny"]) == 2  # the default's value, given
    assert "leave --size out" in capsys.readouterr().err
    assert cli_main([*like, "--out", str(tmp_path / "d"), "--init", str(src)]) == 2
    assert "--like and --init" in capsys.readouterr().err
    assert cli_main([*like, "--out", str(tmp_path / "e"), "--size", "small"]) == 2
    assert "leave --size out" in capsys.readouterr().err
    assert cli_main([*like, "--out", str(tmp_path / "f"), "--num-heads", "3"]) == 2  # 32 wide: not divisible by 3
    assert "divisible" in capsys.readouterr().err
    assert cli_main([*like[:-1], str(tmp_path / "nope"), "--out", str(tmp_path / "g")]) == 2
    assert not any((tmp_path / n).exists() for n in "defgt")  # refused before a folder was made
