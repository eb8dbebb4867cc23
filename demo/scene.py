"""Procedural apartments: integer seed -> a plain-data scene description (boxes, props, textures).

World frame: x east, y north, z up, metres; the apartment occupies ``bounds = (0, 0, W, H)`` with the floor at
z = 0. Everything is axis-aligned boxes (walls, floors, ceilings, furniture made of boxes, posters), a few
``pybullet_data`` props as landmarks, and procedural textures (:mod:`pignav_demo.textures`).

The description is plain data (:meth:`SceneDescription.to_dict` -> JSON) so that other consumers (the
PyBullet :class:`~pignav_demo.robot.World`, the web viewer, the occupancy grid) draw exactly the same
geometry. The same seed always gives byte-identical JSON and texture pixels (:meth:`Scene.digest`).

Layout: a corridor crosses the apartment from west to east; rooms line both sides of it, each with a
doorway to the corridor and sometimes a second doorway to a neighbour. Seed 0 is the demo's default
apartment; other seeds are unseen layouts (the zero-shot setting).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from .textures import TextureSpec, random_palette, render_texture

SCENE_VERSION = 1
WALL_HEIGHT = 2.5  # m
WALL_T = 0.06  # m, thickness of one room's wall slab (two slabs between neighbouring rooms)
DOOR_HEIGHT = 2.1  # m
ROBOT_HEIGHT = 0.7  # m, boxes whose bottom is above this do not block the robot (door lintels, cabinets)
PLAN_MARGIN = 0.10  # m, extra clearance that the planner keeps beyond the robot's radius
ROBOT_RADIUS = 0.37  # m, radius of the circle enclosing the (scaled) Husky footprint


class SceneError(ValueError):
    """A scene cannot be generated from the given arguments (e.g. a seed that is not an integer)."""


def _r(v: float) -> float:
    """Round to 0.1 mm so that the JSON is stable across platforms."""
    return round(float(v), 4)


@dataclass(frozen=True)
class Box:
    """An axis-aligned textured box in the world frame.

    Attributes:
        center: (x, y, z) metres.
        size: (sx, sy, sz) full extents, metres.
        texture: key into :attr:`SceneDescription.textures`.
        obstacle: whether it blocks the robot (walls, furniture; not floors, rugs, posters, lintels).
        fit: map the texture once per face (posters, screens) instead of tiling it every ``tile_m`` metres.
        name: what it is (``"wall"``, ``"floor"``, ``"bed"``...), for viewers and debugging.
    """

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    texture: str
    obstacle: bool = True
    fit: bool = False
    name: str = ""

    def rect(self) -> tuple[float, float, float, float]:
        """2D footprint ``(x0, y0, x1, y1)`` in metres."""
        (x, y, _), (sx, sy, _) = self.center, self.size
        return (x - sx / 2, y - sy / 2, x + sx / 2, y + sy / 2)

    def to_dict(self) -> dict:
        return {
            "center": list(self.center),
            "size": list(self.size),
            "texture": self.texture,
            "obstacle": self.obstacle,
            "fit": self.fit,
            "name": self.name,
        }


@dataclass(frozen=True)
class Prop:
    """A ``pybullet_data`` model used as a landmark.

    Attributes:
        urdf: path relative to ``pybullet_data.getDataPath()``.
        position: (x, y, z) of the model's base, metres, world frame.
        yaw: rotation about z, radians, counter-clockwise.
        scale: PyBullet ``globalScaling``.
        footprint: (x0, y0, x1, y1) blocked floor rectangle in metres, or ``None`` when it stands on furniture.
    """

    urdf: str
    position: tuple[float, float, float]
    yaw: float
    scale: float
    footprint: tuple[float, float, float, float] | None = None

    def to_dict(self) -> dict:
        return {
            "urdf": self.urdf,
            "position": list(self.position),
            "yaw": self.yaw,
            "scale": self.scale,
            "footprint": None if self.footprint is None else list(self.footprint),
        }


@dataclass(frozen=True)
class Room:
    """A room (or the corridor): ``rect = (x0, y0, x1, y1)`` in metres, ``kind`` e.g. ``"kitchen"``."""

    name: str
    kind: str
    rect: tuple[float, float, float, float]


@dataclass(frozen=True)
class Door:
    """A doorway: the opening's rectangle ``(x0, y0, x1, y1)`` through the walls, and the two rooms it joins."""

    rect: tuple[float, float, float, float]
    rooms: tuple[str, str]


