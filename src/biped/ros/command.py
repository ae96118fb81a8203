"""Joint trajectory commands without ROS: the fields of ``trajectory_msgs/JointTrajectory`` and their validation.

Validation follows ros_controllers' ``joint_trajectory_controller`` (``joint_trajectory_msg_utils.h``,
``init_joint_trajectory.h``), with partial-joint goals not allowed (its default) and the finiteness check of the
ROS 2 controller added:

- every joint of the robot named exactly once, no unknown names (the order is free: points are reordered);
- in every point, ``positions`` has one value per joint, ``velocities``/``accelerations``/``effort`` one per joint
  or none; velocities given for all points or for none;
- ``time_from_start`` >= 0 and strictly increasing;
- every number finite (no NaN, no inf).

An empty trajectory (no points) is valid and means "stop and hold", as in the controller. The adapter turns a
ROS message into :class:`JointTrajectoryCommand` field by field; nothing here imports ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from biped.errors import BipedError
from biped.robot.names import JOINT_NAMES


class CommandError(BipedError, ValueError):
    """A trajectory command the controller rejects."""


@dataclass(frozen=True)
class TrajectoryPoint:
    """``trajectory_msgs/JointTrajectoryPoint``; ``time_from_start`` in seconds."""

    positions: Sequence[float]
    time_from_start: float
    velocities: Sequence[float] = ()
    accelerations: Sequence[float] = ()
    effort: Sequence[float] = ()


@dataclass(frozen=True)
class JointTrajectoryCommand:
    """``trajectory_msgs/JointTrajectory``; ``stamp`` is ``header.stamp`` in seconds, 0 meaning "start now"."""

    joint_names: Sequence[str]
    points: Sequence[TrajectoryPoint]
    stamp: float = 0.0


@dataclass(frozen=True)
class ValidTrajectory:
    """A validated command in :data:`JOINT_NAMES` order. Empty (``len == 0``) means stop and hold."""

    times: NDArray[np.float64]  # (K,) s, time_from_start, strictly increasing
    positions: NDArray[np.float64]  # (K, n) rad
    velocities: NDArray[np.float64] | None = None  # (K, n) rad/s, or None when the command gave none
    stamp: float = 0.0  # s; 0 = start when received
    joint_names: tuple[str, ...] = field(default=JOINT_NAMES)

    def __len__(self) -> int:
        return int(self.times.shape[0])


def _finite(values: Sequence[float], what: str) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=float)
    if not np.isfinite(arr).all():
        raise CommandError(f"{what} contains NaN or inf")
    return arr


def validate_command(cmd: JointTrajectoryCommand, joint_names: Sequence[str] = JOINT_NAMES) -> ValidTrajectory:
    """Check a command against the controller's joints; raise :class:`CommandError` naming the first problem."""
    expected = tuple(joint_names)
    names = list(cmd.joint_names)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise CommandError(f"joint_names has duplicates: {', '.join(dup)}")
    unknown = [n for n in names if n not in expected]
    if unknown:
        raise CommandError(f"unknown joint(s) {', '.join(unknown)}; expected {', '.join(expected)}")
    missing = [n for n in expected if n not in names]
    if missing:
        raise CommandError(f"missing joint(s) {', '.join(missing)}: every joint must be commanded")
    if not np.isfinite(cmd.stamp) or cmd.stamp < 0:
        raise CommandError(f"header.stamp must be a finite time >= 0 (got {cmd.stamp})")
    n = len(expected)
    order = [names.index(j) for j in expected]  # message column of each controller joint
    if not cmd.points:
        return ValidTrajectory(np.zeros(0), np.zeros((0, n)), None, cmd.stamp, expected)

    times = _finite([p.time_from_start for p in cmd.points], "time_from_start")
    if times[0] < 0:
        raise CommandError(f"points[0].time_from_start must be >= 0 (got {times[0]})")
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise CommandError(
            f"time_from_start must be strictly increasing: points[{k}] at {times[k]} s follows {times[k - 1]} s"
        )
    has_vel = [len(p.velocities) > 0 for p in cmd.points]
    if any(has_vel) and not all(has_vel):
        raise CommandError("velocities must be given for every point or for none")
    positions, velocities = [], []
    for k, p in enumerate(cmd.points):
        for name in ("positions", "velocities", "accelerations", "effort"):
            values = getattr(p, name)
            required = name == "positions"
            if (required or len(values) > 0) and len(values) != n:
                need = f"{n}" if required else f"0 or {n}"
                raise CommandError(f"points[{k}].{name} has {len(values)} values; expected {need} (one per joint)")
            _finite(values, f"points[{k}].{name}")
        positions.append(np.asarray(p.positions, dtype=float)[order])
        if has_vel[0]:
            velocities.append(np.asarray(p.velocities, dtype=float)[order])
    return ValidTrajectory(
        times, np.stack(positions), np.stack(velocities) if velocities else None, float(cmd.stamp), expected
    )
