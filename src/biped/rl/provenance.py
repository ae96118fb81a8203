"""Where a trained policy comes from: the command, the project version and commit, and the whole training config
(robot and gait included), stored in every model zip a run writes and printed by ``biped eval``."""

from __future__ import annotations

import shlex
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import biped

#: The model attribute (a key of the zip's ``data``) that holds the provenance.
PROVENANCE_ATTR = "biped_provenance"


def git_commit(where: Path | None = None) -> str | None:
    """The commit of the git work tree the package is imported from, ``-dirty`` appended when tracked files differ
    from it; ``None`` for an installed package (no work tree) or without git."""
    root = Path(biped.__file__).resolve().parent if where is None else where
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head


def command_line(argv: list[str] | None = None) -> str:
    """The command as a user would type it: the program's name (not its path) and its arguments."""
    args = sys.argv if argv is None else argv
    return shlex.join([Path(args[0]).name, *args[1:]]) if args else ""


def provenance(config: dict[str, Any], versions: dict[str, str], argv: list[str] | None = None) -> dict[str, Any]:
    """The provenance of a run started now by ``argv`` (default ``sys.argv``) with the training ``config`` (as
    JSON) on libraries ``versions``."""
    return {
        "command": command_line(argv),
        "biped": biped.__version__,
        "commit": git_commit(),
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
        "versions": versions,
        "config": config,
    }


def describe(prov: dict[str, Any] | None) -> list[str]:
    """Lines for a person: how the policy was made (or that its zip does not say)."""
    if not prov:
        return ["provenance: not recorded (a model saved before models recorded how they were made)"]
    cfg = prov.get("config") or {}
    env = cfg.get("env") or {}
    robot, gait = env.get("robot") or {}, env.get("gait") or {}
    dims = robot.get("dimensions") or {}
    lines = [
        f"trained by: {prov.get('command', '?')}",
        f"biped {prov.get('biped', '?')}, commit {prov.get('commit') or 'unknown (not a git work tree)'}, "
        f"started {prov.get('started', '?')}",
        f"algorithm: {cfg.get('algo', '?')} ({cfg.get('backend', '?')}), a budget of {cfg.get('timesteps', '?')} "
        f"env steps, {cfg.get('n_envs', '?')} envs, seed {cfg.get('seed', '?')}",
        *(f"resumed by: {c}" for c in prov.get("resumed", [])),
    ]
    if robot:
        lines.append(
            f"robot: {robot.get('name', '?')}, thigh {dims.get('thigh_length', '?')} m, "
            f"shank {dims.get('shank_length', '?')} m"
        )
    if gait:
        lines.append(
            f"gait: stride {gait.get('stride_length', '?')} m, period {gait.get('period', '?')} s, "
            f"hips at {gait.get('hip_height_ratio', '?')} of the straight leg"
        )
    return lines
