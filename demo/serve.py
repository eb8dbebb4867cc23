"""``pignav-demo serve``: the web demo. Click on the floor of the apartment, watch the robot drive there.

    pignav-demo serve [--model NAME_OR_DIR] [--scene SEED] [--host 127.0.0.1] [--port 8080]

The page (viser) shows the apartment in 3D with the simulator's geometry and textures, the Husky, its camera
frustum with the onboard image, the goal, the policy's 10 predicted waypoints and its global path, the driven
trail, and a side panel with the live camera, the goal image, predicted-vs-true readouts, the status, and the
controls (random goal, reset, pause, speed, model, mode direct / topomap, guard on/off, explore). After
"Explore", the topological map is drawn over the floor: nodes at their poses, consecutive edges and loop
closures in two colours, and in topomap mode the current plan highlighted.

Threads: see :mod:`pignav_demo.sim_loop`; this module is the view (it turns each
:class:`~pignav_demo.sim_loop.FrameState` into one batch of viser updates) and the command line.
"""

from __future__ import annotations

import ipaddress
import logging
import math
import sys
import time

import numpy as np

from .benchmark import BenchmarkError, policy_camera
from .robot import CameraConfig, World
from .scene import SceneError, generate_scene
from .serve_scene import R_ROBOT_CV, draw_apartment, draw_props, draw_urdf, husky_urdf_path, matrix_wxyz, yaw_wxyz
from .sim_loop import MAX_STEPS, FrameState, ModelSpecError, Simulation, available_models, make_policy, resolve_model

log = logging.getLogger("pignav_demo.serve")

STATUS_WORDS = {
    "idle": "idle",
    "navigating": "navigating",
    "reached": "reached",
    "gave_up": "gave up",
    "stuck": "stuck",
    "error": "error (robot stopped)",
    "exploring": "exploring (driving the tour)",
    "building_map": "building the map",
}
CAM_WXYZ = matrix_wxyz(R_ROBOT_CV)
WAYPOINT_COLOR = (255, 120, 0)
GLOBAL_COLOR = (0, 150, 255)
TRAIL_COLOR = (40, 200, 80)
GOAL_COLOR = (230, 30, 30)
NODE_COLOR = (40, 40, 160)
EDGE_COLORS = {"consecutive": (90, 110, 230), "closure": (230, 0, 200)}
PLAN_COLOR = (255, 200, 0)


def is_loopback(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _fmt_pose(p) -> str:
    if p is None:
        return "n/a"
    x, y, deg = round(p[0], 2) + 0.0, round(p[1], 2) + 0.0, int(round(math.degrees(p[2])))  # no "-0"
    return f"({x:+.2f}, {y:+.2f}) m, {deg:+d} deg"


def _fmt_m(v) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.2f} m"


