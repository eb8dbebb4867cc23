"""Static geometry of the web demo: the apartment, its props and the Husky, drawn into a viser scene.

Everything is built from the same plain data the PyBullet :class:`~pignav_demo.robot.World` uses: the
:class:`~pignav_demo.scene.SceneDescription` boxes with their procedural textures (one textured mesh per
texture, tiled in metres like the simulator does), the ``pybullet_data`` props and the cleaned Husky URDF
(``assets/husky``). World frame: x east, y north, z up, metres (viser's default up direction is +z).

URDFs are read with a small parser for the subset they use (fixed-pose links, mesh/box/cylinder/sphere
visuals, material colours); meshes are loaded with ``trimesh`` (a dependency of viser), so no ``yourdfpy``.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources

import numpy as np
import trimesh
from PIL import Image

from .robot import BOX_FACES
from .scene import Box, Scene

HUSKY_URDF = "assets/husky/husky.urdf"

# Robot camera (x forward, y left, z up) -> viser/OpenCV camera (+z forward, +x right, +y down).
R_ROBOT_CV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

_FACES = BOX_FACES
_QUAD = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)


def yaw_wxyz(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` radians about +z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def matrix_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a 3x3 rotation matrix."""
    q = trimesh.transformations.quaternion_from_matrix(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), 1]]))
    return tuple(float(v) for v in q)  # trimesh returns (w, x, y, z)


def boxes_mesh(boxes: list[Box], texture: np.ndarray, tile_m: float) -> trimesh.Trimesh:
    """One textured triangle mesh for ``boxes`` sharing ``texture`` (RGB uint8).

    UVs repeat the texture every ``tile_m`` metres on each face (``Box.fit`` boxes: once per face), the
    same mapping as the simulator's meshes, so the browser shows the surfaces the robot's camera sees.
    """
    verts, uvs, faces = [], [], []
    for b in boxes:
        c, h = np.asarray(b.center, float), np.asarray(b.size, float) / 2
        for n, t1, t2 in _FACES:
            n, t1, t2 = (np.asarray(v, float) for v in (n, t1, t2))
            pts = c + n * h + (_QUAD[:, :1] * t1 + _QUAD[:, 1:] * t2) * h  # (4, 3)
            if b.fit:
                uv = (_QUAD + 1) / 2
            else:
                uv = np.stack([pts @ t1, pts @ t2], 1) / tile_m
                uv -= np.floor(uv.min(0))
            base = len(verts) * 4
            verts.append(pts)
            uvs.append(uv)
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    mesh = trimesh.Trimesh(np.concatenate(verts), np.asarray(faces), process=False)
    material = trimesh.visual.material.SimpleMaterial(image=Image.fromarray(texture))
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.concatenate(uvs), material=material)
    return mesh


def draw_apartment(scene_api, scene: Scene, *, root: str = "/apartment") -> list:
    """Add the apartment's boxes (without ceilings, so that one can look in from above) to ``scene_api``.

    Returns the created handles (one per texture).
    """
    desc = scene.description
    by_tex: dict[str, list[Box]] = {}
    for b in desc.boxes:
        if b.name != "ceiling":
            by_tex.setdefault(b.texture, []).append(b)
    handles = []
    for key in sorted(by_tex):
        mesh = boxes_mesh(by_tex[key], scene.textures[key], desc.textures[key].tile_m)
        handles.append(scene_api.add_mesh_trimesh(f"{root}/{key}", mesh, cast_shadow=False, receive_shadow=False))
    return handles


# ---------------------------------------------------------------------------------------------------------
# URDF visuals


@dataclass
class Visual:
    """One visual element of a URDF: a mesh in the robot's base frame with a colour."""

    name: str
    mesh: trimesh.Trimesh
    color: tuple[int, int, int]


def _origin(el) -> np.ndarray:
    o = el.find("origin") if el is not None else None
    xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
    rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    T = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
    T[:3, 3] = xyz
    return T