@dataclass
class SceneDescription:
    """Everything needed to rebuild one apartment, as plain data (see the module docstring for frames)."""

    seed: int
    bounds: tuple[float, float, float, float]
    rooms: list[Room]
    doors: list[Door]
    boxes: list[Box]
    props: list[Prop]
    textures: dict[str, TextureSpec]
    wall_height: float = WALL_HEIGHT
    version: int = SCENE_VERSION

    def to_dict(self) -> dict:
        """JSON-ready dict; keys and lists are in a fixed order."""
        return {
            "version": self.version,
            "seed": self.seed,
            "bounds": list(self.bounds),
            "wall_height": self.wall_height,
            "rooms": [{"name": r.name, "kind": r.kind, "rect": list(r.rect)} for r in self.rooms],
            "doors": [{"rect": list(d.rect), "rooms": list(d.rooms)} for d in self.doors],
            "boxes": [b.to_dict() for b in self.boxes],
            "props": [p.to_dict() for p in self.props],
            "textures": {k: self.textures[k].to_dict() for k in sorted(self.textures)},
        }

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys, no whitespace): byte-identical for the same seed."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    @staticmethod
    def from_dict(d: dict) -> SceneDescription:
        """Inverse of :meth:`to_dict`."""
        t3 = lambda v: tuple(float(x) for x in v)  # noqa: E731
        return SceneDescription(
            seed=int(d["seed"]),
            bounds=t3(d["bounds"]),
            rooms=[Room(r["name"], r["kind"], t3(r["rect"])) for r in d["rooms"]],
            doors=[Door(t3(x["rect"]), tuple(x["rooms"])) for x in d["doors"]],
            boxes=[
                Box(t3(b["center"]), t3(b["size"]), b["texture"], b["obstacle"], b["fit"], b["name"])
                for b in d["boxes"]
            ],
            props=[
                Prop(p["urdf"], t3(p["position"]), float(p["yaw"]), float(p["scale"]),
                     None if p["footprint"] is None else t3(p["footprint"]))
                for p in d["props"]
            ],
            textures={k: TextureSpec.from_dict(v) for k, v in d["textures"].items()},
            wall_height=float(d["wall_height"]),
            version=int(d["version"]),
        )

    def obstacle_rects(self) -> list[tuple[float, float, float, float]]:
        """2D rectangles ``(x0, y0, x1, y1)`` (metres) that block the robot: obstacle boxes reaching below
        :data:`ROBOT_HEIGHT` and props standing on the floor."""
        rects = [b.rect() for b in self.boxes if b.obstacle and b.center[2] - b.size[2] / 2 < ROBOT_HEIGHT]
        rects += [p.footprint for p in self.props if p.footprint is not None]
        return rects

    def room_at(self, x: float, y: float) -> Room | None:
        """The room containing the point (x, y) metres, or ``None`` outside the apartment."""
        for r in self.rooms:
            if r.rect[0] <= x < r.rect[2] and r.rect[1] <= y < r.rect[3]:
                return r
        return None


@dataclass
class Scene:
    """A scene description plus its rendered texture images (RGB uint8, keyed like ``description.textures``)."""

    description: SceneDescription

    @cached_property
    def textures(self) -> dict[str, np.ndarray]:
        return {k: render_texture(s) for k, s in sorted(self.description.textures.items())}

    @property
    def seed(self) -> int:
        return self.description.seed

    def digest(self) -> str:
        """sha256 over the canonical JSON and every texture's bytes: equal digests mean identical scenes."""
        h = hashlib.sha256(self.description.to_json().encode())
        for k, img in self.textures.items():
            h.update(k.encode())
            h.update(np.ascontiguousarray(img).tobytes())
        return h.hexdigest()

    def occupancy(self, resolution: float = 0.05) -> OccupancyGrid:
        """Occupancy grid of this scene; see :func:`occupancy_grid`."""
        return occupancy_grid(self.description, resolution)


# ---------------------------------------------------------------------------------------------------------
# Occupancy grid


@dataclass
class OccupancyGrid:
    """A 2D occupancy grid in the world frame.

    Attributes:
        occupied: (H, W) bool; row i covers y in [origin_y + i*res, origin_y + (i+1)*res), column j likewise x.
        resolution: metres per cell.
        origin: (x, y) metres of the corner of cell (0, 0).
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def world_to_cell(self, x, y):
        """World metres -> integer (row, col) (arrays or scalars); may be outside the grid."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(int)
        row = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(int)
        return row, col

    def cell_to_world(self, row, col):
        """Cell indices -> world (x, y) of the cell centres, metres."""
        x = self.origin[0] + (np.asarray(col) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(row) + 0.5) * self.resolution
        return x, y

    @cached_property
    def clearance(self) -> np.ndarray:
        """(H, W) float32: distance in metres from each cell to the nearest occupied cell's boundary
        (0 inside obstacles)."""
        free = (~self.occupied).astype(np.uint8)
        dt = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        return np.maximum(dt - 0.5, 0.0).astype(np.float32) * self.resolution

    def clearance_at(self, x, y) -> np.ndarray:
        """Clearance (metres) at world points; 0 outside the grid."""
        row, col = self.world_to_cell(x, y)
        h, w = self.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.zeros(np.shape(row), np.float32)
        out[inside] = self.clearance[row[inside], col[inside]] if np.ndim(row) else self.clearance[row, col]
        return out

    def clearance_gradient(self, x: float, y: float) -> np.ndarray:
        """(2,) world-frame direction of growing clearance at a point, away from the nearest obstacle: central
        differences of :meth:`clearance_at` over one cell (not normalised; zeros where clearance is flat)."""
        h = self.resolution
        c = self.clearance_at(x + np.array([h, -h, 0.0, 0.0]), y + np.array([0.0, 0.0, h, -h]))
        return np.array([c[0] - c[1], c[2] - c[3]], dtype=float)

    def to_image(self) -> np.ndarray:
        """(H, W, 3) uint8 picture: free white, occupied dark; row 0 is the *bottom* (south) of the map."""
        img = np.full(self.occupied.shape + (3,), 255, np.uint8)
        img[self.occupied] = (60, 60, 60)
        return img


