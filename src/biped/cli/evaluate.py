"""``biped eval``: how well a trained policy walks (metrics.json, a video, optionally a ROS bag; the learning curve
when given a run folder)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from biped.cli.common import add_engine_arg, add_robot_arg, bounded_float, positive_int, robot_from
from biped.envs.walk_config import MAX_PUSH_IMPULSE
from biped.errors import ConfigError
from biped.paths import MODELS_DIR

if TYPE_CHECKING:
    from biped.robot.config import RobotConfig

DEFAULT_MODEL = MODELS_DIR / "ddpg_paper.zip"


def _friction(text: str) -> object:
    from biped.envs.randomization import parse_friction

    try:
        return parse_friction(text)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(f"--friction: {err}") from None


def add_model_arg(p: argparse.ArgumentParser) -> None:
    """The optional policy argument shared by ``eval`` and ``compare``."""
    p.add_argument(
        "model",
        type=Path,
        nargs="?",
        default=DEFAULT_MODEL,
        metavar="DIR_OR_MODEL",
        help="a run folder (its best model) or a policy zip (default: models/ddpg_paper.zip)",
    )


def add_policy_robot_arg(p: argparse.ArgumentParser) -> None:
    """The shared ``--robot FILE``, but defaulting to None: the robot the policy's env was built with."""
    add_robot_arg(p, "the robot the policy was trained on")


def policy_robot(args: argparse.Namespace) -> RobotConfig | None:
    """The robot of ``--robot FILE``, or None when the flag was not given."""
    return None if args.robot is None else robot_from(args)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="evaluate a trained policy: gait metrics, return, fall rate, video")
    add_model_arg(p)
    p.add_argument("--episodes", type=positive_int("--episodes"), default=5, metavar="N")
    p.add_argument("--friction", type=_friction, default=None, metavar="LO:HI", help="floor friction range")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the first episode")
    p.add_argument(
        "--speed",
        type=bounded_float("--speed", 0.0, 1.0, lo_open=False),
        default=None,
        metavar="V",
        help="walking-task policies: evaluate at this commanded speed, m/s (default: the training levels)",
    )
    p.add_argument(
        "--push",
        type=bounded_float("--push", 0.0, MAX_PUSH_IMPULSE, lo_open=False),
        default=None,
        metavar="IMPULSE",
        help="walking-task policies: one push of IMPULSE N·s on the waist (0.1 s, random time mid-walk, ± x)",
    )
    p.add_argument(
        "--duration",
        type=bounded_float("--duration", 4.5, 120.0, lo_open=False),
        default=None,
        metavar="S",
        help="episode length, s (default: the policy's training episodes; 4.5 to 120, a planned walk needs 4.5)",
    )
    p.add_argument(
        "--randomize",
        action="store_true",
        help="walking-task policies: keep the training randomization of masses, motors, latency and sensor noise",
    )
    p.add_argument(
        "--spline-only",
        action="store_true",
        help="walking-task policies: a zero residual instead, the spline + PID walk alone under the same conditions",
    )
    p.add_argument(
        "--terrain",
        default=None,
        metavar="KIND:PARAMS",
        help="ground to evaluate on (slope:5, stairs:0.03:0.25, rough:0.01:0.2, patches:0.3:0.5; biped walk "
        "--terrain lists them); the policy walks it blind",
    )
    add_engine_arg(p)
    p.add_argument("--video", action=argparse.BooleanOptionalAction, default=True, help="MP4 of the first episode")
    p.add_argument("--bag", type=Path, default=None, metavar="PATH", help="ROS bag of the first episode")
    p.add_argument("--out", type=Path, default=Path("runs/eval"), metavar="DIR")
    add_policy_robot_arg(p)
    p.set_defaults(handler=_eval)

    c = sub.add_parser("curve", help="draw the learning curve (paper Fig. 6) of a run folder or of its saved CSV")
    c.add_argument("source", type=Path, nargs="+", metavar="RUN_DIR_OR_CSV")
    c.add_argument(
        "--wall-time",
        action="store_true",
        help="evaluation return and fall rate of one or more run folders against training wall time",
    )
    c.add_argument("--out", type=Path, required=True, metavar="PNG")
    c.add_argument("--csv", type=Path, default=None, metavar="CSV", help="also write the binned data (run folder)")
    c.add_argument("--bin-steps", type=positive_int("--bin-steps"), default=10_000, metavar="N")
    c.add_argument("--title", default="DDPG on biped/BipedWalk-v0 (eq. 4 reward)")
    c.set_defaults(handler=_curve)


