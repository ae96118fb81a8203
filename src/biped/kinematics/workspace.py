"""Reachable foot workspace within the joint limits, and path validation (the job MoveIt does in the paper)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.errors import UnreachableError
from biped.kinematics.ik import LIMIT_TOL, KneeBranch, leg_ik, planar_fk
from biped.robot.config import RobotConfig


@dataclass(frozen=True)
class Workspace:
    """Reachable sole positions in the hip frame for a fixed foot pitch, sampled on a grid.

    ``reachable[i, j]`` is True when the sole can reach ``(x[j], z[i])`` with pitch ``phi`` within the joint limits.
    """

    x: NDArray[np.float64]
    z: NDArray[np.float64]
    reachable: NDArray[np.bool_]
    phi: float
    knee: KneeBranch

    @property
    def area(self) -> float:
        """Reachable area, m²."""
        return float(self.reachable.sum() * (self.x[1] - self.x[0]) * (self.z[1] - self.z[0]))

    @property
    def x_range(self) -> tuple[float, float]:
        cols = np.flatnonzero(self.reachable.any(axis=0))
        return float(self.x[cols[0]]), float(self.x[cols[-1]])

    @property
    def z_range(self) -> tuple[float, float]:
        rows = np.flatnonzero(self.reachable.any(axis=1))
        return float(self.z[rows[0]]), float(self.z[rows[-1]])

    def max_step_at_height(self, z: float) -> tuple[float, float]:
        """Furthest reachable sole x behind and ahead of the hip at hip height ``-z`` (nearest grid row)."""
        row = int(np.argmin(np.abs(self.z - z)))
        cols = np.flatnonzero(self.reachable[row])
        if cols.size == 0:
            return (np.nan, np.nan)
        return float(self.x[cols[0]]), float(self.x[cols[-1]])


def _reachable(
    robot: RobotConfig, x: NDArray[np.float64], z: NDArray[np.float64], phi: float, knee: KneeBranch
) -> NDArray[np.bool_]:
    """Element-wise reachability without raising (vectorised IK and limit test)."""
    q = leg_ik_unchecked(robot, x, z, phi, knee)
    ok = np.all(np.isfinite(q), axis=-1)
    lo, hi = robot.joint_lower[:3], robot.joint_upper[:3]  # one leg: hip, knee, ankle
    with np.errstate(invalid="ignore"):
        ok &= np.all((q >= lo - LIMIT_TOL) & (q <= hi + LIMIT_TOL), axis=-1)
    return ok


def leg_ik_unchecked(
    robot: RobotConfig, x: ArrayLike, z: ArrayLike, phi: ArrayLike = 0.0, knee: KneeBranch = "forward"
) -> NDArray[np.float64]:
    """Like :func:`leg_ik` but returns NaN for unreachable targets instead of raising and ignores limits."""
    return leg_ik(robot, x, z, phi, knee, check_limits=False, unreachable="nan")


def compute_workspace(
    robot: RobotConfig, phi: float = 0.0, knee: KneeBranch = "forward", resolution: float = 0.005
) -> Workspace:
    """Sample the sole workspace in the hip frame on a ``resolution``-metre grid."""
    reach = robot.leg_length
    x = np.arange(-reach, reach + resolution, resolution)
    z = np.arange(-reach, reach * 0.5 + resolution, resolution)
    X, Z = np.meshgrid(x, z)
    return Workspace(x=x, z=z, reachable=_reachable(robot, X, Z, phi, knee), phi=phi, knee=knee)


def check_foot_path(
    robot: RobotConfig,
    x: ArrayLike,
    z: ArrayLike,
    phi: ArrayLike = 0.0,
    knee: KneeBranch = "forward",
    label: str = "foot path",
) -> NDArray[np.float64]:
    """Validate a whole sole path (hip frame) and return its joint angles ``[N, 3]``.

    Every sample is solved exactly (not looked up on the grid); the first sample that is out of reach or outside the
    joint limits raises :class:`UnreachableError` with its index and time-free description.
    """
    xs, zs, ph = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, z, phi)))
    ok = _reachable(robot, xs, zs, float(ph.flat[0]) if ph.size == 1 else ph, knee)  # type: ignore[arg-type]
    if not np.all(ok):
        i = int(np.flatnonzero(~ok)[0])
        try:
            leg_ik(robot, xs[i], zs[i], ph[i], knee)
        except UnreachableError as err:
            raise UnreachableError(f"{label}: sample {i} of {xs.size}: {err}") from None
    return leg_ik(robot, xs, zs, ph, knee)


def joint_space_boundary(robot: RobotConfig, phi: float = 0.0, n: int = 200) -> NDArray[np.float64]:
    """Sole positions ``[M, 2]`` traced along the joint-limit boundary of (hip, knee), ankle set for pitch ``phi``.

    Used by the workspace plot to draw the outline that the joint limits alone allow.
    """
    h, k = robot.joints.hip, robot.joints.knee
    edges = [
        np.stack([np.linspace(h.lower, h.upper, n), np.full(n, k.lower)], 1),
        np.stack([np.full(n, h.upper), np.linspace(k.lower, k.upper, n)], 1),
        np.stack([np.linspace(h.upper, h.lower, n), np.full(n, k.upper)], 1),
        np.stack([np.full(n, h.lower), np.linspace(k.upper, k.lower, n)], 1),
    ]
    qk = np.concatenate(edges)
    q = np.column_stack([qk, phi - qk[:, 0] - qk[:, 1]])
    return planar_fk(robot, q)[:, :2]