def occupancy_grid(desc: SceneDescription, resolution: float = 0.05, pad: float = 0.5) -> OccupancyGrid:
    """Rasterize the scene's obstacle footprints (walls, furniture, floor props) into a grid.

    Args:
        desc: the scene.
        resolution: metres per cell (0.05 recommended).
        pad: metres of occupied border added around the apartment's bounds.
    """
    if not resolution > 0:
        raise SceneError(f"resolution must be > 0 metres, got {resolution!r}")
    x0, y0, x1, y1 = desc.bounds
    ox, oy = x0 - pad, y0 - pad
    w = int(np.ceil((x1 - x0 + 2 * pad) / resolution))
    h = int(np.ceil((y1 - y0 + 2 * pad) / resolution))
    occ = np.ones((h, w), bool)
    # inside of the apartment is free unless an obstacle covers it
    occ[_rect_slice((x0, y0, x1, y1), ox, oy, resolution, h, w, grow=False)] = False
    for rect in desc.obstacle_rects():
        occ[_rect_slice(rect, ox, oy, resolution, h, w, grow=True)] = True
    return OccupancyGrid(occ, resolution, (ox, oy))


def _rect_slice(rect, ox, oy, res, h, w, grow: bool):
    """Cells touched by the rectangle (grow=True, conservative) or fully inside it (grow=False)."""
    rx0, ry0, rx1, ry1 = rect
    eps = 1e-6
    if grow:
        c0, c1 = int(np.floor((rx0 - ox) / res + eps)), int(np.ceil((rx1 - ox) / res - eps))
        r0, r1 = int(np.floor((ry0 - oy) / res + eps)), int(np.ceil((ry1 - oy) / res - eps))
    else:
        c0, c1 = int(np.ceil((rx0 - ox) / res - eps)), int(np.floor((rx1 - ox) / res + eps))
        r0, r1 = int(np.ceil((ry0 - oy) / res - eps)), int(np.floor((ry1 - oy) / res + eps))
    return slice(max(r0, 0), min(r1, h)), slice(max(c0, 0), min(c1, w))


# ---------------------------------------------------------------------------------------------------------
# Furniture: compositions of boxes in a local frame, footprint x in [-w/2, w/2], y in [0, d], back at y = 0.

Part = tuple[tuple[float, float, float], tuple[float, float, float], str]  # (center, size, material)


def _legs(w: float, d: float, h: float, t: float, mat: str, y0: float = 0.0) -> list[Part]:
    return [((sx * (w / 2 - t / 2), y0 + (t / 2 if sy < 0 else d - t / 2), h / 2), (t, t, h), mat)
            for sx in (-1, 1) for sy in (-1, 1)]


def _table(rng, w, d, h=0.75, mat="wood_a") -> list[Part]:
    return [((0, d / 2, h - 0.025), (w, d, 0.05), mat)] + _legs(w, d, h - 0.05, 0.06, "metal")