class DemoView:
    """The page: builds the viser scene and panel, and applies each frame as one atomic batch."""

    def __init__(self, server, world: World, *, models: list[str], model: str, guard: bool = False) -> None:
        self.server = server
        self.sim: Simulation | None = None
        self._seen = {"text": -1, "obs": -1, "goal": -1, "pred": -1, "trail": -1, "graph": -1, "plan": -1,
                      "camera": 0}
        self._rates_t = 0.0
        self._scene = server.scene
        cam = world.camera
        blank = np.zeros((cam.image_size, cam.image_size, 3), np.uint8)
        self._build_scene(world, blank)
        self._build_panel(models, model, blank, guard)
        server.scene.on_click()(self._on_click)

    def _build_scene(self, world: World, blank: np.ndarray) -> None:
        scene, cam = self.server.scene, world.camera
        x0, y0, x1, y1 = world.scene.description.bounds
        # from the south, above; aimed right of the centre so that the side panel does not hide the apartment
        cx, cy, span = (x0 + x1) / 2 + 0.16 * (x1 - x0), (y0 + y1) / 2, max(x1 - x0, y1 - y0)
        self.server.initial_camera.position = (cx, cy - 0.5 * (y1 - y0), 0.95 * span)  # steep: walls hide little
        self.server.initial_camera.look_at = (cx, cy, 0.0)
        draw_apartment(scene, world.scene)
        draw_props(scene, world.scene)
        self.robot = draw_urdf(scene, "/robot", husky_urdf_path())
        self.frustum = scene.add_camera_frustum(
            "/robot/camera", fov=math.radians(cam.hfov_deg), aspect=1.0, scale=0.25, image=blank,
            position=(cam.forward_m, 0.0, cam.height_m), wxyz=CAM_WXYZ, color=(30, 30, 30))
        # labels are drawn over everything (no depth test): the robot and the goal stay findable behind walls
        scene.add_label("/robot/label", "robot", position=(0.0, 0.0, 0.9), depth_test=False, anchor="bottom-center")
        self.goal = scene.add_frame("/goal", show_axes=False, visible=False)
        scene.add_label("/goal/label", "goal", position=(0.0, 0.0, 0.9), depth_test=False, anchor="bottom-center")
        scene.add_cylinder("/goal/marker", radius=0.5, height=0.02, color=GOAL_COLOR, opacity=0.35,
                           position=(0.0, 0.0, 0.01))
        self.goal_frustum = scene.add_camera_frustum(
            "/goal/camera", fov=math.radians(cam.hfov_deg), aspect=1.0, scale=0.35, image=blank,
            position=(cam.forward_m, 0.0, cam.height_m), wxyz=CAM_WXYZ, color=GOAL_COLOR)

    def _build_panel(self, models: list[str], model: str, blank: np.ndarray, guard: bool = False) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_share_button=False)  # never offer the share tunnel
        self.banner = gui.add_markdown("", visible=False)
        self.status = gui.add_markdown("**Status: idle**")
        self.message = gui.add_markdown("Click on the floor to set a goal.")
        with gui.add_folder("Camera and goal"):
            self.obs_img = gui.add_image(blank, label="onboard camera", format="jpeg")
            self.goal_img = gui.add_image(blank, label="goal image (robot hidden)", format="jpeg")
        self.readouts = gui.add_markdown("")
        with gui.add_folder("Controls"):
            self.btn_random = gui.add_button("Random goal")
            self.btn_reset = gui.add_button("Reset robot")
            self.chk_pause = gui.add_checkbox("Pause", initial_value=False)
            self.sld_speed = gui.add_slider("Max policy steps/s", min=1, max=30, step=1, initial_value=10)
            self.dd_model = gui.add_dropdown("Model", options=models, initial_value=model)
        with gui.add_folder("Navigation stack"):
            self.dd_mode = gui.add_dropdown("Mode", options=["direct", "topomap"], initial_value="direct")
            self.chk_guard = gui.add_checkbox("Guard", initial_value=guard)
            self.btn_explore = gui.add_button("Explore (build the map)")
            self.nav = gui.add_markdown("")
        self.rates = gui.add_markdown("")
        # callbacks run in viser's threads: they only enqueue commands for the simulation thread
        self.btn_random.on_click(lambda _: self._submit("random_goal"))
        self.btn_reset.on_click(lambda _: self._submit("reset"))
        self.chk_pause.on_update(lambda _: self._submit("pause", paused=self.chk_pause.value))
        self.sld_speed.on_update(lambda _: self._submit("speed", step_hz=float(self.sld_speed.value)))
        self.dd_model.on_update(lambda _: self._submit("model", name=self.dd_model.value))
        self.dd_mode.on_update(lambda _: self._submit("mode", mode=self.dd_mode.value))
        self.chk_guard.on_update(lambda _: self._submit("guard", on=self.chk_guard.value))
        self.btn_explore.on_click(lambda _: self._submit("explore"))

    def _on_click(self, event) -> None:
        """A click in the 3D view (viser gives the camera ray): enqueue it; the simulation thread intersects it
        with the floor, accepts or refuses it (see :func:`pignav_demo.serve_goal.goal_from_click`)."""
        client = event.client

        def reply(text: str) -> None:  # a refusal, shown as a notification in the tab that clicked
            try:
                client.add_notification("Goal refused", text, auto_close_seconds=5.0, color="red")
            except Exception:  # the tab may be gone already
                pass

        self._submit("click", origin=tuple(event.ray_origin), direction=tuple(event.ray_direction), reply=reply)

    def _submit(self, kind: str, **args) -> None:
        if self.sim is not None:
            self.sim.submit(kind, **args)

    # ---------------------------------------------------------------------------------------- per frame
    def push(self, f: FrameState) -> None:
        """Apply one frame: pose every tick, the rest only when its version changed."""
        seen = self._seen
        with self.server.atomic():
            self.robot.position = (float(f.robot_pose[0]), float(f.robot_pose[1]), 0.0)
            self.robot.wxyz = yaw_wxyz(float(f.robot_pose[2]))
            if f.obs_version != seen["obs"] and f.obs_image is not None:
                seen["obs"] = f.obs_version
                self.frustum.image = f.obs_image
                self.obs_img.image = f.obs_image
            if f.camera_version != seen["camera"] and f.camera is not None:  # a model of another camera
                seen["camera"] = f.camera_version
                for frustum in (self.frustum, self.goal_frustum):
                    frustum.fov = math.radians(f.camera.hfov_deg)
                    frustum.position = (f.camera.forward_m, 0.0, f.camera.height_m)
            if f.goal_version != seen["goal"]:
                seen["goal"] = f.goal_version
                self.goal.visible = f.goal_pose is not None
                if f.goal_pose is not None:
                    self.goal.position = (float(f.goal_pose[0]), float(f.goal_pose[1]), 0.0)
                    self.goal.wxyz = yaw_wxyz(float(f.goal_pose[2]))
                    self.goal_frustum.image = f.goal_image
                    self.goal_img.image = f.goal_image
            if f.pred_version != seen["pred"]:
                seen["pred"] = f.pred_version
                self._draw_prediction(f)
            if f.graph_version != seen["graph"]:
                seen["graph"] = f.graph_version
                self._draw_graph(f)
            if f.plan_version != seen["plan"]:
                seen["plan"] = f.plan_version
                self._draw_plan(f)
            if f.trail_version != seen["trail"]:
                seen["trail"] = f.trail_version
                self._draw_trail(f.trail)
            if f.text_version != seen["text"]:
                seen["text"] = f.text_version
                self._write_text(f)
            if f.t - self._rates_t > 0.5:
                self._rates_t = f.t
                self.rates.content = (f"policy **{f.policy_hz:.1f} Hz** (inference {f.latency_ms:.0f} ms) · "
                                      f"pose updates **{f.pose_hz:.0f} Hz**")

    def _draw_prediction(self, f: FrameState) -> None:
        scene = self._scene
        if f.pred_waypoints is None:
            for name in ("/pred/waypoints", "/pred/waypoint_line", "/pred/global_path"):
                scene.remove_by_name(name)
            return
        wps = np.asarray(f.pred_waypoints, float)
        pts = np.concatenate([wps[:, :2], np.full((len(wps), 1), 0.05)], 1).astype(np.float32)
        scene.add_point_cloud("/pred/waypoints", points=pts, colors=WAYPOINT_COLOR, point_size=0.14,
                              point_shape="circle")
        start = np.array([[f.robot_pose[0], f.robot_pose[1], 0.05]], np.float32)
        line = np.concatenate([start, pts], 0)
        scene.add_line_segments("/pred/waypoint_line", np.stack([line[:-1], line[1:]], 1), WAYPOINT_COLOR,
                                thickness=0.04)
        if f.pred_global_path is not None:
            g = np.asarray(f.pred_global_path, float)
            gpts = np.concatenate([start, np.concatenate([g[:, :2], np.full((len(g), 1), 0.08)], 1)], 0)
            scene.add_spline_catmull_rom("/pred/global_path", points=gpts.astype(np.float32), color=GLOBAL_COLOR,
                                         thickness=0.06)
        else:
            scene.remove_by_name("/pred/global_path")

    def _draw_graph(self, f: FrameState) -> None:
        scene = self._scene
        if f.graph_nodes is None:
            for name in ("/map/nodes", "/map/consecutive", "/map/closure"):
                scene.remove_by_name(name)
            return
        scene.add_point_cloud("/map/nodes", points=f.graph_nodes, colors=NODE_COLOR, point_size=0.09,
                              point_shape="circle")
        for kind, color in EDGE_COLORS.items():
            segs = f.graph_edges.get(kind)
            if segs is None or len(segs) == 0:
                scene.remove_by_name(f"/map/{kind}")
            else:
                scene.add_line_segments(f"/map/{kind}", segs, color, thickness=0.025 if kind == "consecutive"
                                        else 0.045)

    def _draw_plan(self, f: FrameState) -> None:
        scene = self._scene
        if f.plan_points is None or len(f.plan_points) == 0:
            for name in ("/map/plan", "/map/current", "/map/subgoal"):
                scene.remove_by_name(name)
            return
        pts = f.plan_points + np.array([0.0, 0.0, 0.04], np.float32)
        if len(pts) > 1:
            scene.add_line_segments("/map/plan", np.stack([pts[:-1], pts[1:]], 1), PLAN_COLOR, thickness=0.09)
        else:
            scene.remove_by_name("/map/plan")
        scene.add_icosphere("/map/current", radius=0.12, color=NODE_COLOR, position=tuple(float(v) for v in
                                                                                         f.plan_current))
        if f.plan_subgoal is not None:
            scene.add_icosphere("/map/subgoal", radius=0.14, color=PLAN_COLOR,
                                position=tuple(float(v) for v in f.plan_subgoal))
        else:
            scene.remove_by_name("/map/subgoal")

    def _draw_trail(self, trail: np.ndarray) -> None:
        if len(trail) < 2:
            self._scene.remove_by_name("/trail")
            return
        pts = np.concatenate([trail, np.full((len(trail), 1), 0.03)], 1).astype(np.float32)
        self._scene.add_line_segments("/trail", np.stack([pts[:-1], pts[1:]], 1), TRAIL_COLOR, thickness=0.06)

    def _write_text(self, f: FrameState) -> None:
        self.banner.content = f"**Notice:** {f.notice}" if f.notice else ""
        self.banner.visible = bool(f.notice)
        word = STATUS_WORDS.get(f.status, f.status) + (" (paused)" if f.paused else "")
        line = f"**Status: {word}** · model `{f.model}` · mode {f.mode}{' + guard' if f.guard else ''}"
        if f.status != "idle":
            line += f"  \nstep {f.steps}/{MAX_STEPS} · driven {f.path_length:.2f} m · shortest {_fmt_m(f.geodesic)}"
            line += f" · collisions {f.collisions}"
            if f.spl is not None:
                line += f" · **SPL {f.spl:.2f}**"
        self.status.content = line
        self.message.content = f.message or "Click on the floor to set a goal."
        self.nav.content = f.nav_text
        r = f.readouts
        if r:
            self.readouts.content = (
                "| | predicted | true |\n|---|---|---|\n"
                f"| distance to goal | {_fmt_m(r.get('pred_distance'))} | {_fmt_m(r.get('true_distance'))} |\n"
                f"| goal pose (robot frame) | {_fmt_pose(r.get('pred_relative_pose'))} | "
                f"{_fmt_pose(r.get('true_relative_pose'))} |"
            )
        else:
            self.readouts.content = ""


