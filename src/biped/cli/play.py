"""``biped play``: drive a walking policy live in MuJoCo's interactive viewer (keys change the speed, push, pause,
reset)."""

from __future__ import annotations

import argparse
import os

from biped.cli.common import bounded_float
from biped.cli.evaluate import add_policy_robot_arg, policy_robot

KEYS_EPILOG = """keys in the viewer:
  Up / Down      command one level faster / slower (the task's levels, e.g. 0 to 0.5 m/s)
  Right / Left   push the waist forward / back (--push N·s over 0.1 s)
  Space          pause / run
  Backspace      start the walk again from standing
  Ctrl-Q         quit (or close the window)
A fall is counted, shown for a second, and the walk starts again. Without a display, `biped eval MODEL --video`
films a policy instead."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "play",
        help="drive a walking policy live in MuJoCo's viewer: keys change the speed, push, pause and reset",
        description="Open MuJoCo's interactive viewer with the robot walking in real time under a walking-task "
        "policy (default: the shipped models/walk.zip), or the spline + PID walk alone with `spline`. The overlay "
        "shows the command, the measured speed and the falls.",
        epilog=KEYS_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "model",
        nargs="?",
        default=None,
        metavar="MODEL",
        help="a walking-task policy zip (or .onnx) or run folder, or `spline` (default: models/walk.zip)",
    )
    p.add_argument(
        "--speed",
        type=bounded_float("--speed", 0.0, 1.0, lo_open=False),
        default=None,
        metavar="V",
        help="the command to start at, m/s, within the policy's command range (default: the reference gait's)",
    )
    p.add_argument(
        "--push",
        type=bounded_float("--push", 0.0, 10.0),
        default=2.0,
        metavar="IMPULSE",
        help="impulse of a push from the keys, N·s (default 2)",
    )
    add_policy_robot_arg(p)
    p.set_defaults(handler=_play)


def _play(args: argparse.Namespace) -> int:
    import sys

    # the viewer draws through GLFW on the display (MUJOCO_GL=egl is for offscreen rendering); before MuJoCo loads
    os.environ["MUJOCO_GL"] = "glfw"
    from biped.play.live import LiveWalk, check_speed, load_player, make_play_env, policy_env_kwargs
    from biped.play.viewer import check_display, run_viewer

    robot = policy_robot(args)
    task = policy_env_kwargs(args.model)["task"]  # the cheap checks first: the policy's task, the speed, the display
    if args.speed is not None:
        check_speed(task, args.speed)
    check_display()
    player = load_player(args.model)
    print(f"{player.label}: planning the reference gaits of every command level ...", file=sys.stderr)
    env = make_play_env(player.env_kwargs, robot)
    live = LiveWalk(env, player.policy, speed=args.speed, push_impulse=args.push)
    status = run_viewer(live, title=player.label)
    walks, falls = live.episodes + live.falls + 1, live.falls
    plural = {True: "s", False: ""}
    print(
        f"closed: {falls} fall{plural[falls != 1]} in {walks} walk{plural[walks != 1]} (the last {status.time_s:.1f} s)"
    )
    return 0