def _furniture(kind: str, rng: np.random.Generator) -> tuple[float, float, list[Part], float]:
    """Return (width, depth, parts, top_height) for a furniture ``kind``."""
    u = rng.uniform
    if kind == "bed":
        w, d = float(rng.choice([1.4, 1.6, 1.8])), 2.05
        parts = [((0, d / 2, 0.18), (w, d, 0.36), "wood_b"),
                 ((0, d / 2 + 0.05, 0.46), (w - 0.08, d - 0.2, 0.2), "fabric_a"),
                 ((0, 0.04, 0.55), (w, 0.08, 1.1), "wood_b"),
                 ((-w / 4, 0.3, 0.6), (w / 2 - 0.1, 0.3, 0.12), "white"),
                 ((w / 4, 0.3, 0.6), (w / 2 - 0.1, 0.3, 0.12), "white")]
        return w, d, parts, 0.56
    if kind == "nightstand":
        return 0.45, 0.4, [((0, 0.2, 0.28), (0.45, 0.4, 0.56), "wood_a"),
                           ((0, 0.401, 0.4), (0.35, 0.01, 0.12), "white")], 0.56
    if kind == "wardrobe":
        w, h = float(rng.choice([1.2, 1.5, 1.8])), 2.0
        parts = [((0, 0.3, h / 2), (w, 0.6, h), "wood_b"),
                 ((-w / 4, 0.605, h / 2 + 0.05), (w / 2 - 0.04, 0.02, h - 0.2), "wood_a"),
                 ((w / 4, 0.605, h / 2 + 0.05), (w / 2 - 0.04, 0.02, h - 0.2), "wood_a")]
        return w, 0.62, parts, h
    if kind == "sofa":
        w, d = float(u(1.8, 2.4)), 0.9
        parts = [((0, d / 2, 0.21), (w, d, 0.42), "fabric_b"),
                 ((0, 0.1, 0.5), (w, 0.2, 1.0 - 0.15), "fabric_b"),
                 ((-w / 2 + 0.1, d / 2, 0.31), (0.2, d, 0.62), "fabric_b"),
                 ((w / 2 - 0.1, d / 2, 0.31), (0.2, d, 0.62), "fabric_b"),
                 ((-w / 4 + 0.05, 0.55, 0.47), (w / 2 - 0.3, 0.6, 0.1), "fabric_a"),
                 ((w / 4 - 0.05, 0.55, 0.47), (w / 2 - 0.3, 0.6, 0.1), "fabric_a")]
        return w, d, parts, 0.47
    if kind == "tv":
        w = float(u(1.4, 1.9))
        parts = [((0, 0.22, 0.25), (w, 0.44, 0.5), "wood_a"),
                 ((0, 0.1, 0.87), (1.2, 0.06, 0.7), "black"),
                 ((0, 0.131, 0.87), (1.1, 0.002, 0.62), "screen")]
        return w, 0.45, parts, 0.5
    if kind == "bookshelf":
        w, h, d = float(rng.choice([0.9, 1.2])), 1.8, 0.35
        parts: list[Part] = [((-w / 2 + 0.02, d / 2, h / 2), (0.04, d, h), "wood_a"),
                             ((w / 2 - 0.02, d / 2, h / 2), (0.04, d, h), "wood_a"),
                             ((0, 0.01, h / 2), (w, 0.02, h), "wood_a")]
        for k in range(5):
            z = 0.02 + k * 0.42
            parts.append(((0, d / 2, z), (w - 0.08, d, 0.04), "wood_a"))
            if k < 4:
                x = -w / 2 + 0.06
                while x < w / 2 - 0.1:
                    bw, bh = float(u(0.03, 0.07)), float(u(0.22, 0.34))
                    parts.append(((x + bw / 2, d / 2, z + 0.02 + bh / 2), (bw, d * 0.8, bh),
                                  f"book_{int(rng.integers(0, 4))}"))
                    x += bw + 0.005
        return w, d, parts, h
    if kind == "counter":
        w = float(u(2.0, 3.0))
        parts = [((0, 0.3, 0.43), (w, 0.6, 0.86), "cabinet"),
                 ((0, 0.31, 0.88), (w + 0.02, 0.62, 0.04), "stone"),
                 ((0, 0.18, 1.85), (w, 0.35, 0.7), "cabinet"),
                 ((w / 4, 0.3, 0.905), (0.5, 0.4, 0.01), "metal")]
        return w, 0.62, parts, 0.9
    if kind == "fridge":
        return 0.7, 0.7, [((0, 0.35, 0.9), (0.7, 0.7, 1.8), "white"),
                          ((0.28, 0.705, 1.1), (0.03, 0.02, 0.5), "metal")], 1.8
    if kind == "dining":
        tw, td = float(u(1.2, 1.6)), 0.85
        w, d = tw + 1.0, td + 1.0
        parts = [((p[0][0], p[0][1] + 0.5, p[0][2]), p[1], p[2]) for p in _table(rng, tw, td, mat="wood_b")]
        for cx, cy, face in ((-tw / 4, 0.25, 1), (tw / 4, 0.25, 1), (-tw / 4, d - 0.25, -1), (tw / 4, d - 0.25, -1)):
            parts += [((cx, cy, 0.45), (0.42, 0.42, 0.05), "fabric_a"),
                      ((cx, cy - face * 0.19, 0.7), (0.42, 0.04, 0.5), "wood_a")]
            parts += [((cx + sx * 0.18, cy + sy * 0.18, 0.21), (0.04, 0.04, 0.42), "metal")
                      for sx in (-1, 1) for sy in (-1, 1)]
        return w, d, parts, 0.75
    if kind == "desk":
        w, d = float(u(1.1, 1.5)), 0.65
        parts = _table(rng, w, d, mat="wood_a") + [
            ((0, 0.12, 1.0), (0.6, 0.04, 0.38), "black"),
            ((0, 0.142, 1.0), (0.55, 0.002, 0.32), "screen"),
            ((0, 0.9, 0.45), (0.45, 0.45, 0.06), "fabric_b"),
            ((0, 1.1, 0.7), (0.45, 0.05, 0.5), "fabric_b"),
            ((0, 0.95, 0.22), (0.08, 0.08, 0.44), "metal")]
        return w, d + 0.55, parts, 0.75
    if kind == "bathtub":
        return 1.7, 0.75, [((0, 0.375, 0.28), (1.7, 0.75, 0.56), "white"),
                           ((0, 0.375, 0.561), (1.5, 0.55, 0.002), "tiles_bath")], 0.56
    if kind == "sink":
        return 0.8, 0.5, [((0, 0.25, 0.42), (0.8, 0.5, 0.84), "cabinet"),
                          ((0, 0.25, 0.86), (0.82, 0.52, 0.04), "white"),
                          ((0, 0.02, 1.5), (0.6, 0.02, 0.8), "mirror")], 0.88
    if kind == "toilet":
        return 0.42, 0.7, [((0, 0.09, 0.6), (0.42, 0.18, 0.4), "white"),
                           ((0, 0.42, 0.2), (0.38, 0.5, 0.4), "white")], 0.4
    if kind == "plant":
        return 0.45, 0.45, [((0, 0.225, 0.2), (0.35, 0.35, 0.4), "pot"),
                            ((0, 0.225, 0.75), (0.5, 0.5, 0.7), "leaves")], 1.1
    if kind == "armchair":
        return 0.85, 0.85, [((0, 0.425, 0.21), (0.85, 0.85, 0.42), "fabric_a"),
                            ((0, 0.1, 0.55), (0.85, 0.2, 0.7), "fabric_a"),
                            ((-0.35, 0.45, 0.3), (0.15, 0.8, 0.6), "fabric_a"),
                            ((0.35, 0.45, 0.3), (0.15, 0.8, 0.6), "fabric_a")], 0.42
    if kind == "coffee_table":
        return 1.0, 0.6, _table(rng, 1.0, 0.6, h=0.42, mat="wood_b"), 0.42
    raise SceneError(f"unknown furniture kind {kind!r}")


