"""Regenerate the pictures of docs/benchmark.md: ``python -m pignav_demo.make_figures [--out docs/img]``.

Writes ``scene_topdown.png`` (seed 0 map), ``scene_camera.png`` (camera frames at a few poses, 128 px),
``scene_birdseye.png`` (a rendered bird's-eye view without ceilings), ``benchmark_episode_*.png`` (oracle
and random episodes of scene 0, one per level) and ``expert_clearance.png`` (the shortest-path expert against
the clearance-keeping one, ``--clearance-weight 3``; ``--only expert_clearance`` makes just that one) and
``contact_starts.png`` (``pignav-demo datagen --contact-prob``'s starts in scene 0 and the views from a few;
``--only contact_starts``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img", help="output folder (default docs/img)")
    ap.add_argument("--only", choices=("expert_clearance", "contact_starts"), help="make only this figure")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    only = {"expert_clearance": expert_clearance_figure, "contact_starts": contact_starts_figure}
    for name, make in only.items():
        if args.only in (None, name):
            make(out / f"{name}.png")
    if args.only:
        print(f"wrote {out / (args.only + '.png')}")
        return 0

    from .benchmark import LEVELS, EpisodeRunner, OraclePolicy, RandomPolicy, sample_episodes
    from .expert import Planner
    from .plots import plot_episode, plot_scene
    from .robot import World

    with World(0, image_size=128) as world:
        plot_scene(world.scene, out / "scene_topdown.png")
        planner = Planner(world.grid)
        rng = np.random.default_rng(0)
        tiles = []
        for _ in range(4):
            xy = planner.sample_free(rng)
            tiles.append(world.render((xy[0], xy[1], rng.uniform(-np.pi, np.pi))))
        cv2.imwrite(str(out / "scene_camera.png"), cv2.cvtColor(np.concatenate(tiles, 1), cv2.COLOR_RGB2BGR))
        x0, y0, x1, y1 = world.scene.description.bounds
        c = ((x0 + x1) / 2, (y0 + y1) / 2)
        world.set_pose((*planner.sample_free(rng), 0.0))
        bird = world.render_external((c[0], c[1] - 9.0, 15.0), (c[0], c[1] - 0.5, 0.0), size=640, fov_deg=55)
        cv2.imwrite(str(out / "scene_birdseye.png"), cv2.cvtColor(bird, cv2.COLOR_RGB2BGR))
        for name, policy in (("oracle", OraclePolicy()), ("random", RandomPolicy())):
            runner = EpisodeRunner(world, policy, planner=planner)
            for level in LEVELS:
                ep = sample_episodes(planner, 0, level, 1, seed=0)[0]
                plot_episode(world.scene, runner.run(ep), out / f"benchmark_episode_{name}_{level}.png")
    print(f"wrote figures to {out}")
    return 0


def expert_clearance_figure(path: Path, *, tasks: int = 14) -> None:
    """Scene 0: the benchmark's shortest paths and the clearance-keeping expert's for the same random tasks."""
    from .expert import Planner
    from .plots import plot_expert_paths
    from .scene import generate_scene

    scene = generate_scene(0)
    grid = scene.occupancy()
    tight = Planner(grid)
    rng = np.random.default_rng(0)
    pairs = [(tight.sample_free(rng), tight.sample_free(rng)) for _ in range(tasks)]
    plot_expert_paths(scene, pairs, {"shortest (benchmark)": tight,
                                     "clearance-keeping (--clearance-weight 3)": Planner(grid, clearance_weight=3.0)},
                      path)


def contact_starts_figure(path: Path, *, n: int = 400, views: int = 4) -> None:
    """Scene 0: where ``datagen --contact-prob 1`` starts its drives (the robot's outline touching an obstacle at a
    tight spot of a route, as the clearance-keeping expert plans them) and the camera's view from a few of them."""
    import math

    from .datagen import DatagenConfig, _sample_task, contact_pose
    from .expert import Planner
    from .plots import draw_scene, plt
    from .robot import World

    cfg = DatagenConfig(clearance_weight=3.0)
    with World(0, image_size=128) as world:
        planner = Planner(world.grid, clearance_weight=cfg.clearance_weight)
        rng = np.random.default_rng(0)
        poses = []
        while len(poses) < n:
            start, goal = _sample_task(planner, rng, cfg.min_length_m, 8.0)
            pose = contact_pose(world, planner.shortest_path(start, goal), rng, cfg.contact_gap)
            if pose is not None:
                poses.append(pose)
        poses = np.asarray(poses)
        frames = [world.render(p) for p in poses[:views]]
    fig = plt.figure(figsize=(11, 6.2))
    ax = fig.add_axes([0.05, 0.08, 0.55, 0.86])
    draw_scene(world.scene, ax)
    r = world.robot_radius
    for i, (x, y, yaw) in enumerate(poses):
        first = i < views
        ax.add_patch(plt.Circle((x, y), r, fill=False, lw=1.4 if first else 0.3,
                                color="tab:red" if first else "tab:blue", alpha=1.0 if first else 0.5, zorder=3))
        ax.arrow(x, y, 0.3 * math.cos(yaw), 0.3 * math.sin(yaw), width=0.01, head_width=0.07, lw=0,
                 color="tab:red" if first else "tab:blue", alpha=1.0 if first else 0.6, zorder=4)
        if first:
            ax.text(x + 0.4, y + 0.4, str(i + 1), color="tab:red", fontsize=10, weight="bold", zorder=5)
    ax.set_title(f"{n} contact starts in scene 0 (robot outline, heading arrow)", fontsize=10)
    for i, img in enumerate(frames):
        a = fig.add_axes([0.63 + 0.18 * (i % 2), 0.52 - 0.42 * (i // 2), 0.17, 0.38])
        a.imshow(img)
        a.set_title(f"{i + 1}: the camera's view", fontsize=9)
        a.axis("off")
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