def _geometry(geom, base_dir: str) -> trimesh.Trimesh | None:
    if (m := geom.find("mesh")) is not None:
        path = os.path.join(base_dir, m.get("filename").replace("package://", ""))
        mesh = trimesh.load(path, force="mesh", process=False)
        scale = [float(v) for v in m.get("scale", "1 1 1").split()]
        mesh.apply_scale(scale)
        return mesh
    if (b := geom.find("box")) is not None:
        return trimesh.creation.box([float(v) for v in b.get("size").split()])
    if (c := geom.find("cylinder")) is not None:
        return trimesh.creation.cylinder(radius=float(c.get("radius")), height=float(c.get("length")))
    if (s := geom.find("sphere")) is not None:
        return trimesh.creation.icosphere(subdivisions=2, radius=float(s.get("radius")))
    return None


def urdf_visuals(path: str, *, scale: float = 1.0) -> list[Visual]:
    """Visual meshes of a URDF at joint positions zero, in the root link's frame, scaled by ``scale``
    (PyBullet's ``globalScaling``)."""
    root = ET.parse(path).getroot()
    base_dir = os.path.dirname(path)
    colors = {}
    for mat in root.findall("material"):
        if (c := mat.find("color")) is not None:
            colors[mat.get("name")] = c.get("rgba")
    parent_of = {}
    for j in root.findall("joint"):
        parent_of[j.find("child").get("link")] = (j.find("parent").get("link"), _origin(j))

    def link_pose(name: str) -> np.ndarray:
        if name not in parent_of:
            return np.eye(4)
        parent, T = parent_of[name]
        return link_pose(parent) @ T

    out = []
    for link in root.findall("link"):
        for k, vis in enumerate(link.findall("visual")):
            geom = vis.find("geometry")
            mesh = _geometry(geom, base_dir) if geom is not None else None
            if mesh is None:
                continue
            mesh = mesh.copy()
            mesh.apply_transform(link_pose(link.get("name")) @ _origin(vis))
            mesh.apply_scale(scale)
            rgba = None
            if (mat := vis.find("material")) is not None:
                c = mat.find("color")
                rgba = c.get("rgba") if c is not None else colors.get(mat.get("name"))
            rgb = (160, 160, 160) if rgba is None else tuple(int(255 * float(v)) for v in rgba.split()[:3])
            out.append(Visual(f"{link.get('name')}_{k}", mesh, rgb))
    return out


def husky_urdf_path() -> str:
    """Path of the cleaned Husky URDF shipped in ``pignav_demo/assets``."""
    return str(resources.files("pignav_demo").joinpath(HUSKY_URDF))


def draw_urdf(scene_api, root: str, path: str, *, scale: float = 1.0, position=(0.0, 0.0, 0.0),
              yaw: float = 0.0):
    """Add a URDF as a frame ``root`` with one simple mesh per visual; returns the frame handle."""
    frame = scene_api.add_frame(root, show_axes=False, position=tuple(position), wxyz=yaw_wxyz(yaw))
    for v in urdf_visuals(path, scale=scale):
        colors = getattr(v.mesh.visual, "kind", None)
        if colors == "texture" and getattr(v.mesh.visual.material, "image", None) is not None:
            scene_api.add_mesh_trimesh(f"{root}/{v.name}", v.mesh)
        else:
            scene_api.add_mesh_simple(f"{root}/{v.name}", np.asarray(v.mesh.vertices, np.float32),
                                      np.asarray(v.mesh.faces, np.uint32), color=v.color, flat_shading=False)
    return frame


def draw_props(scene_api, scene: Scene, *, root: str = "/props") -> None:
    """Add the scene's ``pybullet_data`` landmark models."""
    import pybullet_data

    data = pybullet_data.getDataPath()
    for i, pr in enumerate(scene.description.props):
        draw_urdf(scene_api, f"{root}/{i}", os.path.join(data, pr.urdf), scale=pr.scale, position=pr.position,
                  yaw=pr.yaw)
