import hashlib
import json
import pickle

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file

import pignav_sdk.checkpoint as ckpt_mod
from pignav_sdk import (
    CheckpointError,
    CheckpointFormatError,
    CheckpointIntegrityError,
    CheckpointNotFoundError,
    Policy,
    StateDictMismatchError,
    list_pretrained,
    load_vit_weights,
)
from pignav_sdk.checkpoint import FORMAT_VERSION, load_checkpoint, resolve


@pytest.fixture
def ckpt(tmp_path, tiny_config):
    """A freshly saved tiny checkpoint directory."""
    Policy.from_config(tiny_config(), seed=0).save_pretrained(tmp_path / "ckpt")
    return tmp_path / "ckpt"


def _meta(ckpt):
    return json.loads((ckpt / "config.json").read_text())


def _write_meta(ckpt, meta):
    (ckpt / "config.json").write_text(json.dumps(meta))


def _rewrite_tensors(ckpt, edit):
    """Change the tensors of a checkpoint and fix the sha256, so that only strict matching can object."""
    tensors = load_file(ckpt / "model.safetensors")
    edit(tensors)
    save_file(tensors, ckpt / "model.safetensors")
    meta = _meta(ckpt)
    meta["weights"]["sha256"] = hashlib.sha256((ckpt / "model.safetensors").read_bytes()).hexdigest()
    _write_meta(ckpt, meta)


def test_checkpoint_layout(ckpt, tiny_config):
    # No temporary files are left behind by the atomic writes.
    assert sorted(p.name for p in ckpt.iterdir()) == ["config.json", "model.safetensors"]
    meta = _meta(ckpt)
    assert meta["format_version"] == FORMAT_VERSION == 1
    assert meta["config"] == tiny_config().to_dict()
    data = (ckpt / "model.safetensors").read_bytes()
    assert meta["weights"]["file"] == "model.safetensors"
    assert meta["weights"]["sha256"] == hashlib.sha256(data).hexdigest()
    policy = Policy.from_pretrained(ckpt)
    assert meta["weights"]["num_parameters"] == policy.model.num_parameters()
    assert meta["provenance"] == {"init": "random", "seed": 0}
    with safe_open(ckpt / "model.safetensors", "pt") as f:
        assert f.metadata() == {"format": "pt"}
        assert set(f.keys()) == set(policy.model.state_dict())
        assert all(f.get_tensor(k).dtype == torch.float32 for k in f.keys())


def test_bfloat16_policy_saves_float32(tmp_path, ckpt):
    Policy.from_pretrained(ckpt, dtype="bfloat16").save_pretrained(tmp_path / "again")
    original = (ckpt / "model.safetensors").read_bytes()
    assert (tmp_path / "again" / "model.safetensors").read_bytes() == original


def test_saving_is_reproducible(tmp_path, ckpt):
    # Same weights, same bytes, same sha256 (safetensors' metadata map has a random order: one entry).
    policy = Policy.from_pretrained(ckpt)
    original = (ckpt / "model.safetensors").read_bytes()
    for i in range(8):
        policy.save_pretrained(tmp_path / f"copy{i}")
        assert (tmp_path / f"copy{i}" / "model.safetensors").read_bytes() == original


def test_config_json_path_resolves_to_its_directory(ckpt):
    assert resolve(ckpt / "config.json") == ckpt
    assert resolve(ckpt / "model.safetensors") == ckpt


def test_missing_tensor(ckpt):
    _rewrite_tensors(ckpt, lambda t: t.pop("heads.distance.mlp.4.bias"))
    with pytest.raises(StateDictMismatchError, match=r"missing 1: heads\.distance\.mlp\.4\.bias") as info:
        Policy.from_pretrained(ckpt)
    assert info.value.missing == ["heads.distance.mlp.4.bias"]
    assert str(ckpt) in str(info.value)


def test_unexpected_tensor(ckpt):
    _rewrite_tensors(ckpt, lambda t: t.update({"heads.speed.weight": torch.zeros(3)}))
    with pytest.raises(StateDictMismatchError, match=r"unexpected 1: heads\.speed\.weight") as info:
        Policy.from_pretrained(ckpt)
    assert info.value.unexpected == ["heads.speed.weight"]


@pytest.mark.parametrize(
    ("key", "shape", "model_shape"),
    [("blocks.0.mlp.fc1.weight", (64, 32), (128, 32)), ("pos_embed", (1, 1 + 25, 32), (1, 1 + 16, 32))],
)
def test_mis_shaped_tensor(ckpt, key, shape, model_shape):
    # pos_embed too: it is resampled only when the caller asks for another image_size.
    _rewrite_tensors(ckpt, lambda t: t.update({key: torch.zeros(shape)}))
    with pytest.raises(StateDictMismatchError, match="mis-shaped 1") as info:
        Policy.from_pretrained(ckpt)
    expected = f"{key}: {shape} in {ckpt}, {model_shape} in model"
    assert info.value.mismatched == [expected]
    assert expected in str(info.value) and "config.json" in str(info.value)


