"""Procedural textures for the simulated apartments (numpy + OpenCV only, deterministic).

Every texture is described by a small plain-data :class:`TextureSpec` (a kind, a seed and a palette) and
rendered by :func:`render_texture` into an RGB ``uint8`` array of shape ``(size, size, 3)``. The same spec
always gives the same bytes, so a scene description (JSON) plus this module reproduces every pixel.

Textures tile seamlessly enough for walls and floors: the scene maps them with UV coordinates in metres
divided by ``TextureSpec.tile_m`` (one texture repeat every ``tile_m`` metres).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

TEXTURE_SIZE = 128  # px, square; TinyRenderer samples textures without mipmaps, so small is fine

KINDS = (
    "plain",
    "stripes",
    "dots",
    "diamonds",
    "tiles",
    "wood",
    "carpet",
    "fabric",
    "poster",
    "checker",
    "bricks",
)


@dataclass(frozen=True)
class TextureSpec:
    """Plain-data description of one procedural texture.

    Attributes:
        kind: one of :data:`KINDS`.
        seed: integer seed for the pattern's random details.
        colors: 2-4 RGB colours (0-255) used by the pattern, first is the background.
        tile_m: metres covered by one repeat of the texture when mapped on a surface.
    """

    kind: str
    seed: int
    colors: tuple[tuple[int, int, int], ...] = field(default_factory=tuple)
    tile_m: float = 1.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["colors"] = [list(c) for c in self.colors]
        return d

    @staticmethod
    def from_dict(d: dict) -> TextureSpec:
        return TextureSpec(
            kind=d["kind"],
            seed=int(d["seed"]),
            colors=tuple(tuple(int(v) for v in c) for c in d["colors"]),
            tile_m=float(d["tile_m"]),
        )


def _col(c: tuple[int, int, int]) -> tuple[int, int, int]:
    return (int(c[0]), int(c[1]), int(c[2]))


def _noise(rng: np.random.Generator, n: int, amp: float) -> np.ndarray:
    """Smooth, tileable-ish noise (n x n x 1) in [-amp, amp]."""
    small = rng.uniform(-1.0, 1.0, size=(8, 8)).astype(np.float32)
    big = cv2.resize(np.tile(small, (3, 3)), (3 * n, 3 * n), interpolation=cv2.INTER_CUBIC)[n : 2 * n, n : 2 * n]
    fine = rng.uniform(-0.3, 0.3, size=(n, n)).astype(np.float32)
    return ((big + fine) * amp)[..., None]


def render_texture(spec: TextureSpec, size: int = TEXTURE_SIZE) -> np.ndarray:
    """Render ``spec`` to an RGB ``uint8`` image of shape ``(size, size, 3)``; pure function of the spec."""
    if spec.kind not in KINDS:
        raise ValueError(f"unknown texture kind {spec.kind!r}; expected one of {', '.join(KINDS)}")
    rng = np.random.default_rng(spec.seed)
    cols = list(spec.colors) or [(200, 200, 200), (120, 120, 120)]
    while len(cols) < 4:
        cols.append(tuple(int(v * 0.7) for v in cols[len(cols) - 1]))
    bg, c1, c2, c3 = (_col(c) for c in cols[:4])
    n = size
    img = np.zeros((n, n, 3), np.uint8)
    img[:] = bg
    k = spec.kind
    if k == "plain":
        pass
    elif k == "stripes":
        period = int(rng.choice([16, 32, 64]))
        width = max(2, int(period * rng.uniform(0.15, 0.5)))
        for x in range(0, n, period):
            img[:, x : x + width] = c1
            if rng.uniform() < 0.5:
                img[:, x + width : x + width + 2] = c2
    elif k == "dots":
        period = int(rng.choice([16, 32]))
        r = max(2, int(period * rng.uniform(0.15, 0.3)))
        for yy in range(period // 2, n, period):
            off = period // 2 if (yy // period) % 2 else 0
            for xx in range(off, n + period, period):
                cv2.circle(img, (xx % n, yy), r, c1, -1, lineType=cv2.LINE_AA)
    elif k == "diamonds":
        period = int(rng.choice([32, 64]))
        h = period // 2
        for yy in range(0, n + period, period):
            for xx in range(0, n + period, period):
                pts = np.array([[xx, yy - h], [xx + h, yy], [xx, yy + h], [xx - h, yy]], np.int32)
                cv2.polylines(img, [pts], True, c1, 2, lineType=cv2.LINE_AA)
                cv2.circle(img, (xx, yy), 3, c2, -1)
    elif k == "tiles":
        period = int(rng.choice([32, 64]))
        for yy in range(0, n, period):
            for xx in range(0, n, period):
                shade = c1 if ((xx + yy) // period) % 2 and rng.uniform() < 0.5 else bg
                img[yy : yy + period, xx : xx + period] = shade
        img[::period, :] = c2
        img[:, ::period] = c2
        img[period - 1 :: period, :] = c2
        img[:, period - 1 :: period] = c2
    elif k == "checker":
        period = int(rng.choice([16, 32]))
        yy, xx = np.mgrid[0:n, 0:n]
        img[((yy // period + xx // period) % 2) == 1] = c1
    elif k == "bricks":
        bh, bw = 16, 32
        for row, yy in enumerate(range(0, n, bh)):
            off = (bw // 2) * (row % 2)
            for xx in range(-bw, n + bw, bw):
                col = c1 if rng.uniform() < 0.7 else c3
                cv2.rectangle(img, (xx + off + 1, yy + 1), (xx + off + bw - 2, yy + bh - 2), col, -1)
    elif k == "wood":
        yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
        plank = int(rng.choice([16, 32]))
        freq = rng.uniform(0.15, 0.35)
        phase = rng.uniform(0, 6.28, size=n // plank + 1)[(yy // plank).astype(int)]
        grain = 0.5 + 0.5 * np.sin(xx * freq * 0.2 + phase + 2.0 * np.sin(yy * 0.15))
        a = np.array(bg, np.float32)
        b = np.array(c1, np.float32)
        img = (a * (1 - grain[..., None]) + b * grain[..., None]).astype(np.uint8)
        img[::plank, :] = c2
    elif k == "carpet":
        pass  # background + strong noise below
    elif k == "fabric":
        yy, xx = np.mgrid[0:n, 0:n]
        weave = ((xx // 4 + yy // 4) % 2).astype(bool)
        img[weave] = c1
    elif k == "poster":
        img[:] = c3
        m = n // 10
        cv2.rectangle(img, (m, m), (n - m, n - m), bg, -1)
        for _ in range(int(rng.integers(3, 7))):
            shape = int(rng.integers(0, 3))
            col = _col(cols[int(rng.integers(1, 4))])
            cx, cy = (int(v) for v in rng.integers(2 * m, n - 2 * m, size=2))
            s = int(rng.integers(n // 10, n // 4))
            if shape == 0:
                cv2.circle(img, (cx, cy), s, col, -1, lineType=cv2.LINE_AA)
            elif shape == 1:
                cv2.rectangle(img, (cx - s, cy - s // 2), (cx + s, cy + s // 2), col, -1)
            else:
                pts = np.array([[cx, cy - s], [cx + s, cy + s], [cx - s, cy + s]], np.int32)
                cv2.fillPoly(img, [pts], col, lineType=cv2.LINE_AA)
        return img
    amp = {"carpet": 40.0, "plain": 6.0, "wood": 8.0}.get(k, 10.0)
    out = img.astype(np.float32) + _noise(rng, n, amp)
    return np.clip(out, 0, 255).astype(np.uint8)


def random_palette(rng: np.random.Generator, n: int = 4, *, light: bool = True) -> tuple[tuple[int, int, int], ...]:
    """``n`` RGB colours around a random hue; ``light`` biases towards wall-like pastel colours."""
    hue = float(rng.uniform(0, 180))
    cols = []
    for i in range(n):
        h = (hue + (i * rng.uniform(10, 60))) % 180
        s = rng.uniform(40, 120) if light else rng.uniform(80, 220)
        v = rng.uniform(170, 240) if light and i == 0 else rng.uniform(70, 220)
        hsv = np.array([[[h, s, v]]], np.uint8)
        rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0]
        cols.append((int(rgb[0]), int(rgb[1]), int(rgb[2])))
    return tuple(cols)
