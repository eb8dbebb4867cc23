"""The exploration tour of a scene and its topological map: what a user would teleoperate once.

The tour is the A* expert's coverage route: from the west end of the corridor it visits a few free-space
waypoints in every room (one per ~3.5 m of the room's long side) and along the corridor, nearest first by
path length, comes back to where it started, turns around and drives the corridor once more to its east
end. Rooms are seen going in and coming out, the corridor in both directions, and the last lap passes the
corridor again in the direction the room visits mostly drove it: a view model can only join places seen
facing the same way, so these revisits are where loop closures can come from. A frame is rendered every
0.25 m of driving and every 15 degrees of turning in place. The tour is a pure function of the scene: it
never sees an episode's goal.

It does not stop to look around in place (at most 3 nodes share a place, at a U-turn); `TopoNavigator`
would pass such a chain of ~0 m edges anyway (it scores the plan ahead up to `max_subgoal_distance`).

The map (:func:`load_or_build_map`) keeps a frame every 0.5 m or 90 degrees of turning
(:func:`pignav_sdk.topomap.select_keyframes`) and is built by :meth:`pignav_sdk.TopoMap.build` with the
tour's poses (ground truth in the simulator, so no odometry drift) and odometry links
(:func:`build_config`: frames up to 1.5 m apart, facing within 90 degrees, that the model calls near both
ways). Building costs batched policy calls, so maps are cached on disk per (scene, checkpoint sha256, camera
size, tour version, build configuration): in ``$PIGNAV_MAP_DIR`` or ``~/.cache/pignav/topomaps/``.

    pignav-demo explore --scene 0 --model pignav-sim-apt0 --plot docs/img/topomap_scene0.png
    python -m pignav_demo.explore --scene 0 --plot docs/img/topomap_scene0.png      # the same

World frame: x east, y north, metres; poses ``(x, y, yaw)``, yaw counter-clockwise radians.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pignav_sdk import TopoMap, TopoMapBuildConfig
from pignav_sdk.topomap import select_keyframes

from .expert import Planner, path_length
from .robot import CameraConfig, World, wrap_angle
from .scene import SceneDescription

TOUR_VERSION = 3  # part of the cache key: bump when the tour changes
SPACING = 0.25  # m between rendered frames while driving
TURN_STEP = math.radians(15)  # rad between rendered frames while turning in place
ROOM_CELL = 3.5  # m of a room's long side per waypoint
CORRIDOR_CELL = 4.0  # m of corridor per waypoint
KEYFRAME_DISTANCE = 0.5  # m between map nodes
KEYFRAME_ROTATION = math.radians(90)  # at most 3 nodes at one place (a U-turn): see the module docstring
MAP_DIR_ENV = "PIGNAV_MAP_DIR"


@dataclass(frozen=True)
class Tour:
    """An exploration tour: where the robot takes each frame, and the waypoints it visits.

    Attributes:
        poses: (T, 3) world-frame ``(x, y, yaw)`` of every frame, in driving order.
        waypoints: (K, 2) metres, the visited waypoints in order (the start first, then again before the last
            lap to the corridor's east end).
        names: the room (or ``"corridor"``) of each waypoint.
    """

    poses: np.ndarray
    waypoints: np.ndarray
    names: tuple[str, ...]

    @property
    def length(self) -> float:
        """Metres driven."""
        return path_length(self.poses[:, :2])


def _best_cell(planner: Planner, rect, centre) -> np.ndarray | None:
    """The free planning cell inside ``rect`` with the most clearance near ``centre`` (metres), or None."""
    grid = planner.grid
    x0, y0, x1, y1 = rect
    r0, c0 = grid.world_to_cell(x0, y0)
    r1, c1 = grid.world_to_cell(x1, y1)
    (r0, r1), (c0, c1) = sorted((int(r0), int(r1))), sorted((int(c0), int(c1)))
    r0, c0 = max(r0, 0), max(c0, 0)
    sub = planner.free[r0 : r1 + 1, c0 : c1 + 1]
    if not sub.any():
        return None
    rows, cols = np.nonzero(sub)
    rows, cols = rows + r0, cols + c0
    xs, ys = grid.cell_to_world(rows, cols)
    clear = grid.clearance[rows, cols]
    score = np.minimum(clear, 1.0) - 0.5 * np.hypot(xs - centre[0], ys - centre[1])
    k = int(np.argmax(score))
    return np.array([float(xs[k]), float(ys[k])])


def _cells(rect, cell: float) -> list[tuple[tuple[float, float, float, float], tuple[float, float]]]:
    """Split a rectangle along its long side into pieces about ``cell`` metres long: [(rect, centre), ...]."""
    x0, y0, x1, y1 = rect
    along_x = (x1 - x0) >= (y1 - y0)
    length = (x1 - x0) if along_x else (y1 - y0)
    n = max(1, int(round(length / cell)))
    out = []
    for i in range(n):
        if along_x:
            r = (x0 + i * (x1 - x0) / n, y0, x0 + (i + 1) * (x1 - x0) / n, y1)
        else:
            r = (x0, y0 + i * (y1 - y0) / n, x1, y0 + (i + 1) * (y1 - y0) / n)
        out.append((r, ((r[0] + r[2]) / 2, (r[1] + r[3]) / 2)))
    return out


def tour_targets(desc: SceneDescription, planner: Planner) -> tuple[np.ndarray, list[tuple[np.ndarray, str]]]:
    """The start (west end of the corridor) and the waypoints to visit: ``(start (2,), [(xy, room name), ...])``."""
    corridor = next((r for r in desc.rooms if r.kind == "corridor"), desc.rooms[0])
    pieces = _cells(corridor.rect, CORRIDOR_CELL)
    start = _best_cell(planner, pieces[0][0], (corridor.rect[0], pieces[0][1][1]))
    if start is None:
        raise ValueError(f"scene {desc.seed}: no free space at the west end of the corridor for the tour to start")
    targets: list[tuple[np.ndarray, str]] = []
    for rect, centre in pieces[1:]:
        xy = _best_cell(planner, rect, centre)
        if xy is not None:
            targets.append((xy, corridor.name))
    for room in desc.rooms:
        if room is corridor:
            continue
        for rect, centre in _cells(room.rect, ROOM_CELL):
            xy = _best_cell(planner, rect, centre)
            if xy is not None and np.isfinite(planner.distance_field(start)[planner.snap(*xy)]):
                targets.append((xy, room.name))
    return start, targets


def _order(planner: Planner, start: np.ndarray, targets: list[tuple[np.ndarray, str]]) -> list[int]:
    """Nearest-neighbour order by path length (the distance field of each point, computed once)."""
    points = [start] + [xy for xy, _ in targets]
    cells = [planner.snap(*p) for p in points]
    fields = [planner.distance_field(p) for p in points[1:]]  # fields[k]: distances to target k
    left, here, order = set(range(len(targets))), 0, []
    while left:
        r, c = cells[here]
        k = min(left, key=lambda j: (fields[j][r, c], j))
        order.append(k)
        left.remove(k)
        here = k + 1
    return order


def plan_tour(world: World, planner: Planner | None = None) -> Tour:
    """The exploration tour of ``world``'s scene (no rendering; deterministic)."""
    planner = planner or Planner(world.grid)
    start, targets = tour_targets(world.scene.description, planner)
    order = _order(planner, start, targets)
    east_end = max((xy for xy, name in targets if name == "corridor"), key=lambda xy: xy[0], default=None)
    stops = [(start, "corridor")] + [targets[k] for k in order] + [(start, "corridor")]
    if east_end is not None:  # the last lap
        stops.append((east_end, "corridor"))
    poses: list[tuple[float, float, float]] = [(float(start[0]), float(start[1]), 0.0)]

    def turn_to(yaw: float) -> None:
        x, y, cur = poses[-1]
        d = float(wrap_angle(yaw - cur))
        n = int(math.ceil(abs(d) / TURN_STEP - 1e-9))
        for i in range(1, n + 1):
            poses.append((x, y, float(wrap_angle(cur + d * i / n))))

    for (a, _), (b, _) in zip(stops[:-1], stops[1:], strict=True):
        path = planner.shortest_path(np.asarray(poses[-1][:2]), b) if np.hypot(*(b - a)) > 1e-6 else [b]
        for p, q in zip(path[:-1], path[1:], strict=True):
            seg = float(np.hypot(*(q - p)))
            if seg < 1e-6:
                continue
            yaw = math.atan2(q[1] - p[1], q[0] - p[0])
            turn_to(yaw)
            n = max(1, int(math.ceil(seg / SPACING - 1e-9)))
            for i in range(1, n + 1):
                xy = p + (q - p) * i / n
                poses.append((float(xy[0]), float(xy[1]), yaw))
    return Tour(np.asarray(poses, np.float64), np.asarray([s[0] for s in stops], np.float64),
                tuple(s[1] for s in stops))


def render_tour(world: World, tour: Tour) -> list[np.ndarray]:
    """The camera frame (RGB uint8) at every pose of ``tour``; the robot is put back where it was."""
    here = world.pose
    try:
        return [world.render(p) for p in tour.poses]
    finally:
        world.set_pose(here, check=False)


def keyframes(tour_poses: np.ndarray) -> np.ndarray:
    """Indices of the tour frames that become map nodes (every 0.5 m or 90 degrees)."""
    return select_keyframes(tour_poses, min_distance=KEYFRAME_DISTANCE, min_rotation=KEYFRAME_ROTATION)


LINK_DISTANCE = 1.5  # m: odometry links (the only value tried; see docs/navigation.md)


def build_config() -> TopoMapBuildConfig:
    """Map-building thresholds in the simulator: the SDK defaults, with ground-truth poses (no drift), and
    odometry links between frames up to 1.5 m apart facing within 90 degrees that the model calls near both
    ways (scene 0, Hard: the map's routes 1.37x the shortest path without them, median, and 1.04x with them;
    ``python -m pignav_demo.diagnose --routes 50 --level hard``)."""
    return TopoMapBuildConfig(odometry_drift=0.0, link_distance=LINK_DISTANCE)


def build_map(frames: list[np.ndarray], poses: np.ndarray, policy: Any) -> TopoMap:
    """The topological map of a tour's frames and poses (keyframes only), scored with ``policy``."""
    keep = keyframes(poses)
    topomap = TopoMap.build([frames[i] for i in keep], poses[keep], policy=policy, config=build_config())
    topomap.info["tour"] = {"version": TOUR_VERSION, "frames": len(frames), "keyframes": keep.tolist(),
                            "length_m": round(path_length(np.asarray(poses)[:, :2]), 3)}
    return topomap


def default_map_dir() -> Path:
    """``$PIGNAV_MAP_DIR`` or ``~/.cache/pignav/topomaps``."""
    env = os.environ.get(MAP_DIR_ENV)
    return Path(env).expanduser() if env else Path("~/.cache/pignav/topomaps").expanduser()


def map_cache_path(world: World, fingerprint: str, map_dir: str | os.PathLike | None = None) -> Path:
    """Where the map of ``world``'s scene for a checkpoint (its sha256 ``fingerprint``) is cached."""
    root = Path(map_dir).expanduser() if map_dir is not None else default_map_dir()
    scene = world.scene
    rule = hashlib.sha256(json.dumps(asdict(build_config()), sort_keys=True).encode()).hexdigest()[:6]
    mount = world.camera.mount()  # a non-standard camera sees other images: a map of its own
    cam = "" if mount == CameraConfig().mount() else \
        "_cam" + hashlib.sha256(json.dumps(mount, sort_keys=True).encode()).hexdigest()[:6]  # fmt: skip
    return root / (f"scene{scene.seed}-{scene.digest()[:8]}_{fingerprint[:16]}_"
                   f"{world.camera.image_size}px{cam}_tour{TOUR_VERSION}_build{rule}")


def load_or_build_map(world: World, policy: Any, *, map_dir: str | os.PathLike | None = None,
                      planner: Planner | None = None, progress: bool = False) -> tuple[TopoMap, Path, bool]:
    """The scene's map for ``policy``: ``(map, cache path, built now?)``; loaded from the cache when it is there,
    else the tour is driven (rendered) and the map built and saved."""
    from .navstack import policy_fingerprint

    path = map_cache_path(world, policy_fingerprint(policy), map_dir)
    register = getattr(policy, "register", None)  # the privileged map oracle learns where images were taken
    if (path / "graph.json").is_file():
        topomap = TopoMap.load(path)
        if callable(register):
            register(topomap.images, topomap.poses)
        return topomap, path, False
    tour = plan_tour(world, planner)
    if progress:
        print(f"exploring scene {world.scene.seed}: {len(tour.poses)} frames, {tour.length:.1f} m ...",
              file=sys.stderr)
    frames = render_tour(world, tour)
    if callable(register):
        register(frames, tour.poses)
    topomap = build_map(frames, tour.poses, policy)
    topomap.save(path, overwrite=True)
    if progress:
        print(f"built {topomap}; saved to {path}", file=sys.stderr)
    return topomap, path, True


def plot_topomap(scene, topomap: TopoMap, out: str | os.PathLike, *, tour: Tour | None = None,
                 plan: list[int] | None = None) -> None:
    """Save a top-down picture of the map over the scene: nodes, consecutive edges (blue), loop closures
    (magenta), odometry links (orange), optionally the tour's waypoints and a plan (a node path, yellow)."""
    import matplotlib.pyplot as plt

    from .plots import draw_scene

    P = topomap.poses
    if P is None:
        raise ValueError("the map has no poses to draw it at")
    fig, ax = plt.subplots(figsize=(9, 6), dpi=110)
    draw_scene(scene, ax, labels=True)
    kinds = {"consecutive": ("tab:blue", 1.2, 3, "consecutive edges"),
             "model": ("magenta", 1.6, 4, "loop closures"), "odometry": ("tab:orange", 0.8, 2, "odometry links")}
    for kind, (color, lw, z, name) in kinds.items():
        segs = [(P[e.a, :2], P[e.b, :2]) for e in topomap.edges
                if (e.kind if e.kind == "consecutive" else e.evidence.get("rule", "model")) == kind]
        for k, (a, b) in enumerate(segs):
            ax.plot([a[0], b[0]], [a[1], b[1]], "-", color=color, lw=lw, zorder=z,
                    label=f"{name} ({len(segs)})" if k == 0 else None)
    ax.quiver(P[:, 0], P[:, 1], np.cos(P[:, 2]), np.sin(P[:, 2]), color="tab:blue", scale=40, width=0.002,
              zorder=5)
    ax.plot(P[:, 0], P[:, 1], "o", color="navy", ms=2.5, zorder=5, label=f"nodes ({len(topomap)})")
    if tour is not None:
        ax.plot(tour.waypoints[:, 0], tour.waypoints[:, 1], "s", color="tab:green", ms=6, zorder=6,
                label="tour waypoints")
    if plan:
        pp = P[np.asarray(plan)]
        ax.plot(pp[:, 0], pp[:, 1], "-", color="gold", lw=3.5, zorder=6, label="plan")
    ax.set_title(f"scene {scene.seed}: {topomap}", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------------------
# Command line (``pignav-demo explore`` and ``python -m pignav_demo.explore``)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", type=int, default=0, metavar="SEED", help="apartment seed (default 0)")
    p.add_argument("--model", default=None, metavar="NAME_OR_DIR",
                   help="bundled checkpoint name or checkpoint directory that scores the map (default: "
                        "pignav-sim-apt0)")
    p.add_argument("--map-dir", default=None, metavar="DIR",
                   help=f"map cache folder (default ${MAP_DIR_ENV} or ~/.cache/pignav/topomaps)")
    p.add_argument("--image-size", type=int, default=None, metavar="PX", help="camera resolution (default 96)")
    p.add_argument("--plot", default=None, metavar="OUT.png", help="write a top-down picture of the graph")
    p.add_argument("--tour-only", action="store_true",
                   help="plan the tour and print it (with --plot: no map, the tour's poses are drawn); no model")


def run_cli(args) -> int:
    from .benchmark import cli_camera, load_policy

    size = args.image_size or CameraConfig().image_size
    # the camera the checkpoint was trained with, unless overridden: the map's frames are what it sees (the tour
    # alone needs no model: the standard camera, with the options given)
    policy = None if args.tour_only else load_policy(args.model)
    camera = cli_camera(policy, size, args)
    with World(args.scene, camera=camera) as world:
        planner = Planner(world.grid)
        tour = plan_tour(world, planner)
        rooms = sorted(set(tour.names) - {"corridor"})
        print(f"tour of scene {args.scene}: {len(tour.poses)} frames, {tour.length:.1f} m, "
              f"{len(tour.waypoints)} waypoints, rooms {', '.join(rooms)}")
        if args.tour_only:
            if args.plot:
                _plot_tour(world.scene, tour, args.plot)
                print(f"wrote {args.plot}")
            return 0
        from .navstack import map_policy

        policy = map_policy(policy, world, planner, args.model or "")
        topomap, path, built = load_or_build_map(world, policy, map_dir=args.map_dir, planner=planner)
        print(f"{topomap} {'built and saved to' if built else 'loaded from'} {path}")
        rej = topomap.info.get("rejected")
        if rej:
            print(f"closure candidates rejected: {rej}")
        links = topomap.info.get("links")
        if links:
            print(f"odometry links (within {topomap.info['config']['link_distance']} m): {links['accepted']} of "
                  f"{links['candidates']} candidates, {links['rejected_by_model']} rejected by the model")
        if args.plot:
            plot_topomap(world.scene, topomap, args.plot, tour=tour)
            print(f"wrote {args.plot}")
    return 0


def _plot_tour(scene, tour: Tour, out) -> None:
    import matplotlib.pyplot as plt

    from .plots import draw_scene

    fig, ax = plt.subplots(figsize=(9, 6), dpi=110)
    draw_scene(scene, ax)
    ax.plot(tour.poses[:, 0], tour.poses[:, 1], "-", color="tab:blue", lw=1.2, label=f"tour {tour.length:.1f} m")
    ax.plot(tour.waypoints[:, 0], tour.waypoints[:, 1], "s", color="tab:green", ms=6, label="waypoints")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from .cli import main as cli_main

    return cli_main(["explore", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
