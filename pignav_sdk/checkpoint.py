"""Checkpoint directories: ``config.json`` + ``model.safetensors`` (+ ``MODEL_CARD.md``).

``config.json``::

    {
      "format_version": 1,
      "config": { ...PigNavConfig.to_dict()... },
      "weights": {"file": "model.safetensors", "sha256": "<hex>", "num_parameters": 1234},
      "provenance": { free-form: how the weights were made }
    }

Loading is strict: the sha256 must match, and every tensor must be present, expected and of the
right shape. Pickle files are never read here.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import tempfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_safetensors_bytes
from safetensors.torch import save as save_safetensors_bytes

from .config import PigNavConfig
from .errors import (
    CheckpointFormatError,
    CheckpointIntegrityError,
    CheckpointNotFoundError,
    ConfigError,
    StateDictMismatchError,
)
from .modeling.vit import resize_pos_embed

FORMAT_VERSION = 1
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
PICKLE_SUFFIXES = (".pt", ".pth", ".bin", ".pkl", ".pickle", ".ckpt", ".tar")


@dataclass
class Checkpoint:
    """A checkpoint read from disk: its config, its tensors and the rest of ``config.json``."""

    config: PigNavConfig
    state_dict: dict[str, torch.Tensor]
    path: Path
    sha256: str
    provenance: dict[str, Any] = field(default_factory=dict)


def bundled_dir() -> Path:
    """Folder of the bundled checkpoints (``models/`` in the repo, ``pignav_sdk/bundled`` installed)."""
    return Path(str(resources.files("pignav_sdk.bundled")))


def list_bundled() -> list[str]:
    """Names of the checkpoints shipped with the package, usable in `Policy.from_pretrained`."""
    root = bundled_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / CONFIG_FILE).is_file())


def resolve(name_or_path: str | os.PathLike) -> Path:
    """A checkpoint directory, or the name of a bundled checkpoint -> its directory."""
    text = os.fspath(name_or_path)
    if not text.strip():
        raise CheckpointNotFoundError(
            f"empty checkpoint name; pass a directory written by save_pretrained or one of {list_bundled()}"
        )
    path = Path(text).expanduser()
    if path.is_file():
        if path.suffix.lower() in PICKLE_SUFFIXES:
            raise CheckpointFormatError(
                f"{text} is a pickle-based file; from_pretrained never unpickles. "
                "Convert foreign ViT weights with pignav_sdk.load_vit_weights "
                "(torch.load(weights_only=True)), or pass a checkpoint directory written by save_pretrained."
            )
        if path.name in (CONFIG_FILE, WEIGHTS_FILE):
            return path.parent
        raise CheckpointFormatError(
            f"{text} is a file; pass the checkpoint directory that holds {CONFIG_FILE} and {WEIGHTS_FILE}"
        )
    if path.is_dir():
        if not (path / CONFIG_FILE).is_file():
            raise CheckpointNotFoundError(
                f"{text} has no {CONFIG_FILE}; is it a checkpoint directory written by save_pretrained?"
            )
        return path
    bundled = bundled_dir() / text
    if "/" not in text and (bundled / CONFIG_FILE).is_file():
        return bundled
    names = list_bundled()
    raise CheckpointNotFoundError(
        f"no checkpoint directory or bundled checkpoint named {text!r}. "
        f"Bundled: {names if names else 'none'}; or pass a directory written by save_pretrained."
    )


def describe_camera(camera: object, *, other_records: bool = False) -> str | None:
    """A camera record in words: ``provenance["camera"]`` as `pignav train` writes it (the data's camera), an eval
    JSON's ``config["camera"]`` or any mapping with ``hfov_deg``, ``forward_m`` and ``height_m`` (robot frame,
    degrees and metres; extra keys ignored), e.g. "120 deg field of view, 0.35 m behind the robot's centre,
    0.55 m up, level". None when `camera` is not such a mapping (not recorded, or recorded some other way);
    with ``other_records``, a mapping recorded some other way is described as such ("recorded, but not as ...")
    instead, and only a missing record gives None."""
    if not isinstance(camera, dict):
        return None
    try:
        fwd, hfov, height = (float(camera[k]) for k in ("forward_m", "hfov_deg", "height_m"))
    except (KeyError, TypeError, ValueError):
        if other_records:
            return "recorded, but not as hfov_deg / forward_m / height_m: " + json.dumps(camera, sort_keys=True)
        return None
    where = f"{fwd:g} m ahead of the robot's centre" if fwd >= 0 else f"{-fwd:g} m behind the robot's centre"
    return f"{hfov:g} deg field of view, {where}, {height:g} m up, level"


def code_version() -> dict[str, Any]:
    """The code that is running, for the provenance of what it writes (checkpoints, datasets): the package version,
    and where the package is a git checkout of this project (an editable install), its commit and whether its code
    (``pignav_sdk/``, ``demo/``, ``pyproject.toml``) differs from that commit. Never raises: without git, or from a
    wheel, only the version."""
    from . import __version__

    info: dict[str, Any] = {"pignav_sdk": __version__}
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists() or not (root / "pyproject.toml").is_file():
        return info

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
                              check=True).stdout.strip()  # fmt: skip

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", "pignav_sdk", "demo", "pyproject.toml")
    except (OSError, subprocess.SubprocessError):
        return info
    info.update(git_commit=commit, git_dirty=bool(dirty))
    return info


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_checkpoint(
    directory: str | os.PathLike,
    config: PigNavConfig,
    state_dict: dict[str, torch.Tensor],
    *,
    provenance: dict[str, Any] | None = None,
    num_parameters: int | None = None,
) -> Path:
    """Write ``config.json`` and ``model.safetensors`` (atomically) into `directory`; returns it.

    `num_parameters` is what ``config.json`` records (the model's `num_parameters()`: learned tensors, not
    buffers such as BatchNorm's running statistics); None: every tensor's elements."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().to("cpu", torch.float32).contiguous() for k, v in state_dict.items()}
    # One metadata entry only: safetensors writes the metadata map in a random order, so a second
    # entry would make the bytes (and the sha256) of identical weights differ from save to save.
    data = save_safetensors_bytes(tensors, metadata={"format": "pt"})
    meta = {
        "format_version": FORMAT_VERSION,
        "config": config.to_dict(),
        "weights": {
            "file": WEIGHTS_FILE,
            "sha256": sha256_bytes(data),
            "num_parameters": int(num_parameters if num_parameters is not None
                                  else sum(t.numel() for t in tensors.values())),  # fmt: skip
        },
        "provenance": provenance or {},
    }
    _atomic_write(directory / WEIGHTS_FILE, data)
    _atomic_write(directory / CONFIG_FILE, (json.dumps(meta, indent=2) + "\n").encode())
    return directory


def read_config(directory: Path) -> dict[str, Any]:
    """Parse and check ``config.json`` (format version, required keys)."""
    path = directory / CONFIG_FILE
    try:
        meta = json.loads(path.read_bytes().decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointFormatError(f"{path} is not valid JSON ({exc})") from None
    except OSError as exc:
        raise CheckpointFormatError(f"{path} cannot be read ({exc})") from None
    if not isinstance(meta, dict):
        raise CheckpointFormatError(f"{path} must hold a JSON object")
    version = meta.get("format_version")
    if type(version) is not int or version != FORMAT_VERSION:
        raise CheckpointFormatError(
            f"{path}: format_version {version!r} is not supported by this pignav_sdk "
            f"(it reads version {FORMAT_VERSION}); upgrade pignav-sdk or re-export the checkpoint"
        )
    for key in ("config", "weights"):
        if key not in meta:
            raise CheckpointFormatError(f"{path}: missing the {key!r} section")
    weights = meta["weights"]
    if not isinstance(weights, dict) or not isinstance(weights.get("sha256"), str):
        raise CheckpointFormatError(f"{path}: 'weights' must give the file's 'sha256' as a hex string")
    file = weights.get("file", WEIGHTS_FILE)
    if not isinstance(file, str) or Path(file).name != file or file in ("", ".", ".."):
        raise CheckpointFormatError(
            f"{path}: weights 'file' must be a file name inside the checkpoint directory, got {file!r}"
        )
    return meta


def _model_config(directory: Path, meta: dict[str, Any]) -> PigNavConfig:
    try:
        return PigNavConfig.from_dict(meta["config"])
    except (ConfigError, TypeError, ValueError) as exc:
        raise CheckpointFormatError(f"{directory / CONFIG_FILE}: invalid model config: {exc}") from None


def load_config(name_or_path: str | os.PathLike) -> PigNavConfig:
    """A checkpoint's model config (bundled name or directory), checked as `load_checkpoint` checks it, without
    reading its weights."""
    directory = resolve(name_or_path)
    return _model_config(directory, read_config(directory))


def load_checkpoint(name_or_path: str | os.PathLike) -> Checkpoint:
    """Resolve, read and verify a checkpoint (hash, safetensors header). Does not build a model."""
    directory = resolve(name_or_path)
    meta = read_config(directory)
    config = _model_config(directory, meta)
    weights = directory / meta["weights"].get("file", WEIGHTS_FILE)
    if weights.suffix != ".safetensors":
        raise CheckpointFormatError(
            f"{directory / CONFIG_FILE}: weights file {weights.name!r} is not .safetensors; "
            "only safetensors weights are loaded, never pickles"
        )
    if not weights.is_file():
        raise CheckpointNotFoundError(f"{directory} has {CONFIG_FILE} but no weights file {weights.name}")
    data = weights.read_bytes()
    digest = sha256_bytes(data)
    if digest != meta["weights"]["sha256"]:
        raise CheckpointIntegrityError(
            f"{weights} sha256 is {digest[:16]}..., config.json expects {meta['weights']['sha256'][:16]}...: "
            "the file is truncated, corrupted or was replaced. Re-copy or re-save the checkpoint."
        )
    try:
        state = load_safetensors_bytes(data)
    except (SafetensorError, ValueError, RuntimeError) as exc:
        raise CheckpointIntegrityError(
            f"{weights} is not a readable safetensors file ({exc}); it may be truncated or corrupted"
        ) from None
    provenance = meta.get("provenance") or {}
    if not isinstance(provenance, dict):
        raise CheckpointFormatError(f"{directory / CONFIG_FILE}: 'provenance' must be a JSON object")
    return Checkpoint(config, state, directory, digest, provenance)


def match_state_dict(
    model: torch.nn.Module,
    state: dict[str, torch.Tensor],
    *,
    source: str = "checkpoint",
    resize_pos_embed_to_model: bool = True,
) -> dict[str, torch.Tensor]:
    """Check `state` against `model` strictly.

    With `resize_pos_embed_to_model` (for loading at another ``image_size`` than the checkpoint's),
    a ``pos_embed`` of another grid is resampled to the model's grid first; pass ``False`` when the
    model was built from the checkpoint's own config, so that a differently shaped ``pos_embed`` is
    a mismatch like any other tensor (`Policy.from_pretrained` and ``pignav info`` do).

    Raises `StateDictMismatchError` naming every missing, unexpected or mis-shaped tensor.
    """
    expected = model.state_dict()
    state = dict(state)
    pe, pe_model = state.get("pos_embed"), expected.get("pos_embed")
    pe_differs = pe is not None and pe_model is not None and pe.shape != pe_model.shape
    if resize_pos_embed_to_model and pe_differs:
        if pe.ndim == 3 and pe.shape[-1] == pe_model.shape[-1]:
            grid = int(round((pe_model.shape[1] - 1) ** 0.5))
            try:
                state["pos_embed"] = resize_pos_embed(pe, grid)
            except ValueError:
                pass  # reported as a shape mismatch below
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    mismatched = sorted(
        f"{k}: {tuple(state[k].shape)} in {source}, {tuple(expected[k].shape)} in model"
        for k in set(state) & set(expected)
        if state[k].shape != expected[k].shape
    )
    if missing or unexpected or mismatched:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)}: {_head(missing)}")
        if unexpected:
            parts.append(f"unexpected {len(unexpected)}: {_head(unexpected)}")
        if mismatched:
            parts.append(f"mis-shaped {len(mismatched)}: {_head(mismatched)}")
        raise StateDictMismatchError(
            f"{source} does not match the model ({'; '.join(parts)}). "
            "Check that config.json describes these weights.",
            missing=missing,
            unexpected=unexpected,
            mismatched=mismatched,
        )
    return state


def _head(items: list[str], n: int = 6) -> str:
    shown = ", ".join(items[:n])
    return shown + (f", ... (+{len(items) - n} more)" if len(items) > n else "")
