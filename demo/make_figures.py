"""Regenerate the pictures of docs/benchmark.md: ``python -m pignav_demo.make_figures [--out docs/img]``.

Writes ``scene_topdown.png`` (seed 0 map), ``scene_camera.png`` (camera frames at a few poses, 128 px),
``scene_birdseye.png`` (a rendered bird's-eye view without ceilings), ``benchmark_episode_*.png`` (oracle
and random episodes of scene 0, one per level) and ``expert_clearance.png`` (the shortest-path expert against
the clearance-keeping one, ``--clearance-weight 3``; ``--only expert_clearance`` makes just that one).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img", help="output folder (default docs/img)")
    ap.add_argument("--only", choices=("expert_clearance",), help="make only this figure")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    expert_clearance_figure(out / "expert_clearance.png")
    if args.only:
        print(f"wrote {out / 'expert_clearance.png'}")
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


if __name__ == "__main__":
    raise SystemExit(main())
