"""Gait metrics on a hand-made trajectory whose values are worked out by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped.eval.metrics import gait_metrics, touchdowns, waist_pitch
from biped.robot.config import RobotConfig
from biped.robot.names import JOINT_NAMES
from biped.sim.trajectory import Trajectory

N = 11  # t = 0, 0.1, ..., 1.0
LEFT = [1, 1, 0, 0, 1, 1, 0, 0, 1, 0, 1]  # touchdowns at t = 0.4, 0.8; the flicker at 1.0 is too short
RIGHT = [1, 0, 0, 1, 1, 0, 0, 1, 1, 1, 1]  # touchdowns at t = 0.3, 0.7
MIN_AIR = 0.25


def _trajectory() -> Trajectory:
    t = np.linspace(0.0, 1.0, N)
    q_ref = np.zeros((N, 6))
    q = np.zeros((N, 6))
    q[:, 0] = -0.1  # constant error 0.1 on left_hip
    q[:, 1] = 0.2 * (-1.0) ** np.arange(N)  # +-0.2 on left_knee
    q[t > 0.55, 2] = -1.0  # left_ankle error only after the fall time
    qd = np.zeros((N, 6))
    torque = np.zeros((N, 6))
    qd[:, 0], torque[:, 0] = 0.5, 2.0  # 1 W
    qd[:, 1], torque[:, 1] = 1.0, -1.0  # |-1 W|
    pitch = 0.1 * (-1.0) ** np.arange(N)
    quat = np.stack([np.cos(pitch / 2), np.zeros(N), np.sin(pitch / 2), np.zeros(N)], axis=1)
    com = np.stack([t, np.zeros(N), np.where(np.arange(N) % 2 == 0, 0.4, 0.5)], axis=1)
    sole = np.zeros((N, 2, 3))
    sole[:, 0, 0] = [0, 0, 0.1, 0.15, 0.2, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5]
    sole[:, 1, 0] = [0, 0.05, 0.08, 0.1, 0.1, 0.2, 0.4, 0.5, 0.5, 0.5, 0.5]
    sole[:, 0, 2] = [0, 0, 0.02, 0.04, 0, 0, 0.05, 0.03, 0, 0.01, 0]  # swing peaks 0.04, 0.05 (the flicker: none)
    sole[:, 1, 2] = [0, 0.03, 0.01, 0, 0, 0.02, 0.06, 0, 0, 0, 0]  # 0.03, 0.06
    contact = np.stack([LEFT, RIGHT], axis=1).astype(bool)
    return Trajectory(
        t=t,
        q=q,
        qd=qd,
        q_ref=q_ref,
        qd_ref=np.zeros((N, 6)),
        torque=torque,
        waist_pos=np.zeros((N, 3)),
        waist_quat=quat,
        com=com,
        com_vel=np.zeros((N, 3)),
        foot_force=contact * 20.0,
        contact=contact,
        sole_pos=sole,
    )


def test_touchdowns_need_a_real_flight() -> None:
    left, right = touchdowns(_trajectory(), min_air_s=MIN_AIR)
    assert left.tolist() == [4, 8]
    assert right.tolist() == [3, 7]


def test_metrics_match_hand_computation(robot: RobotConfig) -> None:
    planned = np.array([[0.45, 0, 0.25], [0.75, 1, 0.6]])
    m = gait_metrics(_trajectory(), robot, fall_time=0.55, planned_footholds=planned, min_air_s=MIN_AIR)
    assert m["rmse_rad"]["left_hip"] == pytest.approx(0.1)
    assert m["rmse_rad"]["left_knee"] == pytest.approx(0.2)
    assert m["rmse_rad"]["left_ankle"] == 0.0  # its error starts after the fall
    assert m["max_abs_error_rad"]["left_knee"] == pytest.approx(0.2)
    assert set(m["rmse_rad"]) == set(JOINT_NAMES)
    assert m["fell"] is True and m["fall_time_s"] == 0.55
    assert m["distance_m"] == pytest.approx(1.0)
    assert m["mean_speed_mps"] == pytest.approx(1.0)
    assert m["stride_length_m"]["mean"] == pytest.approx(0.35)  # left 0.5 - 0.2, right 0.5 - 0.1
    assert m["stride_length_m"]["std"] == pytest.approx(0.05)
    assert m["foot_placement_error_m"] == pytest.approx((0.05 + 0.1) / 2)
    assert m["com_height_m"]["mean"] == pytest.approx(4.9 / 11)
    assert m["com_height_m"]["std"] == pytest.approx(0.1 * np.sqrt(30) / 11)
    assert m["waist_pitch_rad_std"] == pytest.approx(0.1 * np.sqrt(120 / 121))
    assert m["energy_j"] == pytest.approx(2.0)  # 2 W for 1 s
    assert m["cost_of_transport"] == pytest.approx(2.0 / (robot.total_mass * 9.81 * 1.0))
    assert m["cadence_steps_per_min"] == pytest.approx(240.0)  # 4 touchdowns in 1 s
    assert m["foot_clearance_m"] == pytest.approx((0.04 + 0.05 + 0.03 + 0.06) / 4)
    ranges = m["joint_range_rad"]
    assert ranges["left_knee"] == pytest.approx(0.4) and ranges["left_hip"] == 0.0
    assert ranges["left_ankle"] == 0.0  # its step to -1 comes after the fall
    json.dumps(m)  # JSON-ready


def test_undefined_metrics_are_null(robot: RobotConfig) -> None:
    traj = _trajectory()
    m = gait_metrics(traj, robot, fall_time=None, window=(0.35, 1.0), min_air_s=MIN_AIR)
    assert m["fell"] is False and m["fall_time_s"] is None
    assert m["rmse_rad"]["left_ankle"] == pytest.approx(np.sqrt(5 / 11))
    assert m["foot_placement_error_m"] is None
    assert m["stride_length_m"] == {"mean": pytest.approx(0.3), "std": pytest.approx(0.0)}  # left only in window
    still = traj.slice(0, 1)
    m0 = gait_metrics(still, robot, fall_time=None)
    assert m0["cost_of_transport"] is None and m0["mean_speed_mps"] is None
    assert m0["stride_length_m"] == {"mean": None, "std": None}
    assert m0["foot_clearance_m"] is None


def test_waist_pitch_of_a_pure_pitch_rotation() -> None:
    th = np.array([-0.4, 0.0, 0.3])
    quat = np.stack([np.cos(th / 2), 0 * th, np.sin(th / 2), 0 * th], axis=1)
    np.testing.assert_allclose(waist_pitch(quat), th)


def test_servo_envelope_metrics(robot: RobotConfig) -> None:
    """Hand-made: joint 0 drives 2 N·m at 0.5 rad/s, joint 1 brakes, joint 2 pushes at stall from rest, joint 3
    spins at 1.5 times the no-load speed, where the motor at full drive still brakes with half the stall torque."""
    traj = _trajectory()
    stall, w0 = robot.effort_limit[0], robot.velocity_limit[0]
    traj.torque[:, 2] = stall
    traj.qd[:, 3], traj.torque[:, 3] = 1.5 * w0, -0.5 * stall
    m = gait_metrics(traj, robot, fall_time=None)
    assert m["torque_limited_share"] == pytest.approx(2 / 6)  # joints 2 and 3 on their envelope
    assert m["torque_speed_excess_nm"] == pytest.approx(0.0, abs=1e-12)  # on the line, never beyond
    assert m["above_no_load_speed_share"] == pytest.approx(1 / 6)
    assert m["peak_joint_speed_rad_s"]["right_hip"] == pytest.approx(1.5 * w0)
    assert m["peak_torque_nm"]["left_ankle"] == pytest.approx(stall)
    traj.torque[:, 0] = stall * (1 - 0.5 / w0) + 0.5  # half a N·m beyond the torque-speed line at 0.5 rad/s
    assert gait_metrics(traj, robot, fall_time=None)["torque_speed_excess_nm"] == pytest.approx(0.5)
