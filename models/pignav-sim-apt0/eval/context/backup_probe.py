"""Session 13, a diagnostic (not the benchmark's rule, not a safety layer to ship): what would a policy gain if
it learned only "when my last move did not move me, back straight up"? After every move that left the robot
where it was (under 1 cm, 1 degree), the next step backs 0.25 m straight up (collision-checked) instead of
following the waypoints; otherwise the policy drives as in `pignav-demo eval`. Backing straight up is always
close to free (the robot came from there), so it is an escape a camera-only policy could learn from its context.

    V4=$(bash models/pignav-sim-apt0/eval/version.sh 4)   # version 4, from git
    python models/pignav-sim-apt0/eval/context/backup_probe.py --model $V4 \
        --json models/pignav-sim-apt0/eval/context/backup_probe_v4_s0.json
"""

import argparse

import numpy as np
from pignav_demo.benchmark import EpisodeRunner, Move, load_policy, sample_episodes, summarize
from pignav_demo.diagnose import print_json
from pignav_demo.expert import Planner
from pignav_demo.robot import World
from tqdm import tqdm


class BackUpWhenBlocked:
    """Motion hook: back straight up one step after a move that did not move the robot."""

    def __init__(self, back_m: float = 0.25) -> None:
        self.back_m, self.last, self.backups = back_m, None, 0

    def begin_episode(self, world, episode) -> None:
        self.last = None

    def move(self, world, waypoints, step_m, step) -> Move:
        pose = np.asarray(world.pose, float)
        stuck = self.last is not None and np.hypot(*(pose[:2] - self.last[:2])) < 0.01 and abs(
            (pose[2] - self.last[2] + np.pi) % (2 * np.pi) - np.pi) < np.radians(1)  # fmt: skip
        self.last = pose
        if stuck:
            self.backups += 1
            return Move(step_m, relative=(-self.back_m, 0.0, 0.0))
        return Move(step_m)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="pignav-sim-apt0")
    ap.add_argument("--levels", nargs="+", default=["easy", "medium"])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    policy = load_policy(args.model)
    world = World(0, image_size=96)
    try:
        planner = Planner(world.grid)
        hook = BackUpWhenBlocked()
        runner = EpisodeRunner(world, policy, planner=planner, motion=hook)
        eps = [e for lv in args.levels for e in sample_episodes(planner, 0, lv, args.episodes, 0)]
        results = [runner.run(e) for e in tqdm(eps, desc="backup probe", unit="ep")]
    finally:
        world.close()
    out = {"model": args.model, "rule": "back 0.25 m straight up after a move that left the robot in place "
           "(diagnostic)", "backups": hook.backups, "levels": summarize(results)}  # fmt: skip
    print_json(out, args.json)


if __name__ == "__main__":
    main()
