"""``pignav-demo record``: run one benchmark episode headless and write a self-contained HTML replay.

    pignav-demo record --out episode.html [--model NAME_OR_DIR] [--scene SEED] [--level medium] [--episode 0]

The replay is meshcat's static export: one HTML file that carries meshcat's viewer (three.js) and every
drawing command inline, so it opens in a browser from disk with no server and no network. It shows the
apartment (boxes in their textures' average colours; ceilings left out), the Husky driving the episode
(meshcat animation, one keyframe per policy step: use the Animations panel to pause or scrub), the shortest
path, the driven trail, and the policy's predictions of each step (drawn with
:func:`pignav_sdk.viz_meshcat.draw_step_output`, visible during their step).

No meshcat server is started: :class:`OfflineWindow` keeps the scene tree in-process the way
``meshcat-server`` does and writes the same static HTML.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

SCENE_ROOT = "apartment"


class OfflineWindow:
    """A meshcat "window" without a server: keeps the latest object / transform / properties / animation
    of every path (the way ``meshcat-server`` does) and exports them as static HTML."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.web_url = None

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data["path"].split("/") if p]
        kind = data["type"]
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"OfflineWindow cannot handle meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The packed drawing commands in the order the viewer must replay them."""
        from meshcat.servers.tree import walk

        out, animations = [], []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return out + animations  # animations last: they bind to objects that must exist by then

    def get_scene(self, title: str = "PIG-Nav episode", caption: str = "") -> str:
        """The static HTML page (meshcat's viewer + every command inline)."""
        import meshcat

        viewer_js = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
        # every command inline as base64, decoded and applied synchronously in order (meshcat-server's export
        # fetches them as data: URLs in parallel; the animation must come after the objects it binds to)
        blobs = ",\n".join(json.dumps(base64.b64encode(c).decode()) for c in self.commands())
        replay = ("const PIGNAV_COMMANDS = [\n" + blobs + "\n];\n"
                  "for (const b64 of PIGNAV_COMMANDS) {\n"
                  "  try { viewer.handle_command_bytearray(Uint8Array.from(atob(b64), c => c.charCodeAt(0))); }\n"
                  "  catch (e) { console.error(e); }\n}\n")
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body {{margin: 0;}} #meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}
#caption {{position: absolute; left: 12px; top: 10px; font: 14px sans-serif; background: rgba(255,255,255,.85);
padding: 6px 10px; border-radius: 6px; max-width: 46vw;}}</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="caption"><b>{html.escape(title)}</b><br>{caption}</div>
<script>{viewer_js.read_text()}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{replay}
</script>
</body>
</html>
"""

    def close(self) -> None:
        pass


def offline_visualizer():
    """A ``meshcat.Visualizer`` drawing into an :class:`OfflineWindow` (no server, no ports)."""
    import meshcat

    return meshcat.Visualizer(window=OfflineWindow())


def _hex(rgb) -> int:
    r, g, b = (int(v) for v in rgb)
    return (r << 16) | (g << 8) | b


def _mesh_object(g, vertices, faces, color: int, opacity: float = 1.0):
    return g.Mesh(g.TriangularMeshGeometry(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32)),
                  g.MeshLambertMaterial(color=color, opacity=opacity))


def draw_scene(vis, scene) -> None:
    """The apartment as one mesh per texture, coloured by the texture's mean colour (ceilings left out)."""
    import meshcat.geometry as g

    from .serve_scene import boxes_mesh

    by_tex: dict[str, list] = {}
    for b in scene.description.boxes:
        if b.name != "ceiling":
            by_tex.setdefault(b.texture, []).append(b)
    for key, boxes in sorted(by_tex.items()):
        tex = scene.textures[key]
        m = boxes_mesh(boxes, tex, scene.description.textures[key].tile_m)
        vis[SCENE_ROOT][key].set_object(_mesh_object(g, m.vertices, m.faces, _hex(tex.reshape(-1, 3).mean(0))))


def draw_robot(vis) -> None:
    """The Husky's URDF visuals, merged per colour, in the robot's frame."""
    import meshcat.geometry as g

    from .serve_scene import husky_urdf_path, urdf_visuals

    by_color: dict[tuple, list] = {}
    for v in urdf_visuals(husky_urdf_path()):
        by_color.setdefault(v.color, []).append(v.mesh)
    for i, (color, meshes) in enumerate(sorted(by_color.items())):
        verts, faces, base = [], [], 0
        for m in meshes:
            verts.append(np.asarray(m.vertices))
            faces.append(np.asarray(m.faces) + base)
            base += len(m.vertices)
        vis[f"part{i}"].set_object(_mesh_object(g, np.concatenate(verts), np.concatenate(faces), _hex(color)))


def _line(g, xy: np.ndarray, z: float, color: int, width: float = 3):
    pts = np.concatenate([np.asarray(xy, float)[:, :2], np.full((len(xy), 1), z)], 1).T.astype(np.float32)
    seg = np.repeat(pts, 2, axis=1)[:, 1:-1]
    return g.LineSegments(g.PointsGeometry(seg), g.LineBasicMaterial(color=color, linewidth=width))


def _pose_matrix(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=np.float64)