# ---------------------------------------------------------------------------------------------------------
# Command line


class ServeError(RuntimeError):
    """A user mistake on the ``serve`` command line, with the message to print."""


class DemoServer:
    """A running demo: the viser server, the simulation and its view. ``close()`` stops everything."""

    def __init__(self, *, model: str | None = None, scene: int | str = 0, host: str = "127.0.0.1",
                 port: int = 8080, image_size: int | None = None, step_hz: float = 10.0, map_dir=None,
                 guard: bool = False, camera_hfov: float | None = None, camera_forward: float | None = None,
                 camera_height: float | None = None) -> None:
        import viser

        try:
            seed = int(scene)
        except (TypeError, ValueError):
            raise ServeError(f"--scene must be a non-negative integer seed, got {scene!r}") from None
        try:
            scene_obj = generate_scene(seed)
        except SceneError as e:
            raise ServeError(f"--scene: {e}") from None
        try:
            spec = resolve_model(model)
        except ModelSpecError as e:
            raise ServeError(str(e)) from None
        self.spec = spec
        try:
            policy = make_policy(spec)
        except Exception as e:
            raise ServeError(f"--model {spec.name!r} could not be loaded: {e}") from None
        size = image_size or CameraConfig().image_size  # the robot's camera; the SDK resizes
        try:  # the camera the model was trained with (its checkpoint's record), unless overridden
            camera, warnings = policy_camera(policy, size, hfov_deg=camera_hfov,
                                             forward_m=camera_forward, height_m=camera_height)  # fmt: skip
        except BenchmarkError as e:
            raise ServeError(str(e)) from None
        for w in warnings:
            print(f"warning: {w}", file=sys.stderr)
        try:
            self.world = World(scene_obj, camera=camera)
        except ValueError as e:
            raise ServeError(f"--image-size: {e}") from None
        self.server = viser.ViserServer(host=host, port=port, label="PIG-Nav demo", verbose=False)
        try:
            models = available_models()
            if spec.name not in models:
                models = [spec.name, *models]
            self.view = DemoView(self.server, self.world, models=models, model=spec.name, guard=guard)
            overrides = {"hfov_deg": camera_hfov, "forward_m": camera_forward, "height_m": camera_height}
            self.sim = Simulation(self.world, policy, model=spec.name, view=self.view, step_hz=step_hz,
                                  notice=spec.notice, seed=seed, map_dir=map_dir, guard=guard,
                                  camera_overrides=overrides)
            self.view.sim = self.sim
            self.sim.start()
        except Exception:
            self.server.stop()
            self.world.close()
            raise
        self.host, self.port, self.requested_port = host, self.server.get_port(), port

    @property
    def url(self) -> str:
        """The address to open in a browser on this machine (all-interfaces binds are reachable as localhost)."""
        host = "localhost" if self.host in ("127.0.0.1", "localhost", "0.0.0.0", "::") else self.host
        return f"http://{host}:{self.port}"

    def close(self) -> None:
        self.sim.stop()
        self.server.stop()
        self.world.close()


