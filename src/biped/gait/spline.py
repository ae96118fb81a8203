"""Joint references: cubic splines through IK keyframes (paper eq. 2), periodic for the cycle, clamped for the start
and stop transitions so that they join the cycle with the same angle and velocity.

``scipy.interpolate.CubicSpline`` solves for the coefficients: with ``bc_type="periodic"`` the cycle is C2 across
its wrap-around, and the transitions take the cycle's velocity at the joint as their end condition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from biped.robot.names import N_JOINTS


@dataclass(frozen=True)
class Keyframes:
    """Joint keyframes ``q[k, 6]`` at instants ``t[k]`` (strictly increasing)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]


def periodic_spline(keys: Keyframes) -> CubicSpline:
    """Periodic C2 cubic spline through keyframes whose last row closes the cycle (``q[-1] == q[0]``)."""
    q = np.array(keys.q, dtype=float)
    if not np.allclose(q[0], q[-1], atol=1e-9):
        raise ValueError("periodic keyframes must end where they start")
    q[-1] = q[0]
    return CubicSpline(keys.t, q, axis=0, bc_type="periodic")


def clamped_spline(keys: Keyframes, qd_start: ArrayLike, qd_end: ArrayLike) -> CubicSpline:
    """Cubic spline through keyframes with prescribed joint velocities at both ends."""
    bc = ((1, np.asarray(qd_start, dtype=float)), (1, np.asarray(qd_end, dtype=float)))
    return CubicSpline(keys.t, keys.q, axis=0, bc_type=bc)


@dataclass(frozen=True)
class GaitReference:
    """Reference angle, velocity and acceleration of every joint at any time of a walk.

    ``[0, t_start]``: ``start`` spline; ``[t_start, t_stop]``: the periodic ``cycle`` at phase
    ``phase0 + (t - t_start)``; ``[t_stop, t_end]``: ``stop``; after ``t_end``: the final pose, at rest.
    """

    cycle: CubicSpline
    start: CubicSpline
    stop: CubicSpline
    t_start: float
    t_stop: float
    t_end: float
    phase0: float

    @property
    def period(self) -> float:
        return float(self.cycle.x[-1] - self.cycle.x[0])

    def __call__(self, t: ArrayLike, nu: int = 0) -> NDArray[np.float64]:
        """The ``nu``-th time derivative (0, 1 or 2) of the joint references at times ``t``: ``[..., 6]``."""
        ta = np.asarray(t, dtype=float)
        flat = np.atleast_1d(ta).ravel()
        out = np.empty((flat.size, N_JOINTS))
        first = flat <= self.t_start
        walk = (flat > self.t_start) & (flat < self.t_stop)
        last = (flat >= self.t_stop) & (flat <= self.t_end)
        rest = flat > self.t_end
        out[first] = self.start(flat[first], nu)
        tau = (self.phase0 + flat[walk] - self.t_start) % self.period
        out[walk] = self.cycle(tau, nu)
        out[last] = self.stop(flat[last], nu)
        out[rest] = self.stop(self.t_end) if nu == 0 else 0.0
        return out.reshape((*ta.shape, N_JOINTS))
