"""The spline gait as a stream of trajectory commands (no ROS): windows of waypoints stamped in simulation time.

A commander that knows the simulation time ``now`` sends, every ``period`` s, the gait's waypoints (positions and
velocities, so the controller's Hermite interpolation reproduces the spline) from ``now + lead`` to
``now + lead + horizon``. Windows overlap, so a late or lost message never leaves the controller without points;
each new window replaces the rest of the previous one, which it matches point for point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.robot.names import JOINT_NAMES
from biped.ros.command import JointTrajectoryCommand, TrajectoryPoint

#: ``reference(t, nu)``: the ``nu``-th derivative of the joint references at gait times ``t``, shape ``(..., 6)``.
GaitFunction = Callable[[ArrayLike, int], NDArray[np.float64]]


@dataclass(frozen=True)
class StreamConfig:
    """Timing of the stream, s."""

    horizon: float = 1.0  # length of each window
    point_interval: float = 0.02  # waypoint spacing (50 Hz)
    period: float = 0.25  # a new window every ...
    lead: float = 0.1  # first waypoint this far after the commander's "now" (covers transport latency)
    transition: float = 1.5  # from the first message to gait time 0: the robot moves to the gait's first pose

    def __post_init__(self) -> None:
        for name in ("horizon", "point_interval", "period", "lead", "transition"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0 s (got {value})")
        if self.period + self.lead >= self.horizon:
            raise ValueError(f"horizon ({self.horizon} s) must exceed period + lead ({self.period + self.lead} s)")


def gait_window(
    reference: GaitFunction, gait_t0: float, now: float, cfg: StreamConfig, t_end: float | None = None
) -> JointTrajectoryCommand:
    """Waypoints of the gait from ``now + lead`` over ``horizon`` (simulation time; gait time 0 at ``gait_t0``),
    clipped to gait time ``t_end`` and never before gait time 0; stamped at the first waypoint."""
    start = max(now + cfg.lead, gait_t0)
    stop = start + cfg.horizon
    if t_end is not None:
        stop = min(stop, gait_t0 + t_end)
    n = max(1, int(np.floor((stop - start) / cfg.point_interval + 1e-9)) + 1)
    t = start + cfg.point_interval * np.arange(n)
    q, qd = reference(t - gait_t0, 0), reference(t - gait_t0, 1)
    points = [TrajectoryPoint(list(q[k]), float(t[k] - start), list(qd[k])) for k in range(n)]
    return JointTrajectoryCommand(JOINT_NAMES, points, stamp=float(start))