def test_truncated_file(ckpt):
    weights = ckpt / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-100])
    with pytest.raises(CheckpointIntegrityError, match="sha256.*truncated"):
        Policy.from_pretrained(ckpt)
    # Even with a matching hash, a truncated file does not load.
    meta = _meta(ckpt)
    meta["weights"]["sha256"] = hashlib.sha256(weights.read_bytes()).hexdigest()
    _write_meta(ckpt, meta)
    with pytest.raises(CheckpointIntegrityError, match="not a readable safetensors file"):
        Policy.from_pretrained(ckpt)


def test_hash_mismatch(ckpt):
    weights = ckpt / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[-3] ^= 0xFF  # one flipped byte inside a tensor: still a valid safetensors file
    weights.write_bytes(bytes(data))
    with pytest.raises(CheckpointIntegrityError, match="sha256 is .* config.json expects") as info:
        Policy.from_pretrained(ckpt)
    assert "model.safetensors" in str(info.value)


@pytest.mark.parametrize("version", [2, 0, "1", None, True, 1.5])
def test_unknown_format_version(ckpt, version):
    meta = _meta(ckpt)
    meta["format_version"] = version
    _write_meta(ckpt, meta)
    with pytest.raises(CheckpointFormatError, match=f"format_version {version!r} is not supported"):
        Policy.from_pretrained(ckpt)


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (lambda m: "{not json", "is not valid JSON"),
        (lambda m: b"\xff\xfe\x00garbage", "is not valid JSON"),
        (lambda m: [1, 2, 3], "must hold a JSON object"),
        (lambda m: {k: v for k, v in m.items() if k != "config"}, "missing the 'config' section"),
        (lambda m: {k: v for k, v in m.items() if k != "weights"}, "missing the 'weights' section"),
        (lambda m: {**m, "weights": {"file": "model.safetensors"}}, "must give the file's 'sha256'"),
        (lambda m: {**m, "config": {**m["config"], "width": -1}}, "invalid model config: width must be"),
        (lambda m: {**m, "config": {**m["config"], "dropout": 0.1}}, r"unknown field\(s\) \['dropout'\]"),
        (lambda m: {**m, "config": "tiny"}, "invalid model config"),
        (lambda m: {**m, "config": {**m["config"], "preprocess": {"mean": "x"}}}, "preprocess.mean"),
        (lambda m: {**m, "weights": {**m["weights"], "file": "model.pth"}}, "not .safetensors"),
        (lambda m: {**m, "weights": {**m["weights"], "file": "../x.safetensors"}}, "a file name inside"),
        (lambda m: {**m, "provenance": "me"}, "'provenance' must be a JSON object"),
    ],
)
def test_malformed_config_json(ckpt, edit, problem):
    new = edit(_meta(ckpt))
    if isinstance(new, bytes):
        (ckpt / "config.json").write_bytes(new)
    elif isinstance(new, str):
        (ckpt / "config.json").write_text(new)
    else:
        _write_meta(ckpt, new)
    with pytest.raises(CheckpointFormatError, match=problem) as info:
        Policy.from_pretrained(ckpt)
    assert "config.json" in str(info.value)


def test_missing_directory_lists_bundled_names(tmp_path):
    with pytest.raises(CheckpointNotFoundError, match="no checkpoint directory or bundled") as info:
        Policy.from_pretrained(tmp_path / "nope")
    assert "Bundled: " in str(info.value)
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, CheckpointError)


def test_directory_without_config_or_weights(tmp_path, ckpt):
    (tmp_path / "empty").mkdir()
    with pytest.raises(CheckpointNotFoundError, match="has no config.json"):
        Policy.from_pretrained(tmp_path / "empty")
    (ckpt / "model.safetensors").unlink()
    with pytest.raises(CheckpointNotFoundError, match="no weights file model.safetensors"):
        Policy.from_pretrained(ckpt)


def test_bundled_names(monkeypatch, tmp_path, tiny_config, obs, goal):
    root = tmp_path / "bundled"
    Policy.from_config(tiny_config(), seed=0).save_pretrained(root / "pignav-test-bundled")
    (root / "not-a-checkpoint").mkdir()
    monkeypatch.setattr(ckpt_mod, "bundled_dir", lambda: root)
    assert list_pretrained() == ["pignav-test-bundled"]
    policy = Policy.from_pretrained("pignav-test-bundled")
    assert policy.provenance["path"] == str(root / "pignav-test-bundled")
    listing = r"'pignav-sim-apt9'.*Bundled: \['pignav-test-bundled'\]"
    with pytest.raises(CheckpointNotFoundError, match=listing):
        Policy.from_pretrained("pignav-sim-apt9")