def record_episode(policy, world, episode, *, planner=None, max_steps: int = 100, model_name: str = "",
                   fps: float = 4.0) -> tuple[str, dict]:
    """Run ``episode`` with ``policy`` in ``world`` (the benchmark's rules) and build the HTML replay.

    Returns:
        (html, summary) where summary has ``success``, ``steps``, ``path_length``, ``spl``, ``geodesic``.
    """
    import meshcat.animation as ma
    import meshcat.geometry as g

    from pignav_sdk.viz_meshcat import draw_step_output

    from .benchmark import EpisodeRunner

    runner = EpisodeRunner(world, policy, planner=planner, max_steps=max_steps)
    runner.reset(episode)
    poses, outputs = [world.pose], []
    while not runner.done:
        pose = world.pose
        info = runner.step()
        outputs.append((pose, info["output"]))
        poses.append(world.pose)
    res = runner.result()

    top = offline_visualizer()
    x0, y0, x1, y1 = world.scene.description.bounds
    vis = top["episode"]  # world frame, shifted so that the apartment's centre is meshcat's origin (orbit target)
    vis.set_transform(_pose_matrix(-(x0 + x1) / 2, -(y0 + y1) / 2, 0.0))
    draw_scene(vis, world.scene)
    draw_robot(vis["robot"])
    vis["robot"].set_transform(_pose_matrix(*poses[0]))
    gx, gy, gyaw = episode.goal
    vis["goal"].set_object(g.Cylinder(0.02, 0.5), g.MeshLambertMaterial(color=0xE61E1E, opacity=0.4))
    vis["goal"].set_transform(_pose_matrix(gx, gy, 0.0, 0.01) @ np.array(
        [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64))  # cylinder axis y -> z
    vis["shortest_path"].set_object(_line(g, episode.shortest_path, 0.03, 0x888888))
    vis["trail"].set_object(_line(g, np.asarray(poses)[:, :2], 0.04, 0x28C850, 4))
    for k, (pose, out) in enumerate(outputs):
        node = vis["predictions"][f"step{k:03d}"]
        draw_step_output(node, out, robot_pose=pose)
        node.set_property("visible", False)

    # one keyframe per policy step: the robot's pose; step k's prediction is shown from frame k to k + 1
    anim = ma.Animation(default_framerate=fps)
    for k, pose in enumerate(poses):
        with anim.at_frame(vis, k) as frame:
            frame["robot"].set_transform(_pose_matrix(*pose))
    for k in range(len(outputs)):
        for frame_k, shown in ((0, k == 0), (k, True), (k + 1, False)):
            with anim.at_frame(vis, frame_k) as frame:
                frame["predictions"][f"step{k:03d}"].set_property("visible", "boolean", shown)
    top.set_animation(anim, play=True, repetitions=1000)
    # camera: from the south, above the apartment (meshcat's camera lives in a y-up frame: (x, z, -y))
    span = max(x1 - x0, y1 - y0)
    top["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.85 * span, 0.45 * span])
    top["/Grid"].set_property("visible", False)
    top["/Axes"].set_property("visible", False)

    summary = {"success": bool(res.success), "steps": int(res.steps), "path_length": round(res.path_length, 3),
               "spl": round(res.spl, 4), "geodesic": round(episode.geodesic, 3), "collisions": int(res.collisions),
               "model": model_name, "scene": int(episode.scene), "level": episode.level, "index": int(episode.index)}
    outcome = "reached the goal" if res.success else "did not reach the goal"
    caption = html.escape(f"model {model_name}, scene {episode.scene}, {episode.level} episode {episode.index}: "
                          f"{outcome} in {res.steps} steps, {res.path_length:.2f} m driven "
                          f"(shortest {episode.geodesic:.2f} m), SPL {res.spl:.2f}.") + (
        "<br>Orange: predicted waypoints; blue: predicted global path; grey: shortest path; green: driven. "
        "Animations panel (top right): play, pause, scrub.")
    page = top.window.get_scene(title="PIG-Nav episode replay", caption=caption)
    page = page.replace("</body>", f'<script id="pignav-summary" type="application/json">{json.dumps(summary)}'
                                   "</script>\n</body>")
    return page, summary


def run(args) -> int:
    """Handler of ``pignav-demo record``."""
    from .benchmark import BenchmarkError, cli_camera, sample_episodes
    from .expert import Planner
    from .robot import CameraConfig, World
    from .scene import SceneError, generate_scene
    from .sim_loop import ModelSpecError, make_policy, resolve_model

    try:
        scene = generate_scene(args.scene)
        spec = resolve_model(args.model)
    except (SceneError, ModelSpecError) as e:
        print(f"pignav-demo record: error: {e}", file=sys.stderr)
        return 2
    if spec.notice:
        print(f"NOTICE: {spec.notice}", file=sys.stderr)
    if args.episode < 0:
        print(f"pignav-demo record: error: --episode must be >= 0, got {args.episode}", file=sys.stderr)
        return 2
    policy = make_policy(spec)
    size = CameraConfig().image_size  # the robot's camera (as in datagen); the SDK resizes
    try:  # the camera the model was trained with (its checkpoint's record), unless overridden
        camera = cli_camera(policy, size, args)
    except BenchmarkError as e:
        print(f"pignav-demo record: error: {e}", file=sys.stderr)
        return 2
    with World(scene, camera=camera) as world:
        planner = Planner(world.grid)
        episode = sample_episodes(planner, args.scene, args.level, args.episode + 1, args.seed)[args.episode]
        page, summary = record_episode(policy, world, episode, planner=planner, max_steps=args.max_steps,
                                       model_name=spec.name)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    print(f"{'reached' if summary['success'] else 'not reached'} in {summary['steps']} steps, "
          f"SPL {summary['spl']:.2f}; wrote {out} ({os.path.getsize(out) / 1e6:.1f} MB): open it in a browser")
    return 0
