"""Optional feed-forward torque: MuJoCo inverse dynamics (``mj_inverse``) of the planned walk. Off by default.

Inverse dynamics of the reference motion with contacts disabled gives the generalised force ``f`` the motion needs,
root included. The robot's root is not actuated, so the ground must supply the root part through the feet that the
plan has on the floor: find sole wrenches ``w`` (x force, z force, pitch moment at each sole point) with
``J_root^T w = f_root``. One foot down: a 3 x 3 solve. Both down: the minimum-norm split, with moments weighted as
forces acting ``MOMENT_ARM`` from the sole point, so that the load is carried by vertical forces, not ankle torques.
The joint torques are then ``f_joints - J_joints^T w``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from biped.gait.zmp import inverse_model
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.mjcf import joint_dof_indices, joint_qpos_indices

if TYPE_CHECKING:
    from biped.gait.generator import Gait

#: Length that converts a sole moment into an equivalent force in the load split, m.
MOMENT_ARM = 0.05
_ROOT = [0, 1, 2]  # planar root dofs: root_x, root_z, root_pitch


def reference_torques(robot: RobotConfig, gait: Gait, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Feed-forward joint torques ``[n, 6]`` (N·m, ``JOINT_NAMES`` order) at world times ``t`` of a planned walk.

    Computed for the planar model; used as-is on the free mounting (its sagittal dynamics are the same).
    """
    from biped.gait.generator import waist_motion

    model = inverse_model(robot)
    data = mujoco.MjData(model)
    qadr, dofadr = joint_qpos_indices(model), joint_dof_indices(model)
    sites = [model.site(names.sole_site(s)).id for s in names.SIDES]
    ta = np.asarray(t, dtype=float)
    waist, waist_d, waist_dd, state = waist_motion(gait.plan, ta)
    q, qd, qdd = (gait.reference(ta, nu) for nu in range(3))
    down = state.foot_z <= 1e-9
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    scale = np.array([1.0, 1.0, MOMENT_ARM])  # the unknown for the moment is My / MOMENT_ARM
    out = np.zeros((ta.size, names.N_JOINTS))
    for i in range(ta.size):
        data.qpos[_ROOT] = waist[i, 0], waist[i, 1] - robot.leg_length, waist[i, 2]
        data.qpos[qadr], data.qvel[dofadr], data.qacc[dofadr] = q[i], qd[i], qdd[i]
        data.qvel[_ROOT], data.qacc[_ROOT] = waist_d[i], waist_dd[i]
        mujoco.mj_inverse(model, data)
        f = data.qfrc_inverse.copy()
        feet = [k for k in range(len(sites)) if down[i, k]] or [int(np.argmin(state.foot_z[i]))]
        J = []
        for k in feet:
            mujoco.mj_jacSite(model, data, jacp, jacr, sites[k])
            J.append(np.stack([jacp[0], jacp[2], jacr[1]]) * scale[:, None])
        Jc = np.concatenate(J)  # (3·feet, nv)
        w, *_ = np.linalg.lstsq(Jc[:, _ROOT].T, f[_ROOT], rcond=None)
        out[i] = f[dofadr] - Jc[:, dofadr].T @ w
    return out