ROOM_FURNITURE = {
    "living": (["sofa", "tv", "bookshelf", "armchair", "plant"], ["coffee_table"]),
    "kitchen": (["counter", "fridge", "plant"], ["dining"]),
    "bedroom": (["bed", "wardrobe", "nightstand", "nightstand", "plant"], []),
    "office": (["desk", "bookshelf", "bookshelf", "armchair"], []),
    "bathroom": (["bathtub", "sink", "toilet"], []),
    "dining": (["bookshelf", "plant", "armchair"], ["dining"]),
    "corridor": (["plant"], []),
}
FLOOR_KIND = {"living": "wood", "kitchen": "tiles", "bedroom": "carpet", "office": "wood",
              "bathroom": "tiles", "dining": "wood", "corridor": "checker"}
WALL_KIND = {"living": "stripes", "kitchen": "tiles", "bedroom": "dots", "office": "diamonds",
             "bathroom": "tiles", "dining": "bricks", "corridor": "plain"}


# ---------------------------------------------------------------------------------------------------------
# Generator


class _Builder:
    def __init__(self, seed: int):
        self.seed = seed
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5CE7E]))
        self.boxes: list[Box] = []
        self.props: list[Prop] = []
        self.textures: dict[str, TextureSpec] = {}

    def tex(self, key: str, kind: str, colors, tile_m: float = 1.0) -> str:
        self.textures[key] = TextureSpec(kind, int(self.rng.integers(0, 2**31 - 1)), tuple(colors), tile_m)
        return key

    def box(self, center, size, texture, obstacle=True, fit=False, name=""):
        self.boxes.append(Box(tuple(_r(v) for v in center), tuple(_r(v) for v in size), texture,
                              bool(obstacle), bool(fit), name))


def _shared_textures(b: _Builder) -> None:
    rng = b.rng
    b.tex("ceiling", "plain", [(235, 235, 228)], 2.0)
    b.tex("doorframe", "wood", [(120, 80, 50), (90, 60, 35), (70, 45, 25)], 0.5)
    b.tex("wood_a", "wood", [(170, 120, 70), (130, 85, 45), (90, 60, 30)], 0.6)
    b.tex("wood_b", "wood", [(110, 70, 45), (80, 50, 30), (60, 35, 20)], 0.6)
    b.tex("fabric_a", "fabric", random_palette(rng, 3, light=False), 0.3)
    b.tex("fabric_b", "fabric", random_palette(rng, 3, light=False), 0.3)
    b.tex("metal", "plain", [(150, 150, 155)], 0.5)
    b.tex("white", "plain", [(236, 236, 236)], 0.5)
    b.tex("black", "plain", [(25, 25, 28)], 0.5)
    b.tex("screen", "poster", [(20, 30, 60), (40, 90, 160), (200, 200, 220), (10, 10, 15)], 1.0)
    b.tex("mirror", "plain", [(190, 210, 220)], 1.0)
    b.tex("cabinet", "plain", random_palette(rng, 1, light=True), 0.5)
    b.tex("stone", "carpet", [(120, 120, 125)], 0.5)
    b.tex("tiles_bath", "plain", [(170, 200, 230)], 0.5)
    b.tex("pot", "bricks", [(150, 80, 50), (180, 100, 60)], 0.3)
    b.tex("leaves", "carpet", [(50, 120, 50)], 0.4)
    for i in range(4):
        b.tex(f"book_{i}", "stripes", random_palette(rng, 3, light=False), 0.3)
    for i in range(6):  # posters are shared: each appears in a few places (repeated landmarks)
        b.tex(f"poster_{i}", "poster", random_palette(rng, 4, light=False), 1.0)


def _split(rng, x0: float, x1: float, n: int, min_w: float) -> list[float]:
    while True:
        cuts = np.sort(rng.uniform(x0 + min_w, x1 - min_w, size=n - 1))
        edges = [x0, *cuts.tolist(), x1]
        if min(np.diff(edges)) >= min_w:
            return [_r(e) for e in edges]


