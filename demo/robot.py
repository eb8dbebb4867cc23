"""The PyBullet world: an apartment from :mod:`pignav_demo.scene`, a Husky, a forward camera, kinematic motion.

Frames and units: world frame x east, y north, z up (metres); a robot pose is ``(x, y, yaw)`` with yaw the
counter-clockwise heading in radians (0 = facing +x). The robot frame is x forward, y left, z up (REP 103).

Motion is *kinematic* and collision-checked against the scene's occupancy grid: the robot is a circle of
radius :data:`~pignav_demo.scene.ROBOT_RADIUS` (it encloses the scaled Husky's footprint). A move that would
hit a wall or furniture stops at the last free point and reports ``collided=True``; the robot never ends up
inside an obstacle.

Each :class:`World` owns a private PyBullet ``DIRECT`` client, so several worlds can coexist in one process
or in worker processes. Rendering uses ``ER_TINY_RENDERER`` (CPU). Every image rendered from the robot's
camera hides the robot itself (it is moved out of the way for the duration of the render).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass, replace
from importlib import resources

import cv2
import numpy as np
import pybullet as p
import pybullet_data

from .scene import ROBOT_RADIUS, Box, OccupancyGrid, Scene, generate_scene

HUSKY_URDF = "assets/husky/husky.urdf"
_AWAY = (1000.0, 1000.0, -100.0)


class WorldError(ValueError):
    """A user mistake when using :class:`World` (bad pose, bad image size, closed world...)."""


class CollisionError(WorldError):
    """A pose asked for with ``set_pose(check=True)`` is inside or too close to an obstacle."""


@dataclass(frozen=True)
class CameraConfig:
    """The robot's forward RGB camera (pinhole, square image).

    Attributes:
        image_size: width = height in pixels.
        hfov_deg: horizontal (= vertical) field of view, degrees.
        height_m: optical centre above the floor, metres.
        forward_m: optical centre ahead of the robot's centre, metres (robot frame x).
        near_m, far_m: clipping planes, metres.
    """

    image_size: int = 96
    hfov_deg: float = 90.0
    height_m: float = 0.55
    forward_m: float = 0.2
    near_m: float = 0.05
    far_m: float = 30.0

    def __post_init__(self):
        if isinstance(self.image_size, bool) or not isinstance(self.image_size, int | np.integer) or not (
            16 <= self.image_size <= 1024
        ):
            raise WorldError(f"image_size must be an integer in [16, 1024] pixels, got {self.image_size!r}")
        if not 10.0 <= self.hfov_deg <= 170.0:
            raise WorldError(f"hfov_deg must be in [10, 170] degrees, got {self.hfov_deg!r}")
        if not -0.5 <= self.forward_m <= 0.5:
            raise WorldError(f"forward_m must be in [-0.5, 0.5] m (0: the robot's centre, {ROBOT_RADIUS} its front "
                             f"edge), got {self.forward_m!r}")
        if not 0.1 <= self.height_m <= 2.0:
            raise WorldError(f"height_m must be in [0.1, 2.0] m above the floor, got {self.height_m!r}")

    def to_dict(self) -> dict:
        return {**asdict(self), "renderer": "ER_TINY_RENDERER", "frame": "x forward, y left, z up"}

    @classmethod
    def from_dict(cls, d: dict, *, image_size: int | None = None) -> CameraConfig:
        """The camera a `to_dict` described (extra keys ignored), at `image_size` if given."""
        if not isinstance(d, dict):
            raise WorldError(f"a camera description must be a JSON object, got {type(d).__name__}")
        known = {f: d[f] for f in ("image_size", "hfov_deg", "height_m", "forward_m", "near_m", "far_m") if f in d}
        if image_size is not None:
            known["image_size"] = image_size
        return cls(**known)

    def mount(self) -> dict:
        """What a policy trained on this camera's frames depends on: field of view and mounting, not the
        resolution (the SDK resizes frames) or the clipping planes."""
        return {"hfov_deg": float(self.hfov_deg), "forward_m": float(self.forward_m), "height_m": float(self.height_m)}


def resolve_camera(recorded: dict | None, image_size: int, *, hfov_deg: float | None = None,
                   forward_m: float | None = None, height_m: float | None = None) -> tuple[CameraConfig, list[str]]:
    """The camera to render for a policy: the one its checkpoint records (``provenance["camera"]``, written by
    `pignav train` from its data folders' ``dataset.json``) or the standard robot camera where it records none,
    with any of ``hfov_deg`` / ``forward_m`` / ``height_m`` set by the caller instead. Returns the camera and
    warnings: one per override that differs from what the checkpoint was trained with."""
    base = CameraConfig.from_dict(recorded, image_size=image_size) if recorded else CameraConfig(image_size=image_size)
    overrides = {"hfov_deg": hfov_deg, "forward_m": forward_m, "height_m": height_m}
    warnings = [
        f"camera {name} = {value} differs from the {getattr(base, name)} this checkpoint was trained with"
        for name, value in overrides.items()
        if value is not None and recorded and float(value) != float(getattr(base, name))
    ]
    changes = {name: float(value) for name, value in overrides.items() if value is not None}
    return (replace(base, **changes) if changes else base), warnings


@dataclass(frozen=True)
class MoveResult:
    """Outcome of a kinematic move.

    Attributes:
        pose: (3,) final ``(x, y, yaw)`` world frame, metres / radians.
        collided: True when the move was blocked and stopped early.
        distance: metres actually travelled (path length of the translation).
    """

    pose: np.ndarray
    collided: bool
    distance: float


def wrap_angle(a):
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _as_pose(pose, name: str = "pose") -> np.ndarray:
    arr = np.asarray(pose, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise WorldError(f"{name} must be 3 finite numbers (x m, y m, yaw rad), got {pose!r}")
    return arr


#: The six faces of a box as (outward normal, t1, t2) with t1 x t2 = normal (counter-clockwise seen from
#: outside); shared by the simulator's meshes and the web demo's, so both texture a box the same way.
BOX_FACES = (
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
)


def _box_mesh(boxes: list[Box], tile: float, cell: float = 0.5):
    """Merged triangle mesh (vertices, indices, uvs, normals) for boxes sharing one texture.

    Faces are cut into quads of at most ``cell`` metres: TinyRenderer drops a triangle with a vertex behind
    the camera, so big triangles (a room's floor) would vanish when the camera stands on them.
    """
    faces = BOX_FACES
    verts, idx, uvs, normals = [], [], [], []
    for b in boxes:
        c = np.asarray(b.center, float)
        h = np.asarray(b.size, float) / 2
        for n, t1, t2 in faces:
            n, t1, t2 = np.asarray(n, float), np.asarray(t1, float), np.asarray(t2, float)
            l1, l2 = float(np.abs(t1) @ h) * 2, float(np.abs(t2) @ h) * 2
            n1, n2 = max(1, int(np.ceil(l1 / cell - 1e-9))), max(1, int(np.ceil(l2 / cell - 1e-9)))
            g1, g2 = np.linspace(0, 1, n1 + 1), np.linspace(0, 1, n2 + 1)
            for i in range(n1):
                for j in range(n2):
                    f1 = np.array([g1[i], g1[i + 1], g1[i + 1], g1[i]])
                    f2 = np.array([g2[j], g2[j], g2[j + 1], g2[j + 1]])
                    pts = c + n * h + ((2 * f1 - 1)[:, None] * t1 + (2 * f2 - 1)[:, None] * t2) * h
                    if b.fit:
                        uv = np.stack([f1, f2], 1)
                    else:  # tile in world metres; shift by whole repeats (TinyRenderer wraps only small uvs)
                        uv = np.stack([pts @ t1, pts @ t2], 1) / tile
                        uv -= np.floor(uv.min(0))
                    base = len(verts)
                    verts += pts.tolist()
                    normals += [n.tolist()] * 4
                    uvs += uv.tolist()
                    idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return verts, idx, uvs, normals


def _write_obj(path: str, verts, idx, uvs, normals) -> None:
    lines = [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts]
    lines += [f"vt {u:.5f} {v:.5f}" for u, v in uvs]
    lines += [f"vn {x:.0f} {y:.0f} {z:.0f}" for x, y, z in normals]
    for i in range(0, len(idx), 3):
        a, b, c = idx[i] + 1, idx[i + 1] + 1, idx[i + 2] + 1
        lines.append(f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


class World:
    """One apartment with one robot, in its own PyBullet client.

    Args:
        scene: a :class:`~pignav_demo.scene.Scene` or an integer scene seed (default 0, the demo apartment).
        image_size: camera resolution in pixels (square); shortcut for ``camera=CameraConfig(image_size=...)``.
        camera: full camera configuration (overrides ``image_size``).
        grid_resolution: occupancy-grid cell size in metres used for collision checking.

    Use as a context manager or call :meth:`close` to free the PyBullet client.
    """

    def __init__(
        self,
        scene: Scene | int = 0,
        *,
        image_size: int = 96,
        camera: CameraConfig | None = None,
        grid_resolution: float = 0.05,
    ) -> None:
        self.scene = scene if isinstance(scene, Scene) else generate_scene(scene)
        self.camera = camera if camera is not None else CameraConfig(image_size=image_size)
        self.grid: OccupancyGrid = self.scene.occupancy(grid_resolution)
        self.robot_radius = ROBOT_RADIUS
        self._client = p.connect(p.DIRECT)
        self._tmp = tempfile.mkdtemp(prefix="pignav_tex_")
        self._pose = np.zeros(3)
        self._ceiling_id: int | None = None
        try:
            self._build()
        except Exception:
            self.close()
            raise
        self.set_camera(self.camera)  # the projection matrix

    def set_camera(self, camera: CameraConfig) -> None:
        """Render through `camera` from now on (e.g. the camera another checkpoint was trained with)."""
        self._check_open()
        if not isinstance(camera, CameraConfig):
            raise WorldError(f"camera must be a CameraConfig, got {type(camera).__name__}")
        self.camera = camera
        self._proj = p.computeProjectionMatrixFOV(
            camera.hfov_deg, 1.0, camera.near_m, camera.far_m, physicsClientId=self._client
        )

    # ----------------------------------------------------------------------------------------- building
    def _build(self) -> None:
        c = self._client
        desc = self.scene.description
        by_tex: dict[str, list[Box]] = {}
        for b in desc.boxes:
            by_tex.setdefault(b.texture, []).append(b)
        for key in sorted(by_tex):
            path = os.path.join(self._tmp, f"{key}.png")
            cv2.imwrite(path, cv2.cvtColor(self.scene.textures[key], cv2.COLOR_RGB2BGR))
            tex_id = p.loadTexture(path, physicsClientId=c)
            boxes = by_tex[key]
            # One OBJ file per texture (PyBullet caches in-memory meshes given by `vertices=` under one
            # shared key, so distinct meshes must come from distinct files.)
            obj = os.path.join(self._tmp, f"{key}.obj")
            _write_obj(obj, *_box_mesh(boxes, desc.textures[key].tile_m))
            vs = p.createVisualShape(p.GEOM_MESH, fileName=obj, physicsClientId=c)
            # Collision boxes live on the same body: PyBullet draws the collision shapes of a body that
            # has no visual shape, which would cover the textured meshes.
            solid = [b for b in boxes if b.obstacle or b.name == "floor"]
            cs = -1
            if solid:
                cs = p.createCollisionShapeArray(
                    [p.GEOM_BOX] * len(solid), halfExtents=[[v / 2 for v in b.size] for b in solid],
                    collisionFramePositions=[list(b.center) for b in solid], physicsClientId=c)
            body = p.createMultiBody(0, cs, vs, physicsClientId=c)
            p.changeVisualShape(body, -1, textureUniqueId=tex_id, rgbaColor=[1, 1, 1, 1], physicsClientId=c)
            if key == "ceiling":
                self._ceiling_id = body
        data = pybullet_data.getDataPath()
        for pr in desc.props:
            p.loadURDF(os.path.join(data, pr.urdf), pr.position, p.getQuaternionFromEuler([0, 0, pr.yaw]),
                       useFixedBase=True, globalScaling=pr.scale, physicsClientId=c)
        urdf = str(resources.files("pignav_demo").joinpath(HUSKY_URDF))
        self.robot_id = p.loadURDF(urdf, [0, 0, 0], useFixedBase=True, physicsClientId=c)

    def close(self) -> None:
        """Disconnect the PyBullet client and delete temporary texture files (idempotent)."""
        if getattr(self, "_client", None) is not None:
            try:
                p.disconnect(physicsClientId=self._client)
            except p.error:
                pass
            self._client = None
        if getattr(self, "_tmp", None):
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        self.close()

    @property
    def client_id(self) -> int:
        """The private PyBullet client id (for advanced use: extra bodies, debug views)."""
        self._check_open()
        return self._client

    def _check_open(self) -> None:
        if self._client is None:
            raise WorldError("this World is closed; create a new one")

    # ----------------------------------------------------------------------------------------- state
    @property
    def pose(self) -> np.ndarray:
        """Current robot pose ``(x, y, yaw)``, world frame, metres / radians (a copy)."""
        return self._pose.copy()

    def clearance(self, x: float, y: float) -> float:
        """Distance (metres) from the point to the nearest obstacle in the occupancy grid."""
        return float(self.grid.clearance_at(np.array([x]), np.array([y]))[0])

    def is_free(self, x: float, y: float) -> bool:
        """Can the robot's centre be at (x, y) metres without touching an obstacle?"""
        return self.clearance(x, y) > self.robot_radius

    def set_pose(self, pose, *, check: bool = True) -> None:
        """Teleport the robot to ``pose = (x, y, yaw)`` (world frame).

        Raises:
            CollisionError: if ``check`` and the pose is not free.
        """
        pose = _as_pose(pose)
        self._check_open()
        if check and not self.is_free(pose[0], pose[1]):
            raise CollisionError(f"pose {np.round(pose, 3).tolist()} is inside or too close to an obstacle")
        self._pose = np.array([pose[0], pose[1], float(wrap_angle(pose[2]))])
        self._place_robot(self._pose)

    def _place_robot(self, pose) -> None:
        p.resetBasePositionAndOrientation(self.robot_id, [pose[0], pose[1], 0.0],
                                          p.getQuaternionFromEuler([0, 0, pose[2]]), physicsClientId=self._client)

    def move_to(self, target, *, step_m: float = 0.01, slide: bool = False) -> MoveResult:
        """Drive in a straight line from the current pose to ``target = (x, y, yaw)`` (world frame).

        The yaw turns linearly along the way (a pure rotation when the position does not change). The
        segment is checked every ``step_m`` metres; when blocked, the robot stops at the last free point
        (keeping the yaw reached there) and ``collided`` is True.

        ``slide=True`` is a *diagnostic* alternative (Habitat's ``allow_sliding``; not the benchmark's rule):
        a blocked move goes on along the obstacle, the rest of the displacement projected onto the tangent of
        the obstacle (the direction of no clearance change at the stopping point), as far as that is free,
        and the yaw reaches the target's (a circle turns freely). ``collided`` is still True.
        """
        self._check_open()
        target = _as_pose(target, "target")
        start = self._pose.copy()
        d = float(np.hypot(*(target[:2] - start[:2])))
        dyaw = float(wrap_angle(target[2] - start[2]))
        t = self._free_fraction(start[:2], target[:2], step_m)
        if d == 0.0 or t == 1.0:
            self._pose = np.array([target[0], target[1], float(wrap_angle(target[2]))])
            self._place_robot(self._pose)
            return MoveResult(self.pose, False, d)
        stop = start[:2] + t * (target[:2] - start[:2])
        moved, yaw = t * d, float(wrap_angle(start[2] + t * dyaw))
        if slide:
            tangent = self._slide_direction(stop, target[:2] - stop)
            if tangent is not None:
                u = self._free_fraction(stop, stop + tangent, step_m)
                stop, moved = stop + u * tangent, moved + u * float(np.hypot(*tangent))
            yaw = float(wrap_angle(target[2]))
        self._pose = np.array([stop[0], stop[1], yaw])
        self._place_robot(self._pose)
        return MoveResult(self.pose, True, moved)

    def _free_fraction(self, a: np.ndarray, b: np.ndarray, step_m: float) -> float:
        """The largest sampled fraction t of the segment a -> b whose points are all free (1.0: all of it)."""
        n = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step_m)))
        ts = np.arange(1, n + 1) / n
        free = self.grid.clearance_at(a[0] + ts * (b[0] - a[0]), a[1] + ts * (b[1] - a[1])) > self.robot_radius
        if free.all():
            return 1.0
        k = int(np.argmin(free))  # first blocked sample
        return float(ts[k - 1]) if k > 0 else 0.0

    def _slide_direction(self, at: np.ndarray, rest: np.ndarray) -> np.ndarray | None:
        """`rest` without its component into the obstacle at `at` (clearance gradient by central differences
        over one grid cell); None when nothing is left to slide."""
        g = self.grid.clearance_gradient(at[0], at[1])
        norm = float(np.hypot(*g))
        if norm == 0.0:
            return None
        n = g / norm  # points away from the obstacle
        into = float(rest @ n)
        tangent = rest - into * n if into < 0 else rest
        return tangent if float(np.hypot(*tangent)) > 1e-6 else None

    def move_relative(self, dx: float, dy: float, dyaw: float) -> MoveResult:
        """:meth:`move_to` a target given in the robot frame (x forward, y left, metres; dyaw radians)."""
        x, y, yaw = self._pose
        c, s = math.cos(yaw), math.sin(yaw)
        return self.move_to((x + c * dx - s * dy, y + s * dx + c * dy, yaw + dyaw))

    # ----------------------------------------------------------------------------------------- sensing
    def _camera_matrices(self, pose):
        x, y, yaw = pose
        cam = self.camera
        c, s = math.cos(yaw), math.sin(yaw)
        eye = [x + c * cam.forward_m, y + s * cam.forward_m, cam.height_m]
        target = [eye[0] + c, eye[1] + s, cam.height_m]
        return p.computeViewMatrix(eye, target, [0, 0, 1], physicsClientId=self._client)

    def _render(self, pose, *, hide_robot: bool = True, depth: bool = False):
        self._check_open()
        pose = self._pose if pose is None else _as_pose(pose)
        n = self.camera.image_size
        if hide_robot:
            p.resetBasePositionAndOrientation(self.robot_id, _AWAY, [0, 0, 0, 1], physicsClientId=self._client)
        try:
            _, _, rgba, z, _ = p.getCameraImage(
                n, n, self._camera_matrices(pose), self._proj, renderer=p.ER_TINY_RENDERER, shadow=0,
                lightDirection=[0.4, 0.3, 1.0], lightAmbientCoeff=0.65, lightDiffuseCoeff=0.45,
                lightSpecularCoeff=0.0, flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self._client)
        finally:
            if hide_robot:
                self._place_robot(self._pose)
        rgb = np.asarray(rgba, np.uint8).reshape(n, n, 4)[:, :, :3].copy()
        if not depth:
            return rgb
        zb = np.asarray(z, np.float32).reshape(n, n)
        near, far = self.camera.near_m, self.camera.far_m
        return rgb, (far * near / (far - (far - near) * zb)).astype(np.float32)

    def render(self, pose=None) -> np.ndarray:
        """RGB ``uint8`` (S, S, 3) image from the robot's camera at ``pose`` (default: the current pose)."""
        return self._render(pose)

    def render_goal(self, pose) -> np.ndarray:
        """Goal image: what the camera sees at ``pose = (x, y, yaw)``, with the robot itself hidden."""
        return self._render(_as_pose(pose, "goal pose"))

    def render_depth(self, pose=None) -> np.ndarray:
        """Depth image (S, S) float32, metres along the optical axis, from the camera at ``pose``."""
        return self._render(pose, depth=True)[1]

    def render_rgbd(self, pose=None) -> tuple[np.ndarray, np.ndarray]:
        """(RGB uint8 (S, S, 3), depth float32 (S, S) metres) in one render."""
        return self._render(pose, depth=True)

    def range_scan(self, pose=None, *, n_beams: int = 360, fov_rad: float = 2 * math.pi,
                   max_range_m: float = 8.0, height_m: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
        """Planar range scan at ``height_m`` above the floor, centred on the robot.

        Returns:
            angles: (n_beams,) radians in the robot frame (0 = forward, CCW positive), from -fov/2.
            ranges: (n_beams,) float32 metres from the robot's centre to the first hit (``max_range_m`` if none).
        """
        self._check_open()
        x, y, yaw = self._pose if pose is None else _as_pose(pose)
        angles = -fov_rad / 2 + np.arange(n_beams) * (fov_rad / n_beams)
        dirs = np.stack([np.cos(angles + yaw), np.sin(angles + yaw)], 1)
        r0 = self.robot_radius  # start outside the robot's own body
        starts = [[x + r0 * dx, y + r0 * dy, height_m] for dx, dy in dirs]
        ends = [[x + max_range_m * dx, y + max_range_m * dy, height_m] for dx, dy in dirs]
        ranges = np.full(n_beams, max_range_m, np.float32)
        for i in range(0, n_beams, 512):
            hits = p.rayTestBatch(starts[i : i + 512], ends[i : i + 512], physicsClientId=self._client)
            for j, h in enumerate(hits):
                if h[0] >= 0 and h[0] != self.robot_id:
                    ranges[i + j] = r0 + h[2] * (max_range_m - r0)
        return angles.astype(np.float32), ranges

    def grid_scan(self, pose=None, *, n_beams: int = 360, max_range_m: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
        """Planar range scan of the occupancy grid (what `move_to` collides with), centred on the robot.

        The grid holds each obstacle's collision footprint, which for props (a conservative square around the
        mesh) reaches further than the mesh `range_scan` sees. Beams are marched every half cell; a beam's
        range is the distance to its first occupied sample.

        Returns:
            angles: (n_beams,) radians in the robot frame (0 = forward, CCW positive), from -pi.
            ranges: (n_beams,) float32 metres (``max_range_m`` if nothing is hit).
        """
        self._check_open()
        x, y, yaw = self._pose if pose is None else _as_pose(pose)
        grid = self.grid
        angles = -math.pi + np.arange(n_beams) * (2 * math.pi / n_beams)
        r = np.arange(0.0, max_range_m, grid.resolution / 2)
        px = x + np.cos(angles + yaw)[:, None] * r[None]
        py = y + np.sin(angles + yaw)[:, None] * r[None]
        row, col = grid.world_to_cell(px, py)
        inside = (row >= 0) & (row < grid.shape[0]) & (col >= 0) & (col < grid.shape[1])
        hit = np.ones_like(inside)  # outside the grid counts as occupied
        hit[inside] = grid.occupied[row[inside], col[inside]]
        first = np.where(hit.any(1), hit.argmax(1), len(r))
        ranges = np.where(first < len(r), r[np.minimum(first, len(r) - 1)], max_range_m)
        return angles.astype(np.float32), ranges.astype(np.float32)

    def render_external(self, eye, target, *, size: int = 480, fov_deg: float = 60.0,
                        hide_ceiling: bool = True, up=(0, 0, 1)) -> np.ndarray:
        """RGB (size, size, 3) image from an arbitrary viewpoint (world-frame ``eye`` and ``target`` xyz,
        metres) that *shows* the robot, e.g. a third-person view or a bird's-eye figure."""
        self._check_open()
        if hide_ceiling and self._ceiling_id is not None:
            p.resetBasePositionAndOrientation(self._ceiling_id, _AWAY, [0, 0, 0, 1], physicsClientId=self._client)
        view = p.computeViewMatrix(list(eye), list(target), list(up), physicsClientId=self._client)
        proj = p.computeProjectionMatrixFOV(fov_deg, 1.0, 0.05, 50.0, physicsClientId=self._client)
        _, _, rgba, _, _ = p.getCameraImage(size, size, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0,
                                            lightDirection=[0.4, 0.3, 1.0], lightAmbientCoeff=0.65,
                                            lightDiffuseCoeff=0.45, flags=p.ER_NO_SEGMENTATION_MASK,
                                            physicsClientId=self._client)
        if hide_ceiling and self._ceiling_id is not None:
            p.resetBasePositionAndOrientation(self._ceiling_id, [0, 0, 0], [0, 0, 0, 1], physicsClientId=self._client)
        return np.asarray(rgba, np.uint8).reshape(size, size, 4)[:, :, :3].copy()
