"""The reference the PID tracks between trajectory commands: hold a pose, or follow interpolated waypoints.

Interpolation as in ``joint_trajectory_controller``: waypoints with velocities give cubic Hermite segments (position
and velocity continuous, ``scipy.interpolate.CubicHermiteSpline``); positions alone give linear segments. A new
command is bridged from the current reference state at the time it arrives, points already in the past are
dropped, and after the last point the reference holds it with zero velocity.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline, make_interp_spline

from biped.ros.command import CommandError, ValidTrajectory

Sample = tuple[NDArray[np.float64], NDArray[np.float64]]
#: A command may start at most this far in the future; more is a wall-clock stamp sent to a simulation-time node.
MAX_LEAD_S = 3600.0


class Reference(Protocol):
    """Joint reference ``(q_ref, qd_ref)`` at simulation time ``t``."""

    def sample(self, t: float) -> Sample: ...


class Hold:
    """Hold one pose with zero velocity."""

    def __init__(self, q: ArrayLike) -> None:
        self.q = np.asarray(q, dtype=float).copy()

    def sample(self, t: float) -> Sample:
        return self.q.copy(), np.zeros_like(self.q)


class WaypointReference:
    """Interpolates a validated command from the state ``(q_now, qd_now)`` at time ``now``."""

    def __init__(self, traj: ValidTrajectory, now: float, q_now: ArrayLike, qd_now: ArrayLike) -> None:
        if len(traj) == 0:
            raise ValueError("an empty trajectory means hold; use Hold")
        start = traj.stamp if traj.stamp > 0 else now
        if start - now > MAX_LEAD_S:
            raise CommandError(
                f"header.stamp {traj.stamp:.3f} s is {start - now:.0f} s ahead of simulation time {now:.3f} s: "
                "stamp 0 to start now, or stamp in simulation time (use_sim_time, /clock)"
            )
        t_abs = start + traj.times
        keep = t_abs > now
        if not keep.any():
            raise CommandError(
                f"all {len(traj)} trajectory point(s) lie in the past: the last was due at {t_abs[-1]:.3f} s, "
                f"now is {now:.3f} s"
            )
        self.dropped = int((~keep).sum())  # points already due when the command arrived
        t = np.concatenate([[now], t_abs[keep]])
        q = np.vstack([np.asarray(q_now, dtype=float), traj.positions[keep]])
        if traj.velocities is not None:
            qd = np.vstack([np.asarray(qd_now, dtype=float), traj.velocities[keep]])
            self._pos = CubicHermiteSpline(t, q, qd, axis=0)
        else:
            self._pos = make_interp_spline(t, q, k=1, axis=0)
        self._vel = self._pos.derivative()
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self.q_end = q[-1].copy()

    def sample(self, t: float) -> Sample:
        if t > self.t_end:
            return self.q_end.copy(), np.zeros_like(self.q_end)
        tc = max(t, self.t_start)
        return np.asarray(self._pos(tc), dtype=float), np.asarray(self._vel(tc), dtype=float)