def _wall_with_gaps(b: _Builder, axis: str, fixed: float, a0: float, a1: float, gaps, texture: str, side: int):
    """Room-side wall slab along ``axis`` ('x' or 'y') at coordinate ``fixed`` (the room boundary), slab
    extending ``side`` (+1/-1) into the room, spanning [a0, a1] minus ``gaps`` [(g0, g1), ...]."""
    h = WALL_HEIGHT
    c = fixed + side * WALL_T / 2
    edges, cur = [], a0
    for g0, g1 in sorted(gaps):
        edges.append((cur, g0))
        cur = g1
    edges.append((cur, a1))
    for s0, s1 in edges:
        if s1 - s0 < 1e-3:
            continue
        m, L = (s0 + s1) / 2, s1 - s0
        if axis == "x":
            b.box((m, c, h / 2), (L, WALL_T, h), texture, name="wall")
        else:
            b.box((c, m, h / 2), (WALL_T, L, h), texture, name="wall")
    for g0, g1 in gaps:  # lintel above the doorway, a repeated element of every door
        m, L = (g0 + g1) / 2, g1 - g0
        lh = h - DOOR_HEIGHT
        if axis == "x":
            b.box((m, c, DOOR_HEIGHT + lh / 2), (L, WALL_T, lh), "doorframe", obstacle=False, name="lintel")
        else:
            b.box((c, m, DOOR_HEIGHT + lh / 2), (WALL_T, L, lh), "doorframe", obstacle=False, name="lintel")


def _place(center_xy, k: int, w: float, d: float, parts: list[Part], tex_map, b: _Builder, name: str):
    """Place furniture parts rotated by k*90 deg (local +y -> room) with local origin at center_xy."""
    cx, cy = center_xy
    for (px, py, pz), (sx, sy, sz), mat in parts:
        # rotation by k*90 degrees CCW
        for _ in range(k % 4):
            px, py, sx, sy = -py, px, sy, sx
        b.box((cx + px, cy + py, pz), (sx, sy, sz), tex_map.get(mat, mat), name=name)


def _footprint(center_xy, k: int, w: float, d: float) -> tuple[float, float, float, float]:
    corners = np.array([[-w / 2, 0], [w / 2, 0], [w / 2, d], [-w / 2, d]])
    for _ in range(k % 4):
        corners = np.stack([-corners[:, 1], corners[:, 0]], 1)
    corners += np.asarray(center_xy)
    return (corners[:, 0].min(), corners[:, 1].min(), corners[:, 0].max(), corners[:, 1].max())


def _overlap(a, b, gap=0.0) -> bool:
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] + gap <= b[1] or b[3] + gap <= a[1])


