"""Top-down pictures of scenes and episodes (matplotlib, Agg backend; world frame, metres)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .scene import Scene  # noqa: E402


def draw_scene(scene: Scene, ax, *, labels: bool = True) -> None:
    """Draw floors (tinted by each room's floor texture), obstacles and props on ``ax`` (x east, y north)."""
    desc = scene.description
    for room in desc.rooms:
        x0, y0, x1, y1 = room.rect
        tex = scene.textures.get(f"floor_{room.name}")
        col = tex.reshape(-1, 3).mean(0) / 255 if tex is not None else (0.9, 0.9, 0.9)
        col = 0.55 + 0.45 * np.asarray(col)
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color=col, zorder=0))
        if labels:
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, room.kind, ha="center", va="center", fontsize=7,
                    color="0.35", zorder=1)
    for b in desc.boxes:
        if b.obstacle and b.center[2] - b.size[2] / 2 < 0.7:
            x0, y0, x1, y1 = b.rect()
            c = "0.15" if b.name == "wall" else "0.5"
            ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color=c, lw=0, zorder=2))
    for pr in desc.props:
        if pr.footprint is not None:
            x0, y0, x1, y1 = pr.footprint
            ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="tab:purple", lw=0, zorder=2))
    x0, y0, x1, y1 = desc.bounds
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def plot_scene(scene: Scene, path: str | Path) -> None:
    """Save a top-down map of ``scene`` to ``path`` (PNG)."""
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    draw_scene(scene, ax)
    ax.set_title(f"scene {scene.seed}: {len(scene.description.rooms) - 1} rooms + corridor")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_episode(scene: Scene, result, path: str | Path) -> None:
    """Save a top-down map of one episode: shortest path (green dashed), driven path (blue), start, goal."""
    ep = result.episode
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=90)
    draw_scene(scene, ax, labels=False)
    sp = ep.shortest_path
    ax.plot(sp[:, 0], sp[:, 1], "--", color="tab:green", lw=2, label=f"shortest path {ep.geodesic:.1f} m", zorder=3)
    tr = np.asarray(result.trajectory)
    ax.plot(tr[:, 0], tr[:, 1], "-", color="tab:blue", lw=1.8, label=f"driven {result.path_length:.1f} m",
            zorder=4)
    ax.plot(*ep.start[:2], "o", color="tab:blue", ms=8, zorder=5)
    ax.arrow(ep.start[0], ep.start[1], 0.5 * np.cos(ep.start[2]), 0.5 * np.sin(ep.start[2]), width=0.05,
             color="tab:blue", zorder=5)
    ax.plot(*ep.goal[:2], "*", color="tab:red", ms=14, zorder=5, label="goal")
    ax.add_patch(plt.Circle(ep.goal[:2], 0.5, fill=False, color="tab:red", ls=":", zorder=5))
    ax.set_title(f"{ep.level} #{ep.index}: {'success' if result.success else 'failure'}, SPL {result.spl:.2f}, "
                 f"{result.steps} steps, {result.collisions} collisions", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_expert_paths(scene: Scene, pairs, planners: dict, path: str | Path) -> None:
    """Save a top-down map with each planner's path for each (start, goal) pair; ``planners``: label -> Planner.

    The legend gives each planner's share of path length within 0.15 m of touching an obstacle (robot circle
    against the occupancy grid's clearance) and its median path length over the first planner's.
    """
    from .expert import path_length, resample

    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    draw_scene(scene, ax, labels=False)
    first_lengths = None
    for (label, planner), color in zip(planners.items(), ("tab:red", "tab:green", "tab:blue"), strict=False):
        near, total, lengths = 0.0, 0.0, []
        for a, b in pairs:
            p = planner.shortest_path(a, b)
            d = path_length(p)
            lengths.append(d)
            pts = resample(p, np.linspace(0, d, int(d / 0.02) + 2))
            near += float(np.sum(planner.grid.clearance_at(pts[:, 0], pts[:, 1]) < planner.robot_radius + 0.15))
            total += len(pts)
            ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=1.4, zorder=3, alpha=0.85)
        if first_lengths is None:
            first_lengths = lengths
        ratio = float(np.median(np.asarray(lengths) / np.maximum(first_lengths, 1e-9)))
        ax.plot([], [], "-", color=color, lw=1.4,
                label=f"{label}: {100 * near / max(total, 1):.0f}% of path within 0.15 m of touching, "
                      f"length x{ratio:.2f} (median)")
    for a, b in pairs:
        ax.plot(*a[:2], "o", color="0.2", ms=3, zorder=4)
        ax.plot(*b[:2], "*", color="0.2", ms=6, zorder=4)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"scene {scene.seed}: expert paths for {len(pairs)} random tasks", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
