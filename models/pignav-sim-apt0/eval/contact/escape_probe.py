"""Session 19: does a policy leave a contact it starts in? The benchmark's episodes (scene 0, one level), each
started not at its start but touching an obstacle beside its own route, as `pignav-demo datagen --contact-prob`
places its contact starts (`pignav_demo.datagen.contact_pose`, from a seed of its own, so not a training pose);
the goal and the 100-step budget are the episode's. Reports the share that leave the contact (the robot's first
move not blocked at once, and more than 0.3 m from the contact pose within 10 steps), that are still there at the
end, and the success rate from there.

    python models/pignav-sim-apt0/eval/contact/escape_probe.py --model runs/contact_contact/last \
        --json models/pignav-sim-apt0/eval/contact/escape_contact_easy.json
"""

import argparse
import json

import numpy as np
from pignav_demo.benchmark import Episode, EpisodeRunner, load_policy, sample_episodes
from pignav_demo.datagen import contact_pose
from pignav_demo.diagnose import world_for
from pignav_demo.expert import Planner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0", help="checkpoint name or directory")
    ap.add_argument("--level", default="easy", choices=["easy", "medium", "hard"])
    ap.add_argument("--episodes", type=int, default=50, help="the benchmark's first N episodes of the level")
    ap.add_argument("--seed", type=int, default=12345, help="seed of the contact poses (not a datagen seed)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    policy = load_policy(args.model)
    world = world_for(0, policy, 96)
    try:
        planner = Planner(world.grid)
        runner = EpisodeRunner(world, policy, planner=planner)
        rows = []
        for ep in sample_episodes(planner, 0, args.level, args.episodes, 0):
            rng = np.random.default_rng(np.random.SeedSequence([args.seed, ep.index]))
            pose = contact_pose(world, ep.shortest_path, rng)
            if pose is None:
                continue
            start = tuple(float(v) for v in pose)
            runner.reset(Episode(ep.scene, ep.level, ep.index, start, ep.goal, ep.geodesic, ep.shortest_path))
            if runner.done:  # the contact pose is within the success radius of the goal: nothing to leave
                continue
            first_blocked, left, steps_to_leave = None, False, None
            while not runner.done:
                info = runner.step()
                if first_blocked is None:
                    first_blocked = bool(info["collided"] and info["moved"] < 0.01)
                if not left and np.hypot(*(world.pose[:2] - pose[:2])) > 0.3:
                    left, steps_to_leave = True, runner.steps
            d_end = float(np.hypot(*(world.pose[:2] - pose[:2])))
            rows.append({"episode": ep.index, "first_move_blocked": first_blocked,
                         "left_within_10": bool(left and steps_to_leave <= 10), "left": left,
                         "at_contact_at_end": d_end < 0.05, "success": bool(runner.success),
                         "collisions": runner.collisions})
    finally:
        world.close()
    n = len(rows)
    out = {"model": args.model, "level": args.level, "episodes": n, "seed": args.seed,
           "first_move_blocked": sum(r["first_move_blocked"] for r in rows) / n,
           "left_within_10_steps": sum(r["left_within_10"] for r in rows) / n,
           "still_at_contact_at_end": sum(r["at_contact_at_end"] for r in rows) / n,
           "success_rate": sum(r["success"] for r in rows) / n, "rows": rows}
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
