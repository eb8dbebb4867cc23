"""Image coercion, crop, resize and normalisation: the one preprocessing path of the SDK.

Inference (`Policy.step`), batched scoring, training and the demo all call `preprocess_images`.

Accepted inputs, for one image or a batch:

* numpy ``uint8`` H x W x 3, RGB (the canonical form), or B x H x W x 3;
* numpy ``float16/32/64`` in [0, 1], same shapes;
* ``PIL.Image`` (converted to RGB with ``Image.convert("RGB")``: grayscale and RGBA PIL images work);
* ``torch.Tensor`` 3 x H x W or B x 3 x H x W, uint8 or float in [0, 1];
* a list or tuple of any of the above (a batch; sizes may differ);
* BGR frames straight from OpenCV with ``color_order="bgr"``.

Non-contiguous arrays (``frame[:, :, ::-1]``, crops) are fine. Anything else raises
`InvalidInputError` naming the argument, what it received and what is accepted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import torch

from .config import PreprocessConfig
from .errors import InvalidInputError

#: Largest accepted image side in pixels; larger images are refused before any resize.
MAX_IMAGE_SIDE = 8192

ACCEPTED = (
    "RGB uint8 numpy H x W x 3 (or B x H x W x 3), float numpy in [0, 1], PIL.Image, "
    "torch.Tensor 3 x H x W (or B x 3 x H x W), or a list of these"
)


def _fail(name: str, problem: str, fix: str = "") -> InvalidInputError:
    msg = f"{name}: {problem}. Accepted: {ACCEPTED}."
    return InvalidInputError(msg + (f" {fix}" if fix else ""))


def _describe(x: Any) -> str:
    if isinstance(x, np.ndarray | torch.Tensor):
        return f"{type(x).__name__} of shape {tuple(x.shape)} and dtype {x.dtype}"
    return type(x).__name__


def _check_side(name: str, H: int, W: int) -> None:
    if max(H, W) > MAX_IMAGE_SIDE:
        raise _fail(
            name,
            f"image of {W} x {H} pixels exceeds the {MAX_IMAGE_SIDE} px limit per side",
            "Downscale it first (cv2.resize).",
        )


def _is_pil(x: Any) -> bool:
    return type(x).__module__.startswith("PIL.") and hasattr(x, "convert")


def _tensor_to_numpy(t: torch.Tensor, name: str) -> np.ndarray:
    if t.ndim not in (3, 4) or t.shape[-3] != 3:
        raise _fail(
            name,
            f"got a {_describe(t)}",
            "torch tensors must be channel-first, 3 x H x W or B x 3 x H x W; "
            "for H x W x 3 data pass a numpy array instead.",
        )
    _check_side(name, t.shape[-2], t.shape[-1])
    t = t.detach().cpu()
    if t.is_floating_point() and t.dtype != torch.float32 and t.dtype != torch.float64:
        t = t.float()
    arr = t.numpy()
    return np.moveaxis(arr, -3, -1)  # (..., H, W, 3), a view


def _split(images: Any, name: str) -> tuple[list[np.ndarray], bool]:
    """-> (list of H x W x C arrays, whether the input was a batch)."""
    if isinstance(images, Sequence) and not isinstance(images, str | bytes):
        if len(images) == 0:
            raise _fail(name, "got an empty list")
        out = []
        for i, item in enumerate(images):
            if isinstance(item, PreparedImages):
                raise InvalidInputError(
                    f"{name}[{i}]: PreparedImages cannot be mixed into a list of images; pass them on their own, "
                    "or join several with PreparedImages.concat([...])"
                )
            arrays, batched = _split(item, f"{name}[{i}]")
            if batched:
                raise _fail(f"{name}[{i}]", f"got a batch ({_describe(item)}) inside a list")
            out.extend(arrays)
        return out, True
    if _is_pil(images):
        W, H = images.size
        _check_side(name, H, W)
        return [np.asarray(images.convert("RGB"))], False
    if isinstance(images, torch.Tensor):
        images = _tensor_to_numpy(images, name)
    if not isinstance(images, np.ndarray):
        raise _fail(name, f"got {_describe(images)}")
    if images.ndim == 4:
        if images.shape[0] == 0:
            raise _fail(name, f"got an empty batch ({_describe(images)})")
        return list(images), True
    if images.ndim == 3:
        return [images], False
    if images.ndim == 2:
        raise _fail(
            name,
            f"got a single-channel (grayscale) {_describe(images)}",
            "Convert it to RGB first, e.g. cv2.cvtColor(img, cv2.COLOR_GRAY2RGB).",
        )
    raise _fail(name, f"got a {_describe(images)} (rank {images.ndim})")


def _check_image(img: np.ndarray, name: str) -> np.ndarray:
    """Validate one H x W x C array; -> float32 [0, 1] or uint8 H x W x 3 array (maybe a view)."""
    H, W, C = img.shape
    if C != 3:
        fixes = {
            1: "Convert it to RGB first, e.g. cv2.cvtColor(img, cv2.COLOR_GRAY2RGB).",
            4: "Drop the alpha channel first: img[..., :3].",
        }
        hint = fixes.get(C, "")
        if C not in (1, 4) and img.shape[0] in (1, 3, 4):
            hint = "numpy images must be channel-last (H x W x 3); try np.moveaxis(img, 0, -1)."
        raise _fail(name, f"expected 3 colour channels, got a {_describe(img)}", hint)
    if H == 0 or W == 0:
        raise _fail(name, f"got an empty image ({_describe(img)})")
    _check_side(name, H, W)
    if img.dtype == np.uint8:
        return img
    if img.dtype in (np.float16, np.float32, np.float64):
        img = img.astype(np.float32, copy=False)
        if not np.isfinite(img).all():
            raise _fail(name, f"got NaN or Inf values in a {_describe(img)}")
        lo, hi = float(img.min()), float(img.max())
        if lo < -1e-3 or hi > 1 + 1e-3:
            raise _fail(
                name,
                f"float images must be in [0, 1], got values in [{lo:.3g}, {hi:.3g}]",
                "For 0-255 data, pass img.astype(np.uint8) or img / 255.",
            )
        return np.clip(img, 0.0, 1.0)
    raise _fail(
        name,
        f"unsupported dtype {img.dtype}",
        "Use uint8 (0-255) or float in [0, 1]; e.g. img.astype(np.uint8) for 8-bit data.",
    )


def _crop_resize(img: np.ndarray, size: int, crop: str) -> np.ndarray:
    H, W = img.shape[:2]
    if crop == "center" and H != W:
        side = min(H, W)
        top, left = (H - side) // 2, (W - side) // 2
        img = img[top : top + side, left : left + side]
    if img.shape[0] == size and img.shape[1] == size:
        return np.ascontiguousarray(img)
    interp = cv2.INTER_AREA if img.shape[0] > size else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(img), (size, size), interpolation=interp)


def load_images(
    images: Any, *, name: str = "image", color_order: str = "rgb"
) -> tuple[list[np.ndarray], bool]:
    """Validate and coerce any accepted input to a list of RGB H x W x 3 arrays (uint8 or float32 [0, 1]).

    Returns the list and whether the input was a batch.
    """
    if color_order not in ("rgb", "bgr"):
        raise InvalidInputError(
            f"{name}: color_order must be 'rgb' or 'bgr' (OpenCV frames), got {color_order!r}"
        )
    arrays, batched = _split(images, name)
    out = []
    for i, img in enumerate(arrays):
        img = _check_image(img, f"{name}[{i}]" if batched else name)
        out.append(img[..., ::-1] if color_order == "bgr" else img)
    return out, batched


def preprocess_images(
    images: Any,
    image_size: int,
    config: PreprocessConfig,
    *,
    name: str = "image",
    color_order: str = "rgb",
) -> tuple[torch.Tensor, bool]:
    """Any accepted image input -> ((B, 3, S, S) float32 normalised tensor, whether it was a batch).

    Each image is centre-cropped to a square (``config.crop == "center"``), resized to
    `image_size` with OpenCV (area when shrinking, bilinear when enlarging), scaled to [0, 1] and
    normalised with ``config.mean`` / ``config.std``.
    """
    arrays, batched = load_images(images, name=name, color_order=color_order)
    resized = [_crop_resize(img, image_size, config.crop) for img in arrays]
    if all(r.dtype == np.uint8 for r in resized):
        batch = torch.from_numpy(np.stack(resized)).float().div_(255.0)
    else:
        batch = torch.from_numpy(np.stack([_to_unit_float(r) for r in resized]))
    mean = torch.tensor(config.mean, dtype=torch.float32)
    std = torch.tensor(config.std, dtype=torch.float32)
    batch = batch.sub_(mean).div_(std)  # (B, S, S, 3)
    return batch.permute(0, 3, 1, 2).contiguous(), batched  # (B, 3, S, S)


@dataclass(frozen=True, eq=False)
class PreparedImages:
    """Images already preprocessed for one model input size and preprocessing (see `Policy.prepare`).

    Pass it wherever `Policy.step` / `Policy.step_batch` take images, as ``obs`` or ``goal``: the crop,
    resize and normalisation are then skipped. Worth it for images used many times, such as the nodes
    of a topological map scored at every step. Index it like a list: ``prepared[3]`` is one image,
    ``prepared[2:10]`` or ``prepared[[0, 5, 7]]`` a batch.

    Attributes:
        tensor: (B, 3, S, S) float32 model input, normalised (B x 3 x S x S x 4 bytes of memory).
        image_size: S, the side it was resized to.
        preprocess: the preprocessing it went through.
        batched: whether it stands for a batch (False: one image, B == 1).
    """

    tensor: torch.Tensor
    image_size: int
    preprocess: PreprocessConfig
    batched: bool = True

    def __len__(self) -> int:
        return int(self.tensor.shape[0])

    def __getitem__(self, index: Any) -> PreparedImages:
        if isinstance(index, int | np.integer):
            n = len(self)
            if not -n <= int(index) < n:
                raise IndexError(f"PreparedImages index {int(index)} out of range for {n} images")
            return PreparedImages(self.tensor[int(index)][None], self.image_size, self.preprocess, False)
        if isinstance(index, slice):
            t = self.tensor[index]
        else:
            idx = np.asarray(index)
            if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
                raise IndexError(f"PreparedImages takes an int, a slice or a 1-D list of ints, got {index!r}")
            t = self.tensor[torch.from_numpy(idx.astype(np.int64))]
        if t.shape[0] == 0:
            raise IndexError("PreparedImages: the selection is empty")
        return PreparedImages(t, self.image_size, self.preprocess, True)

    @classmethod
    def concat(cls, parts: Sequence[PreparedImages]) -> PreparedImages:
        """One batch of several `PreparedImages` (all made for the same input), in order."""
        if not parts:
            raise InvalidInputError("PreparedImages.concat: nothing to join")
        first = parts[0]
        for p in parts[1:]:
            if p.image_size != first.image_size or p.preprocess != first.preprocess:
                raise InvalidInputError("PreparedImages.concat: the parts were prepared for different model inputs")
        return cls(torch.cat([p.tensor for p in parts]), first.image_size, first.preprocess, True)

    def __repr__(self) -> str:
        return f"PreparedImages({len(self)} x 3 x {self.image_size} x {self.image_size}, batched={self.batched})"


def _to_unit_float(img: np.ndarray) -> np.ndarray:
    return img.astype(np.float32) / 255.0 if img.dtype == np.uint8 else img.astype(np.float32, copy=False)


def black_frame_normalized(config: PreprocessConfig) -> torch.Tensor:
    """(3,) float32: a black pixel after `preprocess_images` (bit for bit): the value of every pixel of a context
    frame the robot does not have ("no such frame")."""
    mean = torch.tensor(config.mean, dtype=torch.float32)
    std = torch.tensor(config.std, dtype=torch.float32)
    return torch.zeros(3, dtype=torch.float32).sub_(mean).div_(std)
