"""DH forward kinematics, inverse kinematics and workspace."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from biped.errors import UnreachableError
from biped.kinematics.dh import dh_transform, leg_dh_table, sole_position
from biped.kinematics.ik import leg_ik, planar_fk
from biped.kinematics.workspace import check_foot_path, compute_workspace
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.mjcf import build_model, joint_qpos_indices


def test_dh_transform_matches_eq1_by_hand() -> None:
    T = dh_transform(np.pi / 2, 0.1, 0.3, np.pi / 2)
    # theta = 90°: x_i points along y_{i-1}; alpha = 90°: z_i along -x_{i-1}... worked out from eq. (1).
    expected = np.array([[0, 0, 1, 0], [1, 0, 0, 0.3], [0, 1, 0, 0.1], [0, 0, 0, 1]], dtype=float)
    np.testing.assert_allclose(T, expected, atol=1e-12)


def test_straight_leg_hangs_below_hip(robot: RobotConfig) -> None:
    for side in names.SIDES:
        p = sole_position(robot, side, [0, 0, 0])
        np.testing.assert_allclose(p, [0, names.SIDE_SIGN[side] * 0.05, -0.64], atol=1e-12)


def test_bent_pose_by_hand(robot: RobotConfig) -> None:
    # hip -90° (thigh forward, horizontal), knee +90° (shank straight down), ankle 0 -> foot pitch 0
    p = sole_position(robot, "left", [-np.pi / 2, np.pi / 2, 0.0])
    np.testing.assert_allclose(p, [0.3, 0.05, -0.3 - 0.04], atol=1e-12)


def test_dh_table_uses_paper_lengths(robot: RobotConfig) -> None:
    rows = leg_dh_table(robot, "right")
    assert [r.a for r in rows] == [0.0, 0.3, 0.3, 0.04]
    assert rows[0].d == pytest.approx(-0.05)
    assert [r.joint for r in rows] == [None, "right_hip", "right_knee", "right_ankle"]


@pytest.mark.parametrize("mount", ["planar", "free"])
def test_dh_fk_agrees_with_mujoco(robot: RobotConfig, mount: str) -> None:
    model = build_model(robot, mount)  # type: ignore[arg-type]
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    qadr = joint_qpos_indices(model)
    waist = model.body(names.WAIST).id
    for _ in range(50):
        data.qpos[:] = model.qpos0
        if mount == "planar":
            data.qpos[:3] = rng.uniform([-1, -0.3, -0.5], [1, 0.3, 0.5])
        else:
            data.qpos[:3] = rng.uniform(-1, 1, 3)
            quat = rng.normal(size=4)
            data.qpos[3:7] = quat / np.linalg.norm(quat)
        q = rng.uniform(robot.joint_lower, robot.joint_upper)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        R, p = data.xmat[waist].reshape(3, 3), data.xpos[waist]
        for i, side in enumerate(names.SIDES):
            local = sole_position(robot, side, q[3 * i : 3 * i + 3])
            np.testing.assert_allclose(R @ local + p, data.site(names.sole_site(side)).xpos, atol=1e-6)


def test_ik_then_fk_returns_target(robot: RobotConfig) -> None:
    rng = np.random.default_rng(1)
    q = rng.uniform(robot.joint_lower[:3], robot.joint_upper[:3], size=(500, 3))
    pose = planar_fk(robot, q)
    back = leg_ik(robot, pose[:, 0], pose[:, 1], pose[:, 2], check_limits=False)
    np.testing.assert_allclose(planar_fk(robot, back), pose, atol=1e-9)
    # the forward branch is unique, so the angles come back too (knee > 0 strictly)
    ok = q[:, 1] > 1e-3
    np.testing.assert_allclose(back[ok], q[ok], atol=1e-7)


def test_knee_branches_mirror(robot: RobotConfig) -> None:
    fwd = leg_ik(robot, 0.05, -0.55, 0.0, knee="forward", check_limits=False)
    bwd = leg_ik(robot, 0.05, -0.55, 0.0, knee="backward", check_limits=False)
    assert fwd[1] > 0 > bwd[1]
    np.testing.assert_allclose(planar_fk(robot, fwd), planar_fk(robot, bwd), atol=1e-12)


def test_unreachable_targets_raise(robot: RobotConfig) -> None:
    with pytest.raises(UnreachableError, match=r"out of reach.*allowed \[0.0000, 0.6000\]"):
        leg_ik(robot, 0.0, -0.9)
    with pytest.raises(UnreachableError, match=r"knee = -.*outside its limits \[0.0, 2.3\]"):
        leg_ik(robot, 0.05, -0.55, knee="backward")
    with pytest.raises(UnreachableError, match=r"ankle = .*outside its limits"):
        leg_ik(robot, 0.0, -0.55, phi=1.5)


def test_workspace_and_path_check(robot: RobotConfig) -> None:
    ws = compute_workspace(robot, resolution=0.01)
    assert 0.1 < ws.area < np.pi * 0.6**2
    assert ws.z_range[0] == pytest.approx(-0.64, abs=0.011)
    # every grid point marked reachable solves within limits
    Z, X = np.meshgrid(ws.z, ws.x, indexing="ij")
    check_foot_path(robot, X[ws.reachable], Z[ws.reachable])
    xs = np.linspace(-0.1, 0.1, 20)
    q = check_foot_path(robot, xs, np.full(20, -0.58))
    assert q.shape == (20, 3)
    with pytest.raises(UnreachableError, match=r"sample 9 of 20: .*x=0.2789.*out of reach"):
        check_foot_path(robot, np.linspace(-0.1, 0.7, 20), np.full(20, -0.58))
