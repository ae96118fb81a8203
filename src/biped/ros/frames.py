"""The robot's tf tree as plain numbers: one transform per URDF joint, from the same geometry as the URDF.

Used by the bag writer (which publishes every link itself, so a bag shows the robot without a
robot_state_publisher) and by the live node (world -> waist). Quaternions are ROS order ``(x, y, z, w)``.

Also :func:`wrench_in_frame`, to express a world-frame foot wrench (:meth:`biped.sim.simulator.Simulator.foot_wrenches`,
recorded in :attr:`biped.sim.trajectory.Trajectory.foot_wrench`) in the sole frame the bag publishes it in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.geometry import leg_geometry, sole_offset

#: The fixed world frame of the simulation (MuJoCo's world body); z up, x forward.
WORLD_FRAME = "world"


@dataclass(frozen=True)
class FrameTransform:
    """``child`` expressed in ``parent``: translation (m) and rotation quaternion ``(x, y, z, w)``."""

    parent: str
    child: str
    translation: NDArray[np.float64]
    rotation: NDArray[np.float64]

    def matrix(self) -> NDArray[np.float64]:
        """4x4 homogeneous transform parent <- child."""
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(self.rotation)
        T[:3, 3] = self.translation
        return T


def quat_to_matrix(q_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion in ROS order ``(x, y, z, w)``."""
    x, y, z, w = np.asarray(q_xyzw, dtype=float)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


#: Covariance of a quantity a sensor message does not estimate (REP 145: element 0 = -1, the rest 0).
UNKNOWN_COVARIANCE: tuple[float, ...] = (-1.0, *([0.0] * 8))


def wxyz_to_xyzw(q_wxyz: ArrayLike) -> NDArray[np.float64]:
    """MuJoCo quaternion order ``(w, x, y, z)`` to ROS order ``(x, y, z, w)``; works on ``(..., 4)`` arrays."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def _pitch_quat(angle: float) -> NDArray[np.float64]:
    """Rotation by ``angle`` about +y (every joint axis), ``(x, y, z, w)``."""
    return np.array([0.0, np.sin(angle / 2.0), 0.0, np.cos(angle / 2.0)])


def joint_transforms(robot: RobotConfig, q: ArrayLike) -> list[FrameTransform]:
    """Parent -> child link transform of every actuated joint for angles ``q`` in :data:`names.JOINT_NAMES` order,
    exactly as the URDF's ``<joint><origin>`` plus a rotation of ``q`` about the joint axis (+y)."""
    qa = np.asarray(q, dtype=float).reshape(names.N_JOINTS)
    angle = dict(zip(names.JOINT_NAMES, qa, strict=True))
    out = []
    for side in names.SIDES:
        for joint, _link in leg_geometry(robot, side):
            out.append(FrameTransform(joint.parent, joint.child, joint.origin.copy(), _pitch_quat(angle[joint.name])))
    return out


def static_transforms(robot: RobotConfig) -> list[FrameTransform]:
    """The fixed frames: each foot's ``<side>_sole`` frame (the URDF's fixed sole joints)."""
    return [
        FrameTransform(names.foot_name(side), names.sole_site(side), sole_offset(robot), np.array([0.0, 0, 0, 1]))
        for side in names.SIDES
    ]


def waist_transform(waist_pos: ArrayLike, waist_quat_wxyz: ArrayLike) -> FrameTransform:
    """World -> waist from the simulator's waist pose (MuJoCo quaternion order)."""
    return FrameTransform(
        WORLD_FRAME, names.WAIST, np.asarray(waist_pos, dtype=float).copy(), wxyz_to_xyzw(waist_quat_wxyz)
    )


def compose(transforms: list[FrameTransform], root: str, frame: str) -> NDArray[np.float64]:
    """``root <- frame`` by chaining the transforms of a tree (each child appears once)."""
    by_child = {tf.child: tf for tf in transforms}
    T = np.eye(4)
    while frame != root:
        if frame not in by_child:
            raise KeyError(f"frame {frame!r} is not connected to {root!r}")
        tf = by_child[frame]
        T = tf.matrix() @ T
        frame = tf.parent
    return T


def wrench_in_frame(wrench: ArrayLike, rotation: ArrayLike) -> NDArray[np.float64]:
    """A world-frame wrench ``(fx, fy, fz, tx, ty, tz)`` expressed in a frame whose world orientation is
    ``rotation`` (3x3, world <- frame), about the same point."""
    w = np.asarray(wrench, dtype=float).reshape(6)
    R = np.asarray(rotation, dtype=float).reshape(3, 3)
    return np.concatenate([R.T @ w[:3], R.T @ w[3:]])