def test_installed_bundled_folder_is_readable():
    names = list_pretrained()
    assert isinstance(names, list)
    for name in names:  # every bundled checkpoint loads strictly
        assert load_checkpoint(name).path.name == name


class _Exploit:
    """Unpickling this creates a marker file: proof that something was unpickled."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.mark.parametrize("suffix", [".pth", ".pt", ".bin", ".ckpt", ".pkl"])
def test_pickle_is_refused_without_unpickling(tmp_path, suffix):
    marker = tmp_path / "unpickled.marker"
    evil = tmp_path / f"model{suffix}"
    if suffix == ".pkl":
        evil.write_bytes(pickle.dumps({"model": _Exploit(marker)}, protocol=2))
    else:
        torch.save({"model": _Exploit(marker)}, evil)
    # Control: the payload does work when unpickled.
    pickle.loads(pickle.dumps(_Exploit(tmp_path / "control.marker"))).close()
    assert (tmp_path / "control.marker").exists()

    with pytest.raises(CheckpointFormatError, match="pickle-based file; from_pretrained never unpickles"):
        Policy.from_pretrained(evil)
    assert not marker.exists()


def test_pickle_disguised_as_safetensors_is_refused(tmp_path, ckpt):
    marker = tmp_path / "unpickled.marker"
    weights = ckpt / "model.safetensors"
    weights.write_bytes(pickle.dumps(_Exploit(marker), protocol=2))
    meta = _meta(ckpt)
    meta["weights"]["sha256"] = hashlib.sha256(weights.read_bytes()).hexdigest()
    _write_meta(ckpt, meta)
    with pytest.raises(CheckpointIntegrityError, match="not a readable safetensors file"):
        Policy.from_pretrained(ckpt)
    assert not marker.exists()
    # A directory of pickles (no config.json) is not a checkpoint either.
    (tmp_path / "pickles").mkdir()
    torch.save(_Exploit(marker), tmp_path / "pickles" / "model.pth")
    with pytest.raises(CheckpointNotFoundError, match="has no config.json"):
        Policy.from_pretrained(tmp_path / "pickles")
    assert not marker.exists()


def test_vit_import_reads_pth_with_weights_only(tmp_path, tiny_config):
    from pignav_sdk import PigNavModel

    marker = tmp_path / "unpickled.marker"
    evil = tmp_path / "mae_pretrain_vit_base.pth"
    torch.save({"model": _Exploit(marker)}, evil)  # a torch zip file whose pickle would run code
    with pytest.raises(CheckpointFormatError, match=r"torch.load\(weights_only=True\)"):
        load_vit_weights(PigNavModel(tiny_config()), evil)
    assert not marker.exists()


def test_empty_name():
    with pytest.raises(CheckpointNotFoundError, match="empty checkpoint name"):
        Policy.from_pretrained("")


def test_describe_camera_in_the_robot_frame():
    describe_camera = ckpt_mod.describe_camera
    assert describe_camera({"hfov_deg": 120, "forward_m": -0.35, "height_m": 0.55, "renderer": "x"}) == (
        "120 deg field of view, 0.35 m behind the robot's centre, 0.55 m up, level")
    assert describe_camera({"hfov_deg": 90.0, "forward_m": 0.2, "height_m": 0.55}).startswith(
        "90 deg field of view, 0.2 m ahead of the robot's centre")
    for not_a_record in (None, [], {"hfov_deg": 90}, {"hfov_deg": "wide", "forward_m": 0, "height_m": 1}):
        assert describe_camera(not_a_record) is None
    assert describe_camera({"fov": 90}, other_records=True) == (
        'recorded, but not as hfov_deg / forward_m / height_m: {"fov": 90}')
    assert describe_camera(None, other_records=True) is None
    assert describe_camera({"hfov_deg": 90.0, "forward_m": 0.2, "height_m": 0.55}, other_records=True).startswith("90")


def test_code_version_names_the_package_and_the_checkout_it_runs_from(monkeypatch):
    import subprocess
    from pathlib import Path

    from pignav_sdk import __version__

    v = ckpt_mod.code_version()
    assert v["pignav_sdk"] == __version__
    root = Path(ckpt_mod.__file__).resolve().parents[1]
    if (root / ".git").exists():  # an editable install from a clone (as CI runs): its commit, read by git itself
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert v["git_commit"] == head.strip() and len(v["git_commit"]) == 40 and isinstance(v["git_dirty"], bool)

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(ckpt_mod.subprocess, "run", no_git)
    assert ckpt_mod.code_version() == {"pignav_sdk": __version__}  # without git: the version alone, no error