def _eval(args: argparse.Namespace) -> int:
    from biped.io import write_json
    from biped.rl.evaluate import EVAL_SEED, evaluate
    from biped.rl.train import best_model_in

    src: Path = args.model
    if not src.exists():
        raise ConfigError(f"{src}: no such run folder or model file")
    if args.seed is not None and args.seed < 0:
        raise ConfigError(f"--seed must be >= 0 (got {args.seed})")
    model_path = best_model_in(src) if src.is_dir() else src
    if model_path.suffix == ".zip":
        from biped.rl.algos import read_model_info
        from biped.rl.provenance import describe

        print("\n".join(describe(read_model_info(model_path).provenance)))
    robot = policy_robot(args)
    overrides: dict[str, object] = {}
    if args.duration is not None:
        overrides["episode_duration"] = args.duration
    if args.terrain is not None:
        from biped.terrain import parse_terrain

        overrides["terrain"] = str(parse_terrain(args.terrain))
    summary, episodes, env = evaluate(
        model_path,
        episodes=args.episodes,
        friction=args.friction,
        seed=EVAL_SEED if args.seed is None else args.seed,
        film_first=args.video,
        robot=robot,
        speed=args.speed,
        push=args.push,
        randomize=args.randomize,
        spline_only=args.spline_only,
        env_overrides=overrides,
        engine=args.engine,
    )
    if robot is not None:
        summary["robot_file"] = str(args.robot)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    first = episodes[0]
    first.traj.save(out / "episode_0.npz")
    if args.video and first.qpos_frames.shape[0] > 0:
        from biped.rl.evaluate import video_overlay, write_filmstrip
        from biped.sim.render import DEFAULT_FPS, render_video

        title = "spline + PID" if args.spline_only else model_path.name
        summary["video"] = str(
            render_video(
                env.sim.render_model,
                first.qpos_frames,
                out / "episode_0.mp4",
                DEFAULT_FPS,
                overlay=video_overlay(env, first, title),
            )
        )
        summary["filmstrip"] = str(
            write_filmstrip(env.sim.render_model, first.qpos_frames, out / "episode_0_strip.png")
        )
    if args.bag is not None:
        from biped.ros.bag import write_bag

        summary["bag"] = str(write_bag(first.traj, env.robot, args.bag))
    if src.is_dir():
        from biped.rl.curves import learning_curve, plot_learning_curve, write_curve_csv

        curve = learning_curve(src)
        summary["learning_curve"] = str(plot_learning_curve(curve, out / "learning_curve.png"))
        write_curve_csv(curve, out / "learning_curve.csv")
    write_json(out / "metrics.json", summary)
    g = summary["gait"]
    print(
        f"{model_path}: {summary['episodes']} episodes, return {summary['mean_episode_return']:.1f} "
        f"(per step {summary['mean_reward_per_step']:.2f}), fall rate {summary['fall_rate']:.2f}, "
        f"distance {g['distance_m']:.2f} m, speed {g['mean_speed_mps'] or 0.0:.3f} m/s, "
        f"episode {summary['mean_episode_length_s']:.1f} s"
    )
    if "walking_speed_mps" in g:
        stride = g.get("stride_length_m") or {}
        print(
            f"walking phase: speed {g['walking_speed_mps'] or 0.0:.3f} m/s at command {g['command_mps']:.3f} m/s, "
            f"stride {stride.get('mean') or 0.0:.3f} ± {stride.get('std') or 0.0:.3f} m, "
            f"cost of transport {g.get('cost_of_transport') or 0.0:.3f}"
        )
    if "pushes_survived" in summary:
        f, b = summary["pushes_survived"]["forward"], summary["pushes_survived"]["backward"]
        print(f"pushes survived: forward {f[0]} of {f[1]}, backward {b[0]} of {b[1]}")
    print(f"wrote {out / 'metrics.json'}")
    return 0


def _wall_curve(args: argparse.Namespace) -> int:
    from biped.rl.curves import plot_wall_time, wall_time_curve, write_wall_time_csv

    for src in args.source:
        if not src.is_dir():
            raise ConfigError(f"{src}: --wall-time takes run folders")
    curves = [wall_time_curve(src) for src in args.source]
    if args.csv is not None:
        print(f"wrote {write_wall_time_csv(curves, args.csv)}")
    print(f"wrote {plot_wall_time(curves, args.out, title=args.title)}")
    return 0


def _curve(args: argparse.Namespace) -> int:
    from biped.rl.curves import learning_curve, plot_learning_curve, read_curve_csv, write_curve_csv

    if args.wall_time or len(args.source) > 1:
        return _wall_curve(args)
    src: Path = args.source[0]
    if src.is_dir():
        curve = learning_curve(src, bin_steps=args.bin_steps)
        if args.csv is not None:
            print(f"wrote {write_curve_csv(curve, args.csv)}")
    elif src.is_file():
        curve = read_curve_csv(src)
    else:
        raise ConfigError(f"{src}: no such run folder or curve CSV")
    print(f"wrote {plot_learning_curve(curve, args.out, title=args.title)}")
    return 0
