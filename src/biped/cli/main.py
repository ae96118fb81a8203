"""The ``biped`` command: a thin layer that parses arguments, calls the library and prints.

Each command group lives in its own module under ``biped.cli`` with a ``register(subparsers)`` function; errors
caused by the user (:class:`biped.errors.BipedError`) print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Callable, Sequence
from typing import NoReturn

from biped import __version__
from biped.errors import BipedError

#: Command-group modules, in help order.
COMMAND_MODULES: tuple[str, ...] = (
    "model",
    "walk",
    "play",
    "train",
    "evaluate",
    "compare",
    "robustness",
    "sweep",
    "export",
    "ros",
)

Handler = Callable[[argparse.Namespace], int | None]


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in a single line (exit code 2) instead of usage + message."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


class CommandListFormatter(argparse.RawDescriptionHelpFormatter):
    """The top-level help: every command on one line with its help text (no wrapping, no ``{a,b,...}`` list)."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32, width=200)

    def _format_action(self, action: argparse.Action) -> str:
        if isinstance(action, argparse._SubParsersAction):  # the commands themselves, without a COMMAND heading
            return "".join(self._format_action(a) for a in action._get_subactions())
        return super()._format_action(action)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="biped",
        description="A 6-DoF planar biped: robot model, spline + PID walking, learned walking policies, a live\n"
        "viewer, evaluation, robustness, deployment and ROS. `biped COMMAND -h` tells more of a command.",
        formatter_class=CommandListFormatter,
    )
    parser.add_argument("--version", action="version", version=f"biped {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=OneLineParser, title="commands", metavar="COMMAND"
    )
    for module in COMMAND_MODULES:
        importlib.import_module(f"biped.cli.{module}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> NoReturn:
    started = time.time()
    parser = build_parser()
    args = parser.parse_args(argv)
    args.started = started  # when the command began (a run's wall time counts from here)
    args.argv = ["biped", *(sys.argv[1:] if argv is None else argv)]  # the command as typed (a model's provenance)
    handler: Handler = args.handler
    try:
        code = handler(args) or 0
    except BipedError as err:
        print(f"biped: error: {err}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print("biped: interrupted", file=sys.stderr)
        code = 130
    sys.exit(code)


if __name__ == "__main__":
    main()
