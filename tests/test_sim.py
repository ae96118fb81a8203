"""The simulator's accessors, reset, friction and blow-up detection."""

from __future__ import annotations

import numpy as np
import pytest

from biped.control.pid import PIDGains
from biped.robot.config import RobotConfig
from biped.sim.simulator import Simulator
from biped.sim.trajectory import Trajectory, TrajectoryRecorder

CROUCH = np.array([-0.3, 0.6, -0.3] * 2)
#: Servos without their PID: ``Simulator.step`` commands torques.
LIMP = PIDGains(kp=np.zeros(6), ki=np.zeros(6), kd=np.zeros(6))


@pytest.mark.parametrize("mount", ["planar", "free"])
def test_reset_puts_flat_feet_on_the_floor(robot: RobotConfig, mount: str) -> None:
    sim = Simulator(robot, mount)  # type: ignore[arg-type]
    sim.reset(CROUCH, x=0.3)
    soles = sim.sole_positions()
    np.testing.assert_allclose(soles[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(soles[:, 0], 0.3, atol=1e-12)
    np.testing.assert_allclose(sim.joint_pos(), CROUCH)
    # the waist sits at the height of the bent leg
    expected = 0.3 * np.cos(0.3) + 0.3 * np.cos(0.3) + 0.04
    assert sim.waist_pos()[2] == pytest.approx(expected)


def test_friction_is_applied_and_validated(robot: RobotConfig) -> None:
    sim = Simulator(robot, gains=LIMP)
    sim.set_friction(0.55)
    assert sim.model.geom_friction[sim.floor_id, 0] == 0.55
    sim.reset(CROUCH)
    sim.step(np.zeros(6), 5)
    # contacts take the floor's friction (the floor has contact priority)
    assert sim.data.ncon > 0
    assert all(sim.data.contact[i].friction[0] == pytest.approx(0.55) for i in range(sim.data.ncon))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="friction"):
            sim.set_friction(bad)


def test_fall_and_blow_up_are_detected(robot: RobotConfig) -> None:
    sim = Simulator(robot, gains=LIMP)
    sim.reset(CROUCH)
    assert sim.is_finite() and not sim.non_foot_ground_contact()
    assert sim.fall_reason(0.3) is None
    assert "outside [0.700" in str(sim.fall_reason(0.7))
    for _ in range(3000):  # limp: the robot collapses onto its knees/waist
        sim.step(np.zeros(6))
        if sim.non_foot_ground_contact():
            break
    assert sim.non_foot_ground_contact()
    assert sim.fall_reason(0.0) == "a body other than a foot touched the ground"
    sim.data.qvel[0] = np.inf
    sim.step(np.zeros(6))
    assert not sim.is_finite()
    assert "blew up" in str(sim.fall_reason(0.0))


def test_poses_after_a_step_match_the_new_state(robot: RobotConfig) -> None:
    sim = Simulator(robot, gains=LIMP)
    sim.reset(CROUCH)
    for _ in range(50):
        sim.step(np.full(6, 2.0))
    soles, com, waist, tau = sim.sole_positions(), sim.com_pos(), sim.waist_pos(), sim.joint_torque()
    sim.forward()  # a full forward pass of the same state must change nothing
    np.testing.assert_array_equal(sim.joint_torque(), tau)  # still the last step's torque
    np.testing.assert_allclose(sim.sole_positions(), soles, atol=1e-12)
    np.testing.assert_allclose(sim.com_pos(), com, atol=1e-12)
    np.testing.assert_allclose(sim.waist_pos(), waist, atol=1e-12)


def test_recorder_roundtrip(robot: RobotConfig, tmp_path: object) -> None:
    sim = Simulator(robot, gains=LIMP)
    sim.reset(CROUCH)
    rec = TrajectoryRecorder()
    for _ in range(10):
        sim.step(np.zeros(6))
        rec.record(sim, CROUCH, np.zeros(6))
    traj = rec.finish()
    assert len(traj) == 10 and traj.dt == pytest.approx(sim.dt)
    assert traj.sole_pos.shape == (10, 2, 3) and traj.contact.dtype == bool
    from pathlib import Path

    path = traj.save(Path(str(tmp_path)) / "t.npz")
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.q, traj.q)
    np.testing.assert_array_equal(back.contact, traj.contact)
