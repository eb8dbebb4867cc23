"""``pignav-demo``: the simulated world's command line.

Each subcommand is one ``_add_<name>(subparsers)`` function that declares its options and one
``_cmd_<name>(args) -> int`` function that runs it; register new ones in ``SUBCOMMANDS``.
User mistakes end with a one-line ``error: ...`` message and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys


def _add_out_resume(p) -> None:
    """--out and --resume, as datagen and onpolicy share them."""
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (must not exist or be empty, unless --resume)")
    p.add_argument("--resume", action="store_true",
                   help="finish an interrupted run into --out: give the same options; what it finished is kept, "
                        "the rest is generated, and the result is what an uninterrupted run writes (a finished "
                        "dataset is left as it is)")


def _add_datagen(sub) -> None:
    p = sub.add_parser("datagen", help="generate expert trajectories (GNM layout) in simulated apartments",
                       description="Generate expert trajectories in simulated apartments, written in the GNM "
                                   "layout: OUT/<traj>/<i>.jpg + traj_data.pkl (+ frames.npy) + OUT/dataset.json.")
    p.add_argument("--scene", type=int, action="append", required=True, metavar="SEED",
                   help="apartment seed (repeatable: --scene 0 --scene 1); 0 is the demo apartment")
    p.add_argument("--trajectories", type=int, required=True, metavar="N", help="trajectories per scene")
    _add_out_resume(p)
    p.add_argument("--workers", type=int, default=1, metavar="W",
                   help="parallel processes (default 1; PyBullet holds the GIL, so use processes)")
    p.add_argument("--image-size", type=int, default=96, metavar="PX", help="square camera resolution (default 96)")
    p.add_argument("--seed", type=int, default=0, help="base random seed (default 0); same seed, same dataset")
    _add_camera(p)
    p.add_argument("--spacing", type=float, default=0.25, metavar="M",
                   help="metres between frames, the metric_waypoint_spacing (default 0.25)")
    p.add_argument("--max-length", type=float, default=20.0, metavar="M",
                   help="longest geodesic start-goal distance in metres (default 20)")
    p.add_argument("--max-frames", type=int, default=160, metavar="F",
                   help="cap on frames per trajectory (default 160); a small cap with --recovery-prob 1 gives "
                        "short recoveries from poses facing away from the route")
    p.add_argument("--recovery-prob", type=float, default=0.3, metavar="P",
                   help="share of trajectories that start perturbed (off the route, rotated 34-92 deg), and "
                        "independently of drift-and-recover segments (default 0.3)")
    p.add_argument("--recovery-angle", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="a perturbed start is rotated LO-HI degrees away from the route (default: 34-92, mostly "
                        "out of view); 5 55 keeps the way ahead inside the 120 degree camera's view, so the "
                        "expert turns toward what the robot sees")
    p.add_argument("--contact-prob", type=float, default=0.0, metavar="P",
                   help="share of trajectories that start touching an obstacle beside the route (a door jamb, a "
                        "wall end, furniture), turned so a move ahead would be blocked, as a policy that grazed it "
                        "is left pinned; the expert's first moves are the way out (default 0: none)")
    p.add_argument("--contact-gap", type=float, default=0.05, metavar="M",
                   help="with --contact-prob: a contact start is up to this far from touching, metres (uniform "
                        "from 0; default 0.05)")
    p.add_argument("--branches", type=int, default=1, metavar="K",
                   help="trajectories per task: the task's route plus K-1 that leave it at a random frame for "
                        "another goal, so one observation has several goal-dependent futures (default 1: none)")
    p.add_argument("--branch-prefix", type=int, default=8, metavar="F",
                   help="frames of the shared route a branch keeps before it turns off (default 8)")
    p.add_argument("--no-npy", action="store_true",
                   help="do not write the pre-decoded <traj>/frames.npy arrays (JPEGs only)")
    _add_clearance(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_clearance(p) -> None:
    p.add_argument("--clearance-weight", type=float, default=0.0, metavar="W",
                   help="make the expert keep away from walls where there is room: a cell whose clearance beyond "
                        "the planning margin is under --preferred-clearance costs up to 1+W times its length, "
                        "and paths are not pulled tight past corners (default 0: shortest paths, grazing door "
                        "frames at the margin; session 10's runs in models/pignav-sim-apt0/eval/clearance/ used 3)")
    p.add_argument("--preferred-clearance", type=float, default=0.3, metavar="M",
                   help="with --clearance-weight: metres beyond the margin the expert tries to keep (default 0.3)")


def _add_camera(p, *, recorded: bool = False) -> None:
    """--camera-hfov / --camera-forward / --camera-height. `recorded`: the command runs a checkpoint, whose
    recorded camera is the default (else the standard robot camera is)."""
    default = ("default: the camera the checkpoint was trained with, as `pignav train` recorded it from its data; "
               "else the robot's standard camera, " if recorded else "default: the robot's standard camera, ")
    p.add_argument("--camera-hfov", type=float, default=None, metavar="DEG",
                   help=f"camera field of view, degrees, 10-170 ({default}90)")
    p.add_argument("--camera-forward", type=float, default=None, metavar="M",
                   help=f"camera ahead of the robot's centre, metres, -0.5-0.5; the robot's radius is 0.37 "
                        f"({default}0.2)")
    p.add_argument("--camera-height", type=float, default=None, metavar="M",
                   help=f"camera above the floor, metres, 0.1-2 ({default}0.55)")


def _camera_fields(args) -> dict:
    """The datagen / onpolicy config fields of the --camera-* options that were given."""
    given = {"camera_hfov_deg": args.camera_hfov, "camera_forward_m": args.camera_forward,
             "camera_height_m": args.camera_height}
    return {k: v for k, v in given.items() if v is not None}


def _cmd_datagen(args) -> int:
    from .datagen import DatagenConfig, generate_dataset

    cfg = DatagenConfig(scenes=args.scene, trajectories=args.trajectories, out=args.out, workers=args.workers,
                        image_size=args.image_size, seed=args.seed, spacing=args.spacing,
                        max_length_m=args.max_length, write_npy=not args.no_npy, branches=args.branches,
                        max_frames=args.max_frames, recovery_prob=args.recovery_prob,
                        recovery_angle_deg=None if args.recovery_angle is None else tuple(args.recovery_angle),
                        contact_prob=args.contact_prob, contact_gap=args.contact_gap,
                        branch_prefix=args.branch_prefix, clearance_weight=args.clearance_weight,
                        preferred_clearance=args.preferred_clearance, **_camera_fields(args))
    meta = generate_dataset(cfg, progress=not args.quiet, resume=args.resume)
    print(f"wrote {len(meta['trajectories'])} trajectories, {meta['num_frames']} frames to {args.out}")
    return 0


def _add_eval(sub) -> None:
    p = sub.add_parser("eval", help="SR/SPL image-goal navigation benchmark in a simulated apartment",
                       description="Run the image-goal navigation benchmark (success rate and SPL by difficulty "
                                   "level) for a model, or a built-in reference policy, in one apartment.")
    p.add_argument("--model", default=None, metavar="NAME_OR_DIR",
                   help="bundled checkpoint name, checkpoint directory, or a built-in policy: 'oracle' (the "
                        "shortest-path expert, proves the harness) or 'random' (default: pignav-sim-apt0)")
    p.add_argument("--scene", type=int, default=0, metavar="SEED", help="apartment seed (default 0)")
    p.add_argument("--level", default="all", choices=["easy", "medium", "hard", "all"],
                   help="difficulty by geodesic start-goal distance: easy [2,4) m, medium [4,8) m, hard [8,16) m")
    p.add_argument("--episodes", type=int, default=50, metavar="N", help="episodes per level (default 50)")
    p.add_argument("--seed", type=int, default=0, help="episode-sampling seed (default 0)")
    p.add_argument("--max-steps", type=int, default=100, metavar="N", help="policy steps per episode (default 100)")
    p.add_argument("--image-size", type=int, default=None, metavar="PX",
                   help="camera resolution (default 96, the robot's camera as in datagen; the SDK resizes "
                        "frames to the model's input)")
    _add_camera(p, recorded=True)
    p.add_argument("--json", default=None, metavar="OUT", help="write results (levels + episodes) to this JSON file")
    p.add_argument("--plots", default=None, metavar="DIR", help="write a top-down map per episode to this folder")
    p.add_argument("--mode", default="direct", choices=["direct", "topomap"],
                   help="direct: the policy alone (default); topomap: through the topological map of the scene's "
                        "exploration tour (built once per checkpoint and cached, see --map-dir)")
    p.add_argument("--guard", action=argparse.BooleanOptionalAction, default=None,
                   help="put the depth/range guard (stop/slow-down zones, recoveries) between policy and motion "
                        "(default: on in topomap mode, off in direct mode)")
    p.add_argument("--map-dir", default=None, metavar="DIR",
                   help="topomap cache folder (default $PIGNAV_MAP_DIR or ~/.cache/pignav/topomaps)")
    p.add_argument("--slide", action="store_true",
                   help="DIAGNOSTIC, not the benchmark's rule: a blocked move slides along the obstacle (Habitat's "
                        "allow_sliding) instead of stopping; shows how much of a policy's failures is being "
                        "pinned against walls (the JSON's config.blocked_move records it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_eval(args) -> int:
    from .benchmark import run_eval_cli

    return run_eval_cli(args)


def _add_explore(sub) -> None:
    from .explore import add_arguments

    p = sub.add_parser("explore", help="drive a scene's exploration tour and build (or load) its topological map",
                       description="Plan and render the scene's exploration tour (the expert's coverage route), "
                                   "build its topological map with a checkpoint (cached per scene and checkpoint) "
                                   "and optionally draw the graph over the floor plan.")
    add_arguments(p)
    _add_camera(p, recorded=True)


def _cmd_explore(args) -> int:
    from .explore import run_cli

    return run_cli(args)


def _add_serve(sub) -> None:
    p = sub.add_parser("serve", help="the web demo: click on the floor, watch the robot drive there",
                       description="Serve the interactive web demo (viser): the apartment in 3D, click on the floor "
                                   "to set an image goal, the policy drives the robot there.")
    p.add_argument("--model", default=None, metavar="NAME_OR_DIR",
                   help="bundled checkpoint name, checkpoint directory, 'oracle' (A* expert) or 'random' "
                        "(default: pignav-sim-apt0, else the first bundled checkpoint, else oracle)")
    p.add_argument("--scene", type=int, default=0, metavar="SEED", help="apartment seed (default 0)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1, this machine only; 0.0.0.0 exposes the demo)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if busy)")
    p.add_argument("--image-size", type=int, default=None, metavar="PX",
                   help="camera resolution (default 96, as in datagen; the SDK resizes frames to the model)")
    _add_camera(p, recorded=True)
    p.add_argument("--guard", action=argparse.BooleanOptionalAction, default=True,
                   help="start with the lidar guard on (stop / slow-down zones, a steer or a turn away at a stop, "
                        "recoveries; default on: the bundled model alone pins itself against walls in most "
                        "episodes it fails; the page's Guard switch turns it off)")
    p.add_argument("--stats", action="store_true", help="print the policy and pose-update rates every 5 s")
    p.add_argument("--map-dir", default=None, metavar="DIR",
                   help="topomap cache folder for Explore (default $PIGNAV_MAP_DIR or ~/.cache/pignav/topomaps)")


def _cmd_serve(args) -> int:
    from .serve import run

    return run(args)


def _add_record(sub) -> None:
    p = sub.add_parser("record", help="run one episode headless and write a self-contained HTML replay (meshcat)",
                       description="Run one episode headless and write a self-contained HTML replay (meshcat's "
                                   "static export) that opens in a browser without a server.")
    p.add_argument("--model", default=None, metavar="NAME_OR_DIR",
                   help="as for serve (default: pignav-sim-apt0, else the first bundled checkpoint, else oracle)")
    p.add_argument("--scene", type=int, default=0, metavar="SEED", help="apartment seed (default 0)")
    p.add_argument("--level", default="medium", choices=["easy", "medium", "hard"],
                   help="difficulty of the benchmark episode to replay (default medium)")
    p.add_argument("--episode", type=int, default=0, metavar="I", help="which episode of that level (default 0)")
    p.add_argument("--seed", type=int, default=0, help="episode-sampling seed, as for eval (default 0)")
    p.add_argument("--max-steps", type=int, default=100, metavar="N", help="policy steps (default 100)")
    p.add_argument("--out", required=True, metavar="FILE.html", help="where to write the replay")
    _add_camera(p, recorded=True)


def _cmd_record(args) -> int:
    from .record import run

    return run(args)


def _add_onpolicy(sub) -> None:
    p = sub.add_parser("onpolicy", help="collect a policy's own mistakes, relabelled by the expert (DAgger-style)",
                       description="Let a trained policy drive, hand over to the expert at random steps, and record "
                                   "the expert's drive from there: states the expert alone never visits, in the GNM "
                                   "layout (readable by `pignav train --data OUT`).")
    p.add_argument("--model", required=True, help="bundled checkpoint name or checkpoint directory")
    p.add_argument("--scene", type=int, action="append", required=True, metavar="SEED",
                   help="apartment seed (repeatable)")
    p.add_argument("--rollouts", type=int, required=True, metavar="N", help="rollouts per scene")
    _add_out_resume(p)
    p.add_argument("--handovers", type=int, default=2, metavar="K", help="expert hand-overs per rollout (default 2)")
    p.add_argument("--min-steps", type=int, default=3, metavar="N",
                   help="earliest policy step of a hand-over (default 3)")
    p.add_argument("--max-steps", type=int, default=60, metavar="N",
                   help="hand-over points are drawn from policy steps MIN_STEPS..N (default 60)")
    p.add_argument("--max-frames", type=int, default=160, metavar="N",
                   help="cap on the frames of each recorded expert drive (default 160: to the goal); a short cap "
                        "(e.g. 16) spends the data on the states the policy drove into")
    p.add_argument("--min-length", type=float, default=2.0, metavar="M",
                   help="shortest geodesic start-goal distance of a task, metres (default 2)")
    p.add_argument("--max-length", type=float, default=16.0, metavar="M",
                   help="longest geodesic start-goal distance of a task, metres (default 16)")
    p.add_argument("--handover-at", choices=("steps", "collision", "near-goal"), default="steps",
                   help="'steps': hand over at random policy steps in MIN_STEPS..MAX_STEPS (default); 'collision': at "
                        "each of the policy's first K blocked moves, resuming the policy a few frames into the "
                        "expert's drive so the next one is a new state; 'near-goal': at up to K steps within "
                        "--near-radius of the goal (the final approach), until MAX_STEPS")
    p.add_argument("--near-radius", type=float, default=1.5, metavar="M",
                   help="with --handover-at near-goal: hand over within M metres of the goal (default 1.5; the "
                        "benchmark's success radius is 0.5)")
    p.add_argument("--guard", action="store_true",
                   help="drive the policy through the demo's guard (as `pignav-demo eval --guard` does)")
    p.add_argument("--resume-after", type=int, default=3, metavar="N",
                   help="with --handover-at collision: the frame of the expert's drive the policy resumes from "
                        "(default 3)")
    p.add_argument("--rewind", type=int, default=0, metavar="R",
                   help="with --handover-at collision: hand over from up to R steps before the blocked move (drawn "
                        "uniformly from 0..R), while the wall was still in view (default 0: at the blocked move)")
    p.add_argument("--context-prefix", type=int, default=0, metavar="K",
                   help="write before each recorded drive the K frames the robot saw before the hand-over (its "
                        "real past poses, blocked moves included), as context frames for a model trained with "
                        "`pignav train --context-frames K`; they are never training samples (default 0: none)")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="parallel processes (default 1)")
    p.add_argument("--image-size", type=int, default=96, metavar="PX", help="square camera resolution (default 96)")
    p.add_argument("--seed", type=int, default=0, help="base random seed (default 0)")
    _add_camera(p, recorded=True)
    _add_clearance(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_onpolicy(args) -> int:
    from .dagger import DaggerConfig, generate_onpolicy

    cfg = DaggerConfig(model=args.model, scenes=args.scene, rollouts=args.rollouts, out=args.out,
                       handovers=args.handovers, min_steps=args.min_steps, max_steps=args.max_steps,
                       max_frames=args.max_frames, min_length_m=args.min_length, max_length_m=args.max_length,
                       workers=args.workers, image_size=args.image_size, seed=args.seed,
                       handover_at=args.handover_at, resume_after=args.resume_after, rewind=args.rewind,
                       near_radius=args.near_radius, guard=args.guard, clearance_weight=args.clearance_weight,
                       preferred_clearance=args.preferred_clearance, context_prefix=args.context_prefix,
                       **_camera_fields(args))
    meta = generate_onpolicy(cfg, progress=not args.quiet, resume=args.resume)
    print(f"wrote {len(meta['trajectories'])} trajectories, {meta['num_frames']} frames to {args.out}")
    return 0


def _add_pairs(sub) -> None:
    p = sub.add_parser("pairs", help="frame pairs across a dataset's drives, with the path length between them "
                                     "(for pignav train --cross-prob)",
                       description="For each frame of a simulated dataset, draw frames of other trajectories near it "
                                   "(straight line) and measure the path the robot drives between them (the straight "
                                   "line where it fits, else the planner's shortest path around walls). Writes "
                                   "DATA/pairs.json, which `pignav train --cross-prob P` reads to train the distance "
                                   "head on nearby places of other passes, as a topological map compares them.")
    p.add_argument("data", metavar="DATA", help="dataset folder written by `pignav-demo datagen` or `onpolicy`")
    p.add_argument("--max-distance", type=float, default=3.0, metavar="M",
                   help="straight-line metres a partner frame is at most away (default 3)")
    p.add_argument("--per-frame", type=int, default=4, metavar="K",
                   help="partners drawn per frame, nearer ones more often (default 4)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the draw (default 0)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="where to write (default DATA/pairs.json, where pignav train looks)")
    p.add_argument("--force", action="store_true", help="replace an existing pairs file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_pairs(args) -> int:
    from .pairs import PairsConfig, write_pairs

    cfg = PairsConfig(data=args.data, max_distance=args.max_distance, per_frame=args.per_frame, seed=args.seed)
    path, meta = write_pairs(cfg, out=args.out, force=args.force, progress=not args.quiet)
    s = meta["summary"]
    print(f"wrote {s['pairs']} pairs of {meta['frames']} frames to {path}: median {s['median_m']} m along the path, "
          f"{100 * s['straight_share']:.0f} % in a straight line, {s['longer_than_max_distance']} longer than "
          f"{cfg.max_distance:g} m around walls, {s['unreachable_dropped']} unreachable dropped")
    return 0


SUBCOMMANDS = {"datagen": (_add_datagen, _cmd_datagen), "eval": (_add_eval, _cmd_eval),
               "serve": (_add_serve, _cmd_serve), "record": (_add_record, _cmd_record),
               "onpolicy": (_add_onpolicy, _cmd_onpolicy), "explore": (_add_explore, _cmd_explore),
               "pairs": (_add_pairs, _cmd_pairs)}


def build_parser() -> argparse.ArgumentParser:
    """The ``pignav-demo`` argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(prog="pignav-demo", description="PIG-Nav simulated world: data and benchmark")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add, _ in SUBCOMMANDS.values():
        add(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    errs: tuple[type[BaseException], ...] = (ValueError, FileNotFoundError, FileExistsError, LookupError)
    try:
        from pignav_sdk.errors import PigNavError

        errs += (PigNavError,)
    except ImportError:
        pass
    return errs


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pignav-demo`` console script."""
    # The simulator and the policy share 2 cores here: OpenMP threads that spin while waiting for work
    # starve PyBullet's renderer (a 10 ms policy step took 500 ms). Passive waiting must be set before
    # torch is imported; a value the user exported wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    parser = build_parser()
    args = parser.parse_args(argv)
    _, run = SUBCOMMANDS[args.command]
    try:
        return run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except _user_errors() as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"pignav-demo {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
