"""``biped compare``: the spline + PID walk and trained policies on the same metrics, as a table and a figure."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from biped.cli.common import bounded_float, positive_int
from biped.cli.evaluate import add_policy_robot_arg, policy_robot
from biped.errors import ConfigError
from biped.paths import MODELS_DIR

if TYPE_CHECKING:
    from biped.sim.trajectory import Trajectory

#: The shipped policies: the paper's DDPG and the walking task's hybrid controller.
DEFAULT_MODELS = (MODELS_DIR / "ddpg_paper.zip", MODELS_DIR / "walk.zip")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="spline + PID walk vs trained policies: metrics table and figure")
    p.add_argument(
        "models",
        type=Path,
        nargs="*",
        default=list(DEFAULT_MODELS),
        metavar="DIR_OR_MODEL",
        help="run folders (their best model) or policy zips (default: models/ddpg_paper.zip models/walk.zip)",
    )
    p.add_argument(
        "--speed",
        type=bounded_float("--speed", 0.0, 1.0, lo_open=False),
        default=None,
        metavar="V",
        help="command of walking-task policies, m/s (default: the spline walk's, configs/gait.yaml)",
    )
    p.add_argument("--friction", type=bounded_float("--friction", 0.0, 5.0), default=0.75, metavar="MU")
    p.add_argument("--duration", type=bounded_float("--duration", 0.0, 120.0), default=20.0, metavar="S")
    p.add_argument("--episodes", type=positive_int("--episodes"), default=3, metavar="N")
    p.add_argument("--out", type=Path, default=Path("runs/compare"), metavar="DIR")
    add_policy_robot_arg(p)
    p.set_defaults(handler=_compare)


def _compare(args: argparse.Namespace) -> int:
    from biped.io import atomic_write_text, write_json
    from biped.rl.compare import compare, markdown_table, plot_comparison, plot_joint_traces
    from biped.rl.train import best_model_in

    paths = []
    for src in args.models:
        if not src.exists():
            raise ConfigError(f"{src}: no such run folder or model file")
        paths.append(best_model_in(src) if src.is_dir() else src)
    trajectories: dict[str, Trajectory] = {}
    result = compare(paths, policy_robot(args), args.friction, args.duration, args.episodes, args.speed, trajectories)
    if args.robot is not None:
        result["robot_file"] = str(args.robot)
    out: Path = args.out
    table = markdown_table(result)
    write_json(out / "compare.json", result)
    atomic_write_text(out / "compare.md", table)
    plot_comparison(result, out / "compare.png")
    plot_joint_traces(trajectories, out / "joints.png")
    print(table, end="")
    print(f"wrote {out / 'compare.json'}, {out / 'compare.md'}, {out / 'compare.png'}, {out / 'joints.png'}")
    return 0
