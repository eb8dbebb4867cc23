"""Session 30: data for a pretext that isolates image matching. At random free spots of the given scenes the robot
turns in place from a random heading by delta (random sign, |delta| uniform in [LO, HI] degrees) in STEPS equal turns,
one frame at each heading, through version 6's camera (rear-mounted, 120 deg). A GNM-layout dataset: positions stay
put, yaws turn, so a sample's goal is the same spot seen 0..delta further round, its relative pose (0, 0, yaw) and
its waypoints "turn in place". Can the ViT tell the yaw between two views of one spot at all? If it cannot, it cannot
steer toward a goal it sees either.

    python models/pignav-sim/eval/matching/make_rotations.py --scenes 1-20 --spots 100 --out data/rot20
"""

import argparse
import math
from pathlib import Path

import numpy as np
from pignav_demo.datagen import DatagenConfig, Trajectory, _world_for, traj_name, write_dataset_json, write_trajectory
from tqdm.auto import tqdm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="1-20", help="scene seeds, LO-HI")
    ap.add_argument("--spots", type=int, default=100, help="turns per scene")
    ap.add_argument("--steps", type=int, default=8, help="equal turns per spot (frames: steps + 1)")
    ap.add_argument("--angle", type=float, nargs=2, default=(10.0, 60.0), metavar=("LO", "HI"),
                    help="|delta| in degrees, uniform")
    ap.add_argument("--seed", type=int, default=301)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    lo, hi = (int(v) for v in args.scenes.split("-"))
    cfg = DatagenConfig(scenes=list(range(lo, hi + 1)), trajectories=args.spots, out=args.out, seed=args.seed,
                        clearance_weight=3.0, camera_hfov_deg=120.0, camera_forward_m=-0.35, camera_height_m=0.55)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for scene in tqdm(cfg.scenes, desc="scenes"):
        world, planner = _world_for(scene, cfg.camera, (cfg.clearance_weight, cfg.preferred_clearance))
        for k in range(args.spots):
            rng = np.random.default_rng(np.random.SeedSequence([args.seed, scene, k]))
            for _ in range(100):
                xy = planner.sample_free(rng)
                if world.is_free(float(xy[0]), float(xy[1])):
                    break
            else:
                raise SystemExit(f"scene {scene}: no free spot for the robot in 100 tries")
            yaw0 = rng.uniform(-math.pi, math.pi)
            delta = rng.choice([-1, 1]) * math.radians(rng.uniform(*args.angle))
            yaws = yaw0 + delta * np.arange(args.steps + 1) / args.steps
            frames = np.stack([world.render((float(xy[0]), float(xy[1]), float(y))) for y in yaws])
            yaws = (yaws + math.pi) % (2 * math.pi) - math.pi
            positions = np.tile(np.asarray(xy, np.float64)[:2], (len(yaws), 1))
            traj = Trajectory(traj_name(scene, k), scene, positions, yaws, frames, positions[-1], False, False)
            write_trajectory(traj, out)
            rows.append({"name": traj.name, "scene": scene, "index": k, "frames": len(yaws), "length_m": 0.0,
                         "turn_deg": round(math.degrees(delta), 2)})
    write_dataset_json(out, cfg, rows, seed=args.seed,
                       pretext={"kind": "turn in place", "steps": args.steps, "angle_deg": list(args.angle)})
    print(f"wrote {len(rows)} turns ({sum(r['frames'] for r in rows)} frames) to {out}")


if __name__ == "__main__":
    main()
