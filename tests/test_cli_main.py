"""The ``biped`` command itself: ``--version`` and a ``--help`` that lists every command on one line."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from biped import __version__
from biped.cli.main import build_parser, main


def _commands() -> dict[str, str]:
    """Every command the parser knows, with its one-line help."""
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {a.dest: a.help or "" for a in sub._get_subactions()}


def test_version_prints_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"biped {__version__}\n"
    assert __version__ == "0.1.0"


def test_help_lists_every_command_on_one_line() -> None:
    proc = subprocess.run([sys.executable, "-m", "biped.cli.main", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "usage: biped [-h] [--version] COMMAND ..."
    commands = _commands()
    assert {"play", "walk", "train", "eval", "sweep-report", "ros"} <= set(commands)
    for name, text in commands.items():
        assert text, f"{name} has no help line"
        (line,) = (ln for ln in lines if ln.split()[:1] == [name])  # exactly one line starts with the command
        assert line.rstrip().endswith(text)
    listed = [ln.split()[0] for ln in lines[lines.index("commands:") + 1 :] if ln.strip()]
    assert listed == list(commands)  # nothing else in the list, and no continuation lines
    assert max(len(ln) for ln in lines) <= 120
