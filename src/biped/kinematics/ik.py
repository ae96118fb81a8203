"""Closed-form inverse kinematics of the planar 3-joint leg.

Coordinates are in the *hip frame*: origin on the hip axis, axes parallel to the waist's (x forward, z up). A foot
target is the sole point ``(x, z)`` and the foot pitch ``phi = q_hip + q_knee + q_ankle`` (rad, + = toes down,
0 = sole parallel to the waist). The knee branch ``"forward"`` (q_knee >= 0, knee ahead of the leg, human-like) is the
default; ``"backward"`` gives the mirrored, bird-like solution.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.errors import UnreachableError
from biped.robot.config import RobotConfig
from biped.robot.names import JOINT_KINDS

KneeBranch = Literal["forward", "backward"]
LIMIT_TOL = 1e-9  # rad, slack on joint limits for round-off


def planar_fk(robot: RobotConfig, q: ArrayLike) -> NDArray[np.float64]:
    """Closed-form sole pose ``(x, z, phi)`` in the hip frame for ``q[..., 3]`` (hip, knee, ankle)."""
    d = robot.dimensions
    qa = np.asarray(q, dtype=float)
    q1, q12 = qa[..., 0], qa[..., 0] + qa[..., 1]
    phi = q12 + qa[..., 2]
    x = -(d.thigh_length * np.sin(q1) + d.shank_length * np.sin(q12) + d.ankle_height * np.sin(phi))
    z = -(d.thigh_length * np.cos(q1) + d.shank_length * np.cos(q12) + d.ankle_height * np.cos(phi))
    return np.stack([x, z, phi], axis=-1)


def leg_ik(
    robot: RobotConfig,
    x: ArrayLike,
    z: ArrayLike,
    phi: ArrayLike = 0.0,
    knee: KneeBranch = "forward",
    check_limits: bool = True,
    unreachable: Literal["raise", "nan"] = "raise",
) -> NDArray[np.float64]:
    """Joint angles ``[..., (hip, knee, ankle)]`` that put the sole at ``(x, z)`` with pitch ``phi``.

    Works on scalars or arrays (broadcast together). Raises :class:`UnreachableError` naming the first target that
    is out of reach or needs a joint outside its limits; with ``unreachable="nan"`` out-of-reach targets give NaN
    angles instead (for grids and searches).
    """
    if knee not in ("forward", "backward"):
        raise ValueError(f"knee must be 'forward' or 'backward' (got {knee!r})")
    d = robot.dimensions
    L1, L2, h = d.thigh_length, d.shank_length, d.ankle_height
    xs, zs, ph = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, z, phi)))
    # Ankle axis position, then the two-link problem in (u, v) = (backward, downward).
    u = -(xs + h * np.sin(ph))
    v = -(zs + h * np.cos(ph))
    r2 = u * u + v * v
    c2 = (r2 - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    bad = ~np.isfinite(c2) | (np.abs(c2) > 1.0 + 1e-12)
    if np.any(bad) and unreachable == "raise":
        i = int(np.flatnonzero(bad.ravel())[0])
        r = float(np.sqrt(r2.ravel()[i]))
        raise UnreachableError(
            f"foot target (x={xs.ravel()[i]:.4f}, z={zs.ravel()[i]:.4f}, pitch={ph.ravel()[i]:.4f}) is out of reach: "
            f"hip-to-ankle distance {r:.4f} m, allowed [{abs(L1 - L2):.4f}, {L1 + L2:.4f}] m"
        )
    sign = 1.0 if knee == "forward" else -1.0
    q2 = sign * np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(u, v) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    q3 = ph - q1 - q2
    q = np.stack([q1, q2, q3], axis=-1)
    q[bad] = np.nan
    if check_limits:
        check_joint_limits(robot, q, targets=np.stack([xs, zs, ph], axis=-1))
    return q


def check_joint_limits(robot: RobotConfig, q: ArrayLike, targets: ArrayLike | None = None) -> None:
    """Raise :class:`UnreachableError` for the first leg configuration ``q[..., 3]`` outside the joint limits."""
    qa = np.asarray(q, dtype=float).reshape(-1, 3)
    tg = None if targets is None else np.asarray(targets, dtype=float).reshape(-1, 3)
    for j, kind in enumerate(JOINT_KINDS):
        spec = robot.joints.of(kind)
        out = (qa[:, j] < spec.lower - LIMIT_TOL) | (qa[:, j] > spec.upper + LIMIT_TOL)
        if np.any(out):
            i = int(np.flatnonzero(out)[0])
            where = ""
            if tg is not None:
                where = f"foot target (x={tg[i, 0]:.4f}, z={tg[i, 1]:.4f}, pitch={tg[i, 2]:.4f}) needs "
            raise UnreachableError(
                f"{where}{kind} = {qa[i, j]:.4f} rad, outside its limits [{spec.lower}, {spec.upper}] rad"
            )