def generate_scene(seed: int) -> Scene:
    """Generate the apartment for an integer ``seed`` (deterministic; seed 0 is the demo default).

    Raises:
        SceneError: if ``seed`` is not a non-negative integer.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SceneError(f"scene seed must be a non-negative integer, got {seed!r} ({type(seed).__name__})")
    seed = int(seed)
    b = _Builder(seed)
    rng = b.rng
    _shared_textures(b)

    # --- floor plan: corridor west-east, rooms north and south of it
    W = _r(rng.uniform(14.0, 17.0))
    H = _r(rng.uniform(9.0, 10.5))
    cw = _r(rng.uniform(1.6, 2.0))
    yc = _r(H / 2 - cw / 2 + rng.uniform(-0.5, 0.5))
    n_top, n_bot = (3, 3) if rng.uniform() < 0.6 else ((2, 3) if rng.uniform() < 0.5 else (3, 2))
    xs_top = _split(rng, 0.0, W, n_top, 3.5)
    xs_bot = _split(rng, 0.0, W, n_bot, 3.5)
    rooms: list[Room] = [Room("corridor", "corridor", (0.0, yc, W, _r(yc + cw)))]
    cells = [(xs_top[i], _r(yc + cw), xs_top[i + 1], H) for i in range(n_top)]
    cells += [(xs_bot[i], 0.0, xs_bot[i + 1], yc) for i in range(n_bot)]
    order = sorted(range(len(cells)), key=lambda i: -(cells[i][2] - cells[i][0]) * (cells[i][3] - cells[i][1]))
    kinds = ["living", "kitchen", "bedroom", "office", "bedroom", "dining"]
    small = order[-1]
    kind_of = {}
    ki = 0
    for i in order:
        if i == small:
            kind_of[i] = "bathroom"
        else:
            kind_of[i] = kinds[ki]
            ki += 1
    for i, rect in enumerate(cells):
        rooms.append(Room(f"room{i}", kind_of[i], rect))

    # --- doors: each room to the corridor, some neighbours to each other
    doors: list[Door] = []
    for r in rooms[1:]:
        x0, _, x1, _ = r.rect
        dw = _r(rng.uniform(1.15, 1.45))
        dx = _r(rng.uniform(x0 + 0.4, x1 - 0.4 - dw))
        y = r.rect[1] if r.rect[1] > 0 else r.rect[3]
        doors.append(Door((dx, y - WALL_T, _r(dx + dw), y + WALL_T), (r.name, "corridor")))
    for side in ([rooms[1 + i] for i in range(n_top)], [rooms[1 + n_top + i] for i in range(n_bot)]):
        for a, c in zip(side[:-1], side[1:], strict=True):
            if "bathroom" in (a.kind, c.kind) or rng.uniform() > 0.4:
                continue
            y0, y1 = a.rect[1], a.rect[3]
            dw = _r(rng.uniform(1.15, 1.4))
            dy = _r(rng.uniform(y0 + 0.5, y1 - 0.5 - dw))
            x = a.rect[2]
            doors.append(Door((x - WALL_T, dy, x + WALL_T, _r(dy + dw)), (a.name, c.name)))

    # --- per-room textures, floors, ceilings, walls
    for r in rooms:
        pal = random_palette(rng, 4, light=True)
        wall = b.tex(f"wall_{r.name}", WALL_KIND[r.kind], pal, float(rng.choice([0.5, 1.0])))
        fpal = random_palette(rng, 3, light=r.kind in ("bathroom", "kitchen"))
        floor = b.tex(f"floor_{r.name}", FLOOR_KIND[r.kind], fpal, float(rng.choice([1.0, 1.5])))
        x0, y0, x1, y1 = r.rect
        b.box(((x0 + x1) / 2, (y0 + y1) / 2, -0.025), (x1 - x0, y1 - y0, 0.05), floor, obstacle=False, name="floor")
        b.box(((x0 + x1) / 2, (y0 + y1) / 2, WALL_HEIGHT + 0.025), (x1 - x0, y1 - y0, 0.05), "ceiling",
              obstacle=False, name="ceiling")
        for axis, fixed, a0, a1, side in (("x", y0, x0, x1, 1), ("x", y1, x0, x1, -1),
                                          ("y", x0, y0, y1, 1), ("y", x1, y0, y1, -1)):
            gaps = []
            for d in doors:
                if r.name not in d.rooms:
                    continue
                dx0, dy0, dx1, dy1 = d.rect
                if axis == "x" and abs((dy0 + dy1) / 2 - fixed) < 1e-6 and dx0 >= a0 - 1e-6 and dx1 <= a1 + 1e-6:
                    gaps.append((dx0, dx1))
                if axis == "y" and abs((dx0 + dx1) / 2 - fixed) < 1e-6 and dy0 >= a0 - 1e-6 and dy1 <= a1 + 1e-6:
                    gaps.append((dy0, dy1))
            _wall_with_gaps(b, axis, fixed, a0, a1, gaps, wall, side)

    # --- furniture, posters, props; keep the inflated free space connected
    keepout = []
    for d in doors:
        dx0, dy0, dx1, dy1 = d.rect
        if dy1 - dy0 < dx1 - dx0:  # door in an x-wall
            keepout.append((dx0 - 0.25, dy0 - 1.1, dx1 + 0.25, dy1 + 1.1))
        else:
            keepout.append((dx0 - 1.1, dy0 - 0.25, dx1 + 1.1, dy1 + 0.25))
    desc = SceneDescription(seed, (0.0, 0.0, W, H), rooms, doors, b.boxes, b.props, b.textures)
    grid = occupancy_grid(desc, 0.05)
    placed: list[tuple[float, float, float, float]] = []
    probes = [r.rect for r in rooms]
    tops: dict[str, list[tuple[float, float, float, float]]] = {}
    for r in rooms:
        wall_items, center_items = ROOM_FURNITURE[r.kind]
        x0, y0, x1, y1 = r.rect
        ix0, iy0, ix1, iy1 = x0 + WALL_T, y0 + WALL_T, x1 - WALL_T, y1 - WALL_T
        for kind in wall_items + center_items:
            w, d, parts, top = _furniture(kind, rng)
            for _ in range(25):
                if kind in center_items:
                    k = int(rng.integers(0, 4))
                    wx, wy = (w, d) if k % 2 == 0 else (d, w)
                    if ix1 - ix0 < wx + 2.0 or iy1 - iy0 < wy + 2.0:
                        break
                    cx = rng.uniform(ix0 + 1.0 + wx / 2, ix1 - 1.0 - wx / 2)
                    cy = rng.uniform(iy0 + 1.0 + wy / 2, iy1 - 1.0 - wy / 2)
                    fp0 = _footprint((0, 0), k, w, d)
                    org = (cx - (fp0[0] + fp0[2]) / 2, cy - (fp0[1] + fp0[3]) / 2)
                else:
                    k = int(rng.integers(0, 4))  # 0: back on south wall, 1: east, 2: north, 3: west
                    span = (ix1 - ix0) if k % 2 == 0 else (iy1 - iy0)
                    if span < w + 0.1:
                        continue
                    t = rng.uniform(w / 2 + 0.05, span - w / 2 - 0.05)
                    org = {0: (ix0 + t, iy0), 1: (ix1, iy0 + t), 2: (ix1 - t, iy1), 3: (ix0, iy1 - t)}[k]
                fp = tuple(_r(v) for v in _footprint(org, k, w, d))
                if fp[0] < ix0 - 1e-6 or fp[1] < iy0 - 1e-6 or fp[2] > ix1 + 1e-6 or fp[3] > iy1 + 1e-6:
                    continue
                if any(_overlap(fp, o) for o in keepout) or any(_overlap(fp, o, 0.1) for o in placed):
                    continue
                if not _still_connected(grid, fp, probes):
                    continue
                _place(org, k, w, d, parts, {}, b, kind)
                placed.append(fp)
                grid.occupied[_rect_slice(fp, *grid.origin, grid.resolution, *grid.shape, grow=True)] = True
                grid.__dict__.pop("clearance", None)
                if kind in ("bed", "dining", "desk", "coffee_table", "counter", "nightstand", "sofa", "tv"):
                    tops.setdefault(kind, []).append((*fp, top))
                break
        # posters: on two random wall sides, above furniture height
        for _ in range(int(rng.integers(1, 3))):
            k = int(rng.integers(0, 4))
            span = (ix1 - ix0) if k % 2 == 0 else (iy1 - iy0)
            pw, ph = float(rng.uniform(0.5, 0.9)), float(rng.uniform(0.6, 0.9))
            t = rng.uniform(pw / 2 + 0.1, span - pw / 2 - 0.1)
            z = float(rng.uniform(1.35, 1.6))
            tex = f"poster_{int(rng.integers(0, 6))}"
            if k == 0:
                b.box((ix0 + t, iy0 + 0.01, z), (pw, 0.02, ph), tex, obstacle=False, fit=True, name="poster")
            elif k == 2:
                b.box((ix1 - t, iy1 - 0.01, z), (pw, 0.02, ph), tex, obstacle=False, fit=True, name="poster")
            elif k == 1:
                b.box((ix1 - 0.01, iy0 + t, z), (0.02, pw, ph), tex, obstacle=False, fit=True, name="poster")
            else:
                b.box((ix0 + 0.01, iy1 - t, z), (0.02, pw, ph), tex, obstacle=False, fit=True, name="poster")

    _add_props(b, rng, rooms, tops, grid, placed, keepout, probes)
    desc = SceneDescription(seed, (0.0, 0.0, W, H), rooms, doors, b.boxes, b.props, b.textures)
    return Scene(desc)


PROP_MODELS = {  # urdf: (scale, z of the base above its support, half extent in x/y after scaling)
    "duck_vhacd.urdf": (2.5, 0.08, 0.13),
    "teddy_vhacd.urdf": (2.5, 0.01, 0.15),
    "objects/mug.urdf": (1.5, 0.0, 0.08),
    "r2d2.urdf": (1.0, 0.302, 0.2),
    "soccerball.urdf": (0.3, 0.15, 0.15),
}


def _add_props(b, rng, rooms, tops, grid, placed, keepout, probes) -> None:
    # small props on top of furniture (do not block the floor)
    for kind, urdf in (("bed", "teddy_vhacd.urdf"), ("dining", "duck_vhacd.urdf"), ("desk", "objects/mug.urdf"),
                       ("coffee_table", "duck_vhacd.urdf"), ("counter", "objects/mug.urdf")):
        for fp in tops.get(kind, [])[:1]:
            scale, dz, _ = PROP_MODELS[urdf]
            x0, y0, x1, y1, top = fp
            pos = (_r((x0 + x1) / 2 + rng.uniform(-0.15, 0.15)), _r((y0 + y1) / 2 + rng.uniform(-0.15, 0.15)),
                   _r(top + dz))
            b.props.append(Prop(urdf, pos, _r(rng.uniform(-np.pi, np.pi)), scale, None))
    # floor landmarks in the corridor and the living room
    for urdf, room_kind in (("r2d2.urdf", "corridor"), ("soccerball.urdf", "living"), ("soccerball.urdf", "bedroom")):
        room = next((r for r in rooms if r.kind == room_kind), None)
        if room is None:
            continue
        scale, dz, he = PROP_MODELS[urdf]
        x0, y0, x1, y1 = room.rect
        for _ in range(30):
            # near a wall so that the room stays passable
            if room.kind == "corridor":
                x = rng.uniform(x0 + 0.6, x1 - 0.6)
                y = y0 + WALL_T + he + 0.02 if rng.uniform() < 0.5 else y1 - WALL_T - he - 0.02
            else:
                x = rng.uniform(x0 + WALL_T + he + 0.02, x1 - WALL_T - he - 0.02)
                y = rng.uniform(y0 + WALL_T + he + 0.02, y1 - WALL_T - he - 0.02)
            fp = (_r(x - he), _r(y - he), _r(x + he), _r(y + he))
            if any(_overlap(fp, o) for o in keepout) or any(_overlap(fp, o, 0.1) for o in placed):
                continue
            if not _still_connected(grid, fp, probes):
                continue
            placed.append(fp)
            grid.occupied[_rect_slice(fp, *grid.origin, grid.resolution, *grid.shape, grow=True)] = True
            grid.__dict__.pop("clearance", None)
            b.props.append(Prop(urdf, (_r(x), _r(y), _r(dz)), _r(rng.uniform(-np.pi, np.pi)), scale, fp))
            break


def _still_connected(grid: OccupancyGrid, rect, probes) -> bool:
    """Would the planner's free space stay one connected piece reaching every room if ``rect`` were added?"""
    occ = grid.occupied.copy()
    occ[_rect_slice(rect, *grid.origin, grid.resolution, *grid.shape, grow=True)] = True
    free = (~occ).astype(np.uint8)
    dt = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    ok = ((dt - 0.5) * grid.resolution > ROBOT_RADIUS + PLAN_MARGIN).astype(np.uint8)
    n, labels = cv2.connectedComponents(ok, connectivity=8)
    if n < 2:
        return False
    labs = set()
    for rect in probes:
        # a room's label: the reachable component with the most cells inside the room
        win = labels[_rect_slice(rect, *grid.origin, grid.resolution, *grid.shape, grow=False)]
        vals, counts = np.unique(win[win > 0], return_counts=True)
        if len(vals) == 0:
            return False
        labs.add(int(vals[np.argmax(counts)]))
    if len(labs) != 1:
        return False
    main = labs.pop()
    total = int(ok.sum())
    return int((labels == main).sum()) >= 0.95 * total
