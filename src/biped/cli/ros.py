"""``biped ros sim | gait | policy | gains | urdf | bag``: the simulation as a ROS 1 node, the gait publisher, the
learned policy as a node, live gains, the URDF, bags."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from biped.cli.common import add_robot_arg, bounded_float, robot_from
from biped.errors import BipedError


def _ros_args(parser: argparse.ArgumentParser) -> None:
    # roslaunch appends remappings (``__name:=biped_sim __log:=...``); rospy reads them from sys.argv itself.
    parser.add_argument("ros_args", nargs="*", metavar="NAME:=VALUE", help="ROS remapping arguments")


def _check_ros_args(args: argparse.Namespace) -> None:
    bad = [a for a in args.ros_args if ":=" not in a]
    if bad:
        raise BipedError(f"unexpected argument {bad[0]!r}: only ROS remappings NAME:=VALUE may follow the options")


def _optional_path(text: str) -> Path | None:
    return Path(text) if text else None


def _import_ros() -> None:
    """ROS 1 importable and a master reachable, or a one-line error (rospy would otherwise wait forever)."""
    try:
        import rosgraph
        import rospy  # noqa: F401
    except ImportError as err:
        raise BipedError(f"ROS 1 (rospy) is not importable: {err}; run `make install` (Debian ROS packages)") from None
    if not rosgraph.is_master_online():
        raise BipedError(f"no ROS master at {rosgraph.get_master_uri()}: start `roscore` (or use roslaunch) first")


def register(sub: argparse._SubParsersAction) -> None:
    ros = sub.add_parser("ros", help="ROS: the simulation as a ROS 1 node, the gait publisher, URDF and bags")
    rsub = ros.add_subparsers(dest="ros_command", required=True, parser_class=type(ros))

    sim = rsub.add_parser("sim", help="run the MuJoCo simulation + PID as the ROS node biped_sim")
    add_robot_arg(sim)
    sim.add_argument("--gains", type=Path, default=None, metavar="FILE", help="PID gains YAML (configs/pid.yaml)")
    sim.add_argument(
        "--rate", type=bounded_float("--rate", 0.0, 1000.0), default=100.0, metavar="HZ",
        help="publish rate of joint_states, tf and /clock in simulation time (default 100)",
    )  # fmt: skip
    sim.add_argument(
        "--realtime-factor", type=bounded_float("--realtime-factor", 0.0, 1000.0, lo_open=False), default=1.0,
        metavar="X", help="simulation speed over the wall clock: 1 real time, 0 as fast as possible (default 1)",
    )  # fmt: skip
    sim.add_argument(
        "--duration", type=bounded_float("--duration", 0.0), default=None, metavar="S",
        help="stop after this much simulation time (default: run until shutdown)",
    )  # fmt: skip
    sim.add_argument("--all-tf", action="store_true", help="publish every link on /tf (no robot_state_publisher)")
    sim.add_argument(
        "--bag", type=_optional_path, default=None, metavar="PATH", help="write the run as a bag on exit ('' = no bag)"
    )
    _ros_args(sim)
    sim.set_defaults(handler=_sim)

    gait = rsub.add_parser("gait", help="publish the spline gait as JointTrajectory commands to biped_sim")
    add_robot_arg(gait)
    gait.add_argument("--gait", type=Path, default=None, metavar="FILE", help="gait parameters YAML")
    gait.add_argument(
        "--duration", type=bounded_float("--duration", 0.0, 3600.0), default=10.0, metavar="S",
        help="length of the walk (default 10)",
    )  # fmt: skip
    gait.add_argument("--topic", default=None, metavar="TOPIC", help="command topic (default /biped_sim/command)")
    _ros_args(gait)
    gait.set_defaults(handler=_gait)

    pol = rsub.add_parser("policy", help="walk biped_sim with a learned walking policy over ROS (node biped_policy)")
    pol.add_argument("model", type=Path, metavar="MODEL", help="a walking-task policy: model zip or exported .onnx")
    pol.add_argument(
        "--speed", type=bounded_float("--speed", 0.0, 10.0, lo_open=False), default=None, metavar="V",
        help="commanded speed, m/s (default: configs/gait.yaml's 0.23; at most the policy's fast gait's)",
    )  # fmt: skip
    pol.add_argument(
        "--duration", type=bounded_float("--duration", 0.0, 3600.0), default=10.0, metavar="S",
        help="length of the walk in simulation time, start and stop included (default 10)",
    )  # fmt: skip
    pol.add_argument("--topic", default=None, metavar="TOPIC", help="command topic (default /biped_sim/command)")
    _ros_args(pol)
    pol.set_defaults(handler=_policy)

    gains = rsub.add_parser("gains", help="show or set the running sim node's PID gains (dynamic_reconfigure)")
    gains.add_argument("set", nargs="*", metavar="NAME=VALUE", help="e.g. hip_kp=45 ankle_kd=6; none: just show")
    gains.add_argument("--node", default="/biped_sim", metavar="NAME", help="node to tune (default /biped_sim)")
    gains.set_defaults(handler=_gains)

    urdf = rsub.add_parser("urdf", help="print the URDF (for a launch file's <param command=...>)")
    add_robot_arg(urdf)
    urdf.set_defaults(handler=_urdf)

    bag = rsub.add_parser("bag", help="write a recorded run (.npz Trajectory) as a ROS bag")
    add_robot_arg(bag)
    bag.add_argument("trajectory", type=Path, metavar="RUN.npz")
    bag.add_argument("out", type=Path, metavar="PATH", help="*.bag (ROS 1) or a directory / *.mcap (ROS 2, MCAP)")
    bag.add_argument("--format", choices=("ros1", "ros2"), default=None, help="override the format from the name")
    bag.add_argument("--rate", type=bounded_float("--rate", 0.0), default=100.0, metavar="HZ", help="default 100")
    bag.set_defaults(handler=_bag)


def _sim(args: argparse.Namespace) -> None:
    from biped.control.pid import load_gains

    _check_ros_args(args)
    robot, gains = robot_from(args), load_gains(args.gains)
    _import_ros()
    from biped.ros.node import run_sim_node

    core = run_sim_node(
        robot,
        gains,
        publish_rate_hz=args.rate,
        realtime_factor=args.realtime_factor,
        all_tf=args.all_tf,
        duration=args.duration,
        bag=args.bag,
    )
    print(f"simulated {core.time:.2f} s; commands accepted {core.accepted}, rejected {core.rejected}")


def _gait(args: argparse.Namespace) -> None:
    from biped.gait.generator import make_gait
    from biped.gait.params import load_gait

    _check_ros_args(args)
    robot = robot_from(args)
    gait = make_gait(robot, load_gait(args.gait), args.duration)
    _import_ros()
    from biped.ros.node import DEFAULT_COMMAND_TOPIC, run_gait_node

    ref = gait.reference
    sent = run_gait_node(ref, ref.t_end, topic=args.topic or DEFAULT_COMMAND_TOPIC)
    print(f"sent {sent} trajectory windows covering {ref.t_end:.2f} s of gait")


def _policy(args: argparse.Namespace) -> None:
    from biped.ros.policy_loop import PolicyCore

    _check_ros_args(args)
    if not args.model.is_file():
        raise BipedError(f"MODEL: {args.model}: no such file")
    core = PolicyCore(args.model, speed=args.speed, duration=args.duration)
    _import_ros()
    from biped.ros.node import DEFAULT_COMMAND_TOPIC, run_policy_node

    run_policy_node(core, topic=args.topic or DEFAULT_COMMAND_TOPIC)
    print(f"walked {args.duration:g} s of gait: {core.acted} control steps acted, {core.stale} on stale input")


def parse_gain_changes(items: list[str]) -> dict[str, float]:
    """``["hip_kp=45", ...]`` to ``{"hip_kp": 45.0}``, each name a known gain and each value in its range."""
    from biped.ros.gains_config import GAIN_MAX, PARAM_NAMES

    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in PARAM_NAMES:
            raise BipedError(f"expected NAME=VALUE with NAME one of {', '.join(PARAM_NAMES)} (got {item!r})")
        hi = GAIN_MAX[name.rsplit("_", 1)[1]]
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not 0.0 <= value <= hi:
            raise BipedError(f"{name} must be a number in [0, {hi:g}] (got {text!r})")
        out[name] = value
    return out


def _gains(args: argparse.Namespace) -> None:
    changes = parse_gain_changes(args.set)
    _import_ros()
    from biped.ros.node import tune_gains

    now = tune_gains(changes, node=args.node)
    print(" ".join(f"{k}={v:g}" for k, v in now.items()))


def _urdf(args: argparse.Namespace) -> None:
    from biped.robot.urdf import to_urdf

    sys.stdout.write(to_urdf(robot_from(args)))


def _bag(args: argparse.Namespace) -> None:
    from biped.ros.bag import write_bag
    from biped.sim.trajectory import Trajectory

    try:
        traj = Trajectory.load(args.trajectory)
    except (OSError, KeyError, ValueError) as err:
        raise BipedError(f"cannot read a trajectory from {args.trajectory}: {err}") from None
    print(f"wrote {write_bag(traj, robot_from(args), args.out, fmt=args.format, rate_hz=args.rate)}")
