"""The zero-moment point of a whole-body motion, from MuJoCo inverse dynamics (``mj_inverse``).

For a prescribed motion of the planar model (waist slides and pitch plus the six joints) inverse dynamics with
contacts disabled gives the generalised force the *root* needs: the net ground reaction ``(Fx, Fz)`` and its moment
``My`` about the waist origin. The ZMP is the floor point about which that reaction has no moment:
``p = x_w - (My + z_w·Fx) / Fz``. Unlike the LIPM estimate, it includes the swing leg's inertia and the CoM's
vertical motion; the gait generator uses the difference to correct its CoM plan (Kajita's two-stage scheme).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.robot.config import RobotConfig
from biped.robot.mjcf import build_model, joint_dof_indices, joint_qpos_indices

# Planar mount: qpos/qvel 0, 1, 2 are root_x, root_z (displacement from the straight-leg rest height), root_pitch.
_ROOT_X, _ROOT_Z, _ROOT_PITCH = 0, 1, 2


def inverse_model(robot: RobotConfig) -> mujoco.MjModel:
    """The planar model with contacts disabled, for inverse dynamics of prescribed motions."""
    model = build_model(robot, "planar")
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return model


def root_wrench(
    robot: RobotConfig,
    waist: ArrayLike,
    waist_d: ArrayLike,
    waist_dd: ArrayLike,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    model: mujoco.MjModel | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inverse dynamics along a motion: the root's ``(Fx, Fz, My)`` ``[n, 3]`` and the joint torques ``[n, 6]``.

    ``waist*`` are ``[n, 3]`` arrays of (x, z, pitch) and their first and second time derivatives; ``q*`` are the
    joint angles ``[n, 6]`` and derivatives.
    """
    m = inverse_model(robot) if model is None else model
    d = mujoco.MjData(m)
    qadr, dofadr = joint_qpos_indices(m), joint_dof_indices(m)
    arrays = [np.atleast_2d(np.asarray(a, dtype=float)) for a in (waist, waist_d, waist_dd, q, qd, qdd)]
    w, wd, wdd, qa, qda, qdda = arrays
    n = w.shape[0]
    root = np.empty((n, 3))
    joints = np.empty((n, qa.shape[1]))
    for i in range(n):
        d.qpos[[_ROOT_X, _ROOT_Z, _ROOT_PITCH]] = w[i, 0], w[i, 1] - robot.leg_length, w[i, 2]
        d.qpos[qadr] = qa[i]
        d.qvel[[_ROOT_X, _ROOT_Z, _ROOT_PITCH]] = wd[i]
        d.qvel[dofadr] = qda[i]
        d.qacc[[_ROOT_X, _ROOT_Z, _ROOT_PITCH]] = wdd[i]
        d.qacc[dofadr] = qdda[i]
        mujoco.mj_inverse(m, d)
        root[i] = d.qfrc_inverse[[_ROOT_X, _ROOT_Z, _ROOT_PITCH]]
        joints[i] = d.qfrc_inverse[dofadr]
    return root, joints


def zmp_from_root_wrench(root: ArrayLike, waist_x: ArrayLike, waist_z: ArrayLike) -> NDArray[np.float64]:
    """Floor point (x) where the ground reaction ``(Fx, Fz, My about the waist origin)`` has no moment."""
    r = np.asarray(root, dtype=float)
    fx, fz, my = r[..., 0], r[..., 1], r[..., 2]
    out: NDArray[np.float64] = np.asarray(waist_x) - (my + np.asarray(waist_z) * fx) / fz
    return out
