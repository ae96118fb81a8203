"""Arguments shared by several commands."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from biped.robot.config import DEFAULT_ROBOT_FILE, RobotConfig, load_robot


def add_robot_arg(parser: argparse.ArgumentParser, default_help: str | None = None) -> None:
    """``--robot FILE``; with ``default_help`` its default is None (the caller decides), described by that text."""
    parser.add_argument(
        "--robot",
        type=Path,
        default=DEFAULT_ROBOT_FILE if default_help is None else None,
        metavar="FILE",
        help=f"robot description YAML (default: {default_help or 'configs/robot.yaml'})",
    )


def robot_from(args: argparse.Namespace) -> RobotConfig:
    return load_robot(args.robot)


def bounded_float(name: str, lo: float | None = None, hi: float | None = None, lo_open: bool = True) -> type[float]:
    """An argparse ``type=`` that accepts a finite float in a range and names the flag in its error."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number (got {text!r})") from None
        rng = f"{'(' if lo_open else '['}{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
        if (
            not math.isfinite(value)
            or (lo is not None and (value <= lo if lo_open else value < lo))
            or (hi is not None and value > hi)
        ):
            raise argparse.ArgumentTypeError(f"{name} must be in {rng} (got {text})")
        return value

    parse.__name__ = name
    return parse  # type: ignore[return-value]


def int_in_range(name: str, lo: int, hi: int | None = None) -> type[int]:
    """An argparse ``type=`` that accepts an integer in ``[lo, hi]`` (``hi`` None: no upper bound) and names the
    flag and the range in its error."""
    within = f" in [{lo}, {hi}]" if hi is not None else ""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer{within} (got {text!r})") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{name} must be {within.strip() or f'>= {lo}'} (got {text})")
        return value

    parse.__name__ = name
    return parse  # type: ignore[return-value]


def positive_int(name: str) -> type[int]:
    """An argparse ``type=`` that accepts an integer >= 1 and names the flag in its error."""
    return int_in_range(name, 1)


def add_engine_arg(p: argparse.ArgumentParser) -> None:
    """``--engine``: the physics engine (:mod:`biped.sim.engines`)."""
    p.add_argument(
        "--engine",
        choices=("mujoco", "pybullet"),
        default="mujoco",
        help="physics engine (default mujoco; pybullet: the sim-to-sim check, docs/sim2sim.md)",
    )
