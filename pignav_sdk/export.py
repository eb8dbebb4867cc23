"""ONNX export of a policy's network, checked against onnxruntime.

The exported graph is the float32 `PigNavModel` itself: inputs ``obs`` and ``goal``, (B, 3, S, S) float32
*preprocessed* images (`pignav_sdk.preprocess.preprocess_images`: centre crop, resize, normalise), B
dynamic; outputs one per enabled head in *normalised* units, as `PigNavModel.forward` names them:
``waypoints`` (B, N, 4), ``relative_pose`` (B, 4), ``distance`` (B,), ``global_path`` (B, N, 4).
Metres are ``position * metric_waypoint_spacing``; the graph's metadata carries the spacing and the whole
checkpoint config (``pignav_config``, JSON), so a runtime without this SDK can preprocess and convert. A
checkpoint's ``distance_calibration`` (in that config) is not part of the graph: map the metric distance through
its knots yourself (piecewise linear, `pignav_sdk.calibration`), as `Policy` does.

onnx and onnxruntime are optional: ``pip install 'pignav-sdk[onnx]'``.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from .errors import PigNavError
from .policy import Policy
from .preprocess import preprocess_images

INSTALL_HINT = "install the optional ONNX dependencies: pip install 'pignav-sdk[onnx]' (onnx and onnxruntime)"


class ExportError(PigNavError):
    """ONNX export failed, or onnxruntime's outputs do not match torch's."""


@dataclass(frozen=True)
class ExportReport:
    """What `export_onnx` wrote and how closely onnxruntime reproduces torch (normalised units)."""

    path: Path
    outputs: tuple[str, ...]
    max_abs_diff: float | None
    onnxruntime_version: str | None
    opset: int


def _require(module: str) -> Any:
    try:
        return __import__(module)
    except ImportError:
        raise ExportError(f"ONNX export needs the {module!r} package; {INSTALL_HINT}") from None


class _Graph(nn.Module):
    """The model with a tuple output, in `config.heads` order (ONNX graphs have positional outputs)."""

    def __init__(self, model: nn.Module) -> None:
        super().__init__()
        self.model = model
        self.names = tuple(model.config.heads)

    def forward(self, obs: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.model(obs, goal)
        return tuple(out[name] for name in self.names)


def onnx_session(path: str | os.PathLike, *, threads: int | None = None) -> Any:
    """An onnxruntime CPU `InferenceSession` for `path` (`threads`: intra-op threads, default ORT's choice)."""
    ort = _require("onnxruntime")
    options = ort.SessionOptions()
    if threads:
        options.intra_op_num_threads = threads
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def export_onnx(
    policy: Policy,
    path: str | os.PathLike,
    *,
    opset: int = 17,
    check: bool = True,
    atol: float = 1e-4,
    rtol: float = 1e-3,
) -> ExportReport:
    """Write `policy`'s float32 network to `path` (.onnx) and, with `check`, compare onnxruntime to torch.

    The check runs both on a batch of 3 random preprocessed frames (exercising the dynamic batch axis) and
    raises `ExportError` unless ``|ort - torch| <= atol + rtol * |torch|`` everywhere.
    Returns an `ExportReport`. Needs the ``onnx`` extra (onnx, onnxruntime).
    """
    if policy.config.context_frames:
        raise ExportError(
            f"this checkpoint takes {policy.config.context_frames} context frames; ONNX export covers "
            "checkpoints without context (config.context_frames = 0) only, for now"
        )
    onnx = _require("onnx")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = policy.model
    graph = _Graph(model).eval()
    S = policy.config.image_size
    device = next(model.parameters()).device
    example = (torch.zeros(1, 3, S, S, device=device), torch.zeros(1, 3, S, S, device=device))
    names = graph.names
    axes = {"obs": {0: "batch"}, "goal": {0: "batch"}, **{n: {0: "batch"} for n in names}}
    was_training = model.training
    model.eval()
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            torch.onnx.export(
                graph, example, str(path), dynamo=False, opset_version=opset, input_names=["obs", "goal"],
                output_names=list(names), dynamic_axes=axes, do_constant_folding=True,
            )  # fmt: skip
    except Exception as exc:  # the exporter raises many types; the message is what matters
        raise ExportError(f"torch.onnx.export failed for {path}: {exc}") from exc
    finally:
        model.train(was_training)
    proto = onnx.load(str(path))
    meta = {
        "pignav_config": policy.config.to_json(),
        "metric_waypoint_spacing": str(policy.config.metric_waypoint_spacing),
        "inputs": "obs, goal: (B, 3, S, S) float32, preprocessed (centre crop, resize, normalise)",
        "outputs": "normalised units; positions * metric_waypoint_spacing = metres",
    }
    for key, value in meta.items():
        proto.metadata_props.add(key=key, value=value)
    onnx.save(proto, str(path))
    onnx.checker.check_model(str(path))

    max_diff, ort_version = None, None
    if check:
        ort = _require("onnxruntime")
        ort_version = ort.__version__
        max_diff = check_onnx(policy, path, atol=atol, rtol=rtol)
    return ExportReport(path, names, max_diff, ort_version, opset)


def check_onnx(policy: Policy, path: str | os.PathLike, *, atol: float = 1e-4, rtol: float = 1e-3) -> float:
    """Run the ONNX file and the float32 torch model on the same 3 random frames; -> max |difference|.

    Raises `ExportError` if any output differs by more than ``atol + rtol * |torch|``.
    """
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) for _ in range(6)]
    S, pre = policy.config.image_size, policy.config.preprocess
    obs, _ = preprocess_images(frames[:3], S, pre)
    goal, _ = preprocess_images(frames[3:], S, pre)
    device = next(policy.model.parameters()).device
    with torch.inference_mode():
        ref = {k: v.float().cpu() for k, v in policy.model(obs.to(device), goal.to(device)).items()}
    session = onnx_session(path)
    names = [o.name for o in session.get_outputs()]
    got = dict(zip(names, session.run(None, {"obs": obs.numpy(), "goal": goal.numpy()}), strict=True))
    worst = 0.0
    for name, expected in ref.items():
        e = expected.float().numpy()
        diff = np.abs(got[name] - e)
        worst = max(worst, float(diff.max()))
        if not np.all(diff <= atol + rtol * np.abs(e)):
            raise ExportError(
                f"{path}: onnxruntime output {name!r} differs from torch by up to {float(diff.max()):.3g} "
                f"(allowed {atol} + {rtol} * |value|); the export is not faithful"
            )
    return worst


def export_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The metadata `export_onnx` stored in an ONNX file (``pignav_config`` parsed back to a dict)."""
    onnx = _require("onnx")
    proto = onnx.load(str(path), load_external_data=False)
    meta = {p.key: p.value for p in proto.metadata_props}
    if "pignav_config" in meta:
        meta["pignav_config"] = json.loads(meta["pignav_config"])
    return meta
