"""Cross-drive frame pairs of a simulated dataset, with the path length between them (``pignav-demo pairs``).

A topological map places the robot by asking which of its nearby places it is at, places recorded on other passes
than the robot's; training's plain samples show near pairs only along one drive. This writes, for a dataset whose
trajectories share a scene's world frame (as `pignav-demo datagen` / ``onpolicy`` write them), frames of *other*
trajectories within ``max_distance`` metres (straight line) of each frame, with the length of the shortest path the
robot can drive between them: the straight line where the robot fits along it, else the planner's shortest path
(around a wall, such a pair can be many metres apart). `pignav train --cross-prob P` reads the file
(`pignav_sdk.train.dataset.read_pairs`) and trains the distance head on it; the SDK needs no simulator for that.

Partners are drawn with weights 1 / max(r, 0.25 m) at straight-line distance r, so pair distances come out roughly
uniform in r rather than crowded at the far edge of the disc (whose area grows with r).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pignav_sdk.errors import InvalidInputError
from pignav_sdk.train.dataset import PAIRS_FILE, read_traj_data

from .expert import Planner
from .scene import generate_scene

GENERATOR = "pignav_demo.pairs/1"
NEAR_FLOOR_M = 0.25  # partner weights 1 / max(r, this)


@dataclass
class PairsConfig:
    """Options of `make_pairs` (the ``pignav-demo pairs`` flags)."""

    data: str
    max_distance: float = 3.0  # straight-line metres a partner is at most from the frame
    per_frame: int = 4  # partners drawn per frame (fewer where fewer are near)
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.max_distance, (int, float)) and 0 < self.max_distance <= 20):
            raise InvalidInputError(f"max_distance must be a number of metres in (0, 20], got {self.max_distance!r}")
        if isinstance(self.per_frame, bool) or not isinstance(self.per_frame, int) or not 1 <= self.per_frame <= 64:
            raise InvalidInputError(f"per_frame must be an integer in 1..64, got {self.per_frame!r}")


def _scene_rows(data: Path) -> list[tuple[str, int]]:
    """(trajectory folder, scene) of every trajectory `dataset.json` lists whose folder exists."""
    path = data / "dataset.json"
    if not path.is_file():
        raise InvalidInputError(f"{data}: no dataset.json; pairs need a dataset written by `pignav-demo datagen` or "
                                "`pignav-demo onpolicy` (trajectories in a scene's world frame)")  # fmt: skip
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InvalidInputError(f"{path}: not JSON ({exc})") from None
    if not str(meta.get("frame", "")).startswith("world"):
        raise InvalidInputError(f"{path}: its trajectories are not in a shared world frame (its 'frame' is "
                                f"{meta.get('frame')!r}); pairs across drives need one")  # fmt: skip
    rows = [(str(r["name"]), int(r["scene"])) for r in meta.get("trajectories", [])
            if isinstance(r, dict) and "name" in r and "scene" in r and (data / str(r["name"])).is_dir()]  # fmt: skip
    if len(rows) < 2:
        raise InvalidInputError(f"{path}: lists {len(rows)} trajectories with a scene and a folder; pairs across "
                                "drives need at least 2")  # fmt: skip
    return rows


def path_metres(planner: Planner, a: np.ndarray, b: np.ndarray) -> float:
    """Metres the robot drives from `a` to `b`: the straight line where the robot fits along it, else the planner's
    shortest path (inf when there is none)."""
    if planner._los(a, b, planner.robot_free):
        return float(math.hypot(*(b - a)))
    return planner.geodesic_distance(a, b)


def make_pairs(cfg: PairsConfig, *, progress: bool = True) -> dict:
    """The pairs file's content for `cfg.data` (see the module docstring); nothing is written."""
    from tqdm.auto import tqdm

    data = Path(cfg.data)
    rows = _scene_rows(data)
    names = [n for n, _ in rows]
    positions = [read_traj_data(data / n / "traj_data.pkl")[0] for n in names]
    traj = np.concatenate([np.full(len(p), k) for k, p in enumerate(positions)])
    frame = np.concatenate([np.arange(len(p)) for p in positions])
    xy = np.concatenate(positions)
    scene = np.array([rows[k][1] for k in traj])
    rng = np.random.default_rng(cfg.seed)
    chosen: set[tuple[int, int]] = set()
    for f in tqdm(range(len(xy)), desc="drawing partners", unit="frame", disable=not progress):
        r = np.linalg.norm(xy - xy[f], axis=1)
        near = np.flatnonzero((r <= cfg.max_distance) & (traj != traj[f]) & (scene == scene[f]))
        if len(near) == 0:
            continue
        w = 1.0 / np.maximum(r[near], NEAR_FLOOR_M)
        pick = rng.choice(near, size=min(cfg.per_frame, len(near)), replace=False, p=w / w.sum())
        chosen.update((min(f, int(g)), max(f, int(g))) for g in pick)
    # grouped by the goal's scene and place, so each planner distance field is computed once for its pairs
    pairs = sorted(chosen, key=lambda p: (scene[p[1]], *np.round(xy[p[1]], 1), p))
    planners: dict[int, Planner] = {}
    out, unreachable, straight = [], 0, 0
    for a, b in tqdm(pairs, desc="path lengths", unit="pair", disable=not progress):
        s = int(scene[a])
        if s not in planners:
            planners.clear()  # one scene's fields at a time
            planners[s] = Planner(generate_scene(s).occupancy(0.05), cache_size=64)
        d = path_metres(planners[s], xy[a], xy[b])
        if not math.isfinite(d):
            unreachable += 1
            continue
        straight += abs(d - float(np.linalg.norm(xy[b] - xy[a]))) < 1e-9
        out.append([int(traj[a]), int(frame[a]), int(traj[b]), int(frame[b]), round(d, 3)])
    if not out:
        raise InvalidInputError(f"{data}: no two frames of different trajectories are within {cfg.max_distance} m "
                                "of each other; give a larger --max-distance")  # fmt: skip
    metres = np.array([p[4] for p in out])
    return {
        "generator": GENERATOR,
        "metric": "metres the robot drives between the two frames' positions: the straight line where it fits "
                  "along it, else the planner's shortest path",
        "options": {"max_distance_m": cfg.max_distance, "per_frame": cfg.per_frame, "seed": cfg.seed},
        "frames": int(len(xy)),
        "summary": {"pairs": len(out), "straight_share": round(straight / len(out), 4),
                    "unreachable_dropped": unreachable, "median_m": round(float(np.median(metres)), 3),
                    "longer_than_max_distance": int((metres > cfg.max_distance).sum())},
        "trajectories": names,
        "pairs": out,
    }


def write_pairs(cfg: PairsConfig, *, out: str | Path | None = None, force: bool = False,
                progress: bool = True) -> tuple[Path, dict]:  # fmt: skip
    """`make_pairs` into `out` (default: DATA/pairs.json, where `pignav train --cross-prob` reads it); an existing
    file is kept unless `force`. Returns (path, content)."""
    path = Path(out) if out is not None else Path(cfg.data) / PAIRS_FILE
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; give --force to write it again")
    meta = make_pairs(cfg, progress=progress)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(meta, separators=(",", ":")))
    os.replace(tmp, path)
    return path, meta