def run(args) -> int:
    """Handler of ``pignav-demo serve``; returns the exit code."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("websockets").setLevel(logging.WARNING)
    t0 = time.monotonic()
    try:
        demo = DemoServer(model=args.model, scene=args.scene, host=args.host, port=args.port,
                          image_size=args.image_size, map_dir=getattr(args, "map_dir", None),
                          guard=getattr(args, "guard", True), camera_hfov=getattr(args, "camera_hfov", None),
                          camera_forward=getattr(args, "camera_forward", None),
                          camera_height=getattr(args, "camera_height", None))
    except ServeError as e:
        print(f"pignav-demo serve: error: {e}", file=sys.stderr)
        return 2
    if demo.spec.notice:
        print(f"NOTICE: {demo.spec.notice}", flush=True)
    if demo.requested_port != 0 and demo.port != demo.requested_port:
        print(f"port {demo.requested_port} is busy; serving on port {demo.port} instead", flush=True)
    if not is_loopback(args.host):
        print(f"WARNING: bound to {args.host}: anyone who can reach this machine on port {demo.port} can open "
              "and control the demo. Use --host 127.0.0.1 to keep it local.", flush=True)
    try:  # from here on, Ctrl-C (even between two prints) stops the server cleanly
        print(f"PIG-Nav demo (model {demo.spec.name!r}, scene {args.scene}) ready in {time.monotonic() - t0:.1f} s, "
              f"bound to {args.host}:{demo.port}: open {demo.url}", flush=True)
        print("Open the URL in a browser and click on the floor to set a goal. Ctrl-C stops.", flush=True)
        while True:
            time.sleep(5.0)
            if args.stats:
                s = demo.sim.stats()
                print(f"policy {s['policy_hz']:.1f} Hz (inference {s['latency_ms']:.0f} ms), "
                      f"pose updates {s['pose_hz']:.1f} Hz, {s['policy_samples']} steps", flush=True)
    except KeyboardInterrupt:
        print("stopping", flush=True)
    finally:
        demo.close()
    return 0
