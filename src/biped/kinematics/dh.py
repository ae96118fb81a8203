"""Standard Denavit-Hartenberg model of each leg, waist frame to sole (paper eq. 1).

The paper's Table I cannot be used as printed (link lengths stand in the alpha column and the rows do not chain
into a leg); ``docs/kinematics.md`` derives this table and maps it onto the paper's. Per leg:

====  ==========  ===========  ===========  =====
row   theta        d            a            alpha
====  ==========  ===========  ===========  =====
0     0 (fixed)   +-w/2        0            0
1     q_hip       0            L_thigh      0
2     q_knee      0            L_shank      0
3     q_ankle     0            h_ankle      0
====  ==========  ===========  ===========  =====

DH frame 0 sits at the waist origin with z0 along the pitch axis (+y of the waist) and x0 pointing down, so a zero
joint angle means the leg hangs straight. ``BASE_ROTATION`` takes DH frame 0 to the waist frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.robot.config import RobotConfig
from biped.robot.names import SIDE_SIGN, Side

#: Columns are DH frame 0's axes in the waist frame: x0 = -z, y0 = -x, z0 = +y.
BASE_ROTATION: NDArray[np.float64] = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class DHRow:
    """One row of a standard DH table. Lengths in m, angles in rad; ``joint`` is None for a fixed row."""

    joint: str | None
    theta_offset: float
    d: float
    a: float
    alpha: float


def dh_transform(theta: float, d: float, a: float, alpha: float) -> NDArray[np.float64]:
    """Homogeneous transform from frame i-1 to frame i, the paper's eq. (1)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def leg_dh_table(robot: RobotConfig, side: Side) -> tuple[DHRow, ...]:
    """The DH table of one leg (see the module docstring)."""
    dims = robot.dimensions
    return (
        DHRow(None, 0.0, SIDE_SIGN[side] * dims.waist_width / 2.0, 0.0, 0.0),
        DHRow(f"{side}_hip", 0.0, 0.0, dims.thigh_length, 0.0),
        DHRow(f"{side}_knee", 0.0, 0.0, dims.shank_length, 0.0),
        DHRow(f"{side}_ankle", 0.0, 0.0, dims.ankle_height, 0.0),
    )


def base_transform() -> NDArray[np.float64]:
    """Waist frame <- DH frame 0 (a pure rotation)."""
    T = np.eye(4)
    T[:3, :3] = BASE_ROTATION
    return T


def leg_frames(robot: RobotConfig, side: Side, q: ArrayLike) -> list[NDArray[np.float64]]:
    """Waist-frame transforms of every DH frame (0..3) for joint angles ``q = (hip, knee, ankle)``."""
    qa = np.asarray(q, dtype=float).reshape(3)
    T = base_transform()
    frames = []
    angles = iter(qa)
    for row in leg_dh_table(robot, side):
        theta = row.theta_offset + (next(angles) if row.joint is not None else 0.0)
        T = T @ dh_transform(theta, row.d, row.a, row.alpha)
        frames.append(T)
    return frames


def sole_transform(robot: RobotConfig, side: Side, q: ArrayLike) -> NDArray[np.float64]:
    """Waist frame <- sole frame (DH frame 3): the sole point below the ankle is its origin."""
    return leg_frames(robot, side, q)[-1]


def sole_position(robot: RobotConfig, side: Side, q: ArrayLike) -> NDArray[np.float64]:
    """Sole point in the waist frame, m."""
    return sole_transform(robot, side, q)[:3, 3].copy()
