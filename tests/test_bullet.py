"""The PyBullet engine (``--engine pybullet``): the URDF as Bullet loads it, its readings against MuJoCo's, pushes,
the spline walk, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from biped.control.pid import load_gains
from biped.eval.walk import run_walk
from biped.gait.generator import make_gait
from biped.gait.params import load_gait
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.geometry import leg_geometry, waist_geometry
from biped.sim.bullet import GRAVITY, BulletServos, BulletSimulator
from biped.sim.simulator import Simulator
from test_cli_rl import assert_one_line_error, run_cli

pytest.importorskip("pybullet")

STAND = np.array([0.0, 0.4, -0.4, 0.0, 0.4, -0.4])  # feet flat: hip + knee + ankle = 0


@pytest.fixture(scope="module")
def bullet(robot: RobotConfig) -> BulletSimulator:
    return BulletSimulator(robot)


def test_bullet_keeps_the_urdf_masses_inertias_and_limits(bullet: BulletSimulator, robot: RobotConfig) -> None:
    p, body, c = bullet._p, bullet.body, bullet.client
    geometry = {waist_geometry(robot).name: waist_geometry(robot)}
    for side in names.SIDES:
        geometry.update({link.name: link for _, link in leg_geometry(robot, side)})
    for name, link in zip(names.LINK_NAMES, bullet.link_ids, strict=True):
        mass, _, inertia, *_ = p.getDynamicsInfo(body, link, physicsClientId=c)
        assert mass == pytest.approx(geometry[name].mass, rel=1e-9), name
        np.testing.assert_allclose(inertia, geometry[name].inertia, rtol=1e-6, err_msg=name)
    for link in bullet.sole_links:  # Bullet makes an inertial-less link 1 kg; they are frames only
        assert p.getDynamicsInfo(body, link, physicsClientId=c)[0] == 0.0
    assert bullet.total_mass == pytest.approx(robot.total_mass)
    for joint, j in zip(names.JOINT_NAMES, bullet.joint_ids, strict=True):
        info = p.getJointInfo(body, j, physicsClientId=c)
        spec = robot.joint_spec(joint)
        assert (info[8], info[9]) == pytest.approx((spec.lower, spec.upper)), joint
        assert info[6] == pytest.approx(spec.damping)
        assert info[10] == pytest.approx(robot.effort_limit[0]) and info[11] == pytest.approx(robot.velocity_limit[0])
        np.testing.assert_allclose(info[13], [0.0, 1.0, 0.0])  # pitch axis
    assert bullet.friction == robot.contact.friction


def test_bullet_reads_the_state_as_mujoco_does(bullet: BulletSimulator, robot: RobotConfig) -> None:
    """Same pose: the same kinematics (CoM, soles, waist) to 1e-6 m; at rest the feet carry the weight, the wrench's
    vertical force is the normal force, and the IMU reads gravity up."""
    mj = Simulator(robot)
    for sim in (mj, bullet):
        sim.reset(STAND, x=0.1, pitch=0.05)
    np.testing.assert_allclose(bullet.com_pos(), mj.com_pos(), atol=1e-6)
    np.testing.assert_allclose(bullet.sole_positions(), mj.sole_positions(), atol=1e-6)
    np.testing.assert_allclose(bullet.waist_pos(), mj.waist_pos(), atol=1e-6)
    np.testing.assert_allclose(bullet.waist_quat(), mj.waist_quat(), atol=1e-9)
    np.testing.assert_allclose(bullet.render_qpos(), mj.render_qpos(), atol=1e-6)
    assert bullet.lowest_foot_point() == pytest.approx(0.0, abs=1e-6)

    params = load_gait()
    gait = make_gait(robot, params, 4.0)
    q0 = gait.initial_pose()  # the spline walk's start: standing, CoM over the feet
    bullet.reset(q0, x=gait.start_x(), pitch=params.waist_pitch)
    servos = BulletServos(bullet, load_gains().arrays())
    servos.track(q0, n=1000)
    assert bullet.fall_reason(0.3) is None
    weight = robot.total_mass * GRAVITY
    assert bullet.foot_forces().sum() == pytest.approx(weight, rel=0.02)
    wrench = bullet.foot_wrenches()
    np.testing.assert_allclose(wrench[:, 2], bullet.foot_forces(), rtol=1e-6)
    assert np.abs(wrench[:, 0]).max() < 0.05 * weight
    pitch = bullet.waist_rpy()[1]  # the IMU reads gravity, up, in the waist's frame
    np.testing.assert_allclose(bullet.imu()["accel"], GRAVITY * np.array([-np.sin(pitch), 0, np.cos(pitch)]), atol=0.05)
    np.testing.assert_allclose(bullet.joint_pos(), q0, atol=0.03)
    assert np.abs(bullet.joint_torque()).max() <= robot.effort_limit.max()


def test_a_push_in_bullet_changes_the_momentum_by_its_impulse(robot: RobotConfig) -> None:
    """In the air (no floor force), a 10 N push for 0.1 s adds 1 N·s of forward momentum."""
    sim = BulletSimulator(robot)
    sim.reset(STAND)
    sim._p.resetJointState(sim.body, sim.boom_ids[1], 1.0, 0.0, physicsClientId=sim.client)  # 1 m up
    sim._invalidate()
    m = sim.total_mass
    p0 = m * sim.com_vel()[0]
    sim.push_waist(10.0)
    sim.advance(100)
    sim.push_waist(0.0)
    sim.advance(10)
    assert sim.foot_forces().sum() == 0.0
    assert m * sim.com_vel()[0] - p0 == pytest.approx(1.0, rel=1e-3)


def test_the_spline_walk_runs_on_pybullet(robot: RobotConfig) -> None:
    """6 s of the spline walk: no fall on either engine; Bullet tracks within 2x MuJoCo's RMSE, walks as far within
    25 %, and the servo never gives more than its stall torque."""
    gait, gains = load_gait(), load_gains()
    runs = {e: run_walk(robot, gait, gains, duration=6.0, record_video=False, engine=e) for e in ("mujoco", "pybullet")}
    for engine, r in runs.items():
        assert not r.metrics["fell"], (engine, r.fall_reason)
        assert r.metrics["setup"]["engine"] == engine
    worst = {e: max(r.metrics["rmse_rad"].values()) for e, r in runs.items()}
    assert worst["pybullet"] < 2.0 * worst["mujoco"], worst
    distance = {e: r.metrics["distance_m"] for e, r in runs.items()}
    assert distance["mujoco"] > 0.6 and abs(distance["pybullet"] / distance["mujoco"] - 1) < 0.25, distance
    assert runs["pybullet"].metrics["setup"]["physics_rate_hz"] == 1000
    assert np.abs(runs["pybullet"].trajectory.torque).max() <= robot.effort_limit.max() + 1e-9


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["walk", "--engine", "pybullet", "--mount", "free", "--duration", "0.1"], "planar mount only"),
        (["walk", "--engine", "pybullet", "--terrain", "slope:5", "--duration", "0.1"], "flat floor only"),
        (
            ["eval", "models/walk.zip", "--engine", "pybullet", "--randomize"],
            "no mass, motor, payload or incline randomization",
        ),
        (["walk", "--engine", "gazebo"], "invalid choice: 'gazebo'"),
    ],
)
def test_what_pybullet_lacks_is_one_line(
    tmp_path: object, capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    code, _, err = run_cli([*argv, "--out", str(tmp_path), "--no-video"], capsys)
    assert_one_line_error(code, err, needle)


def test_what_the_pybullet_env_lacks_is_refused() -> None:
    from biped.envs.biped_walk import BipedWalkEnv
    from biped.errors import ConfigError

    with pytest.raises(ConfigError, match="position-mode policies without rendering"):
        BipedWalkEnv(action_mode="torque", engine="pybullet")
    with pytest.raises(ConfigError, match="engine must be one of mujoco, pybullet"):
        BipedWalkEnv(engine="gazebo")
    from biped.envs.command_walk import BipedCommandWalkEnv

    for block in ({"payload": {"low": 0.0, "high": 1.0}}, {"incline": {"low": -3.0, "high": 0.0}}):
        task = {"command": {"low": 0.0, "high": 0.0, "levels": 1}, "randomization": block}
        with pytest.raises(ConfigError, match="no payload or incline randomization"):
            BipedCommandWalkEnv(task=task, episode_duration=4.5, engine="pybullet")
