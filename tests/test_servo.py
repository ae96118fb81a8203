"""The servo model and the PID inside MuJoCo's step: the torque-speed envelope, agreement with a fine-step Python PID,
anti-windup, standing still, penetration-free resets, and one C call per control step computing the same physics."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import biped  # noqa: F401  (registers the environment)
from biped.control.pid import PIDController, PIDGains, load_gains
from biped.control.servo import JointServos
from biped.envs import ENV_ID
from biped.envs.biped_walk import BipedWalkEnv, standing_pose
from biped.robot.config import RobotConfig, load_robot
from biped.sim.engines import Physics
from biped.sim.simulator import Simulator
from conftest import mj


def make(**kw: Any) -> BipedWalkEnv:
    env = gym.make(ENV_ID, **kw).unwrapped
    assert isinstance(env, BipedWalkEnv)
    return env


def with_timestep(robot: RobotConfig, timestep: float) -> RobotConfig:
    return robot.model_copy(update={"simulation": robot.simulation.model_copy(update={"timestep": timestep})})


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_torque_speed_envelope_holds_in_every_physics_step(mode: str) -> None:
    """Bang-bang random actions: the joint torque never leaves the DC-motor envelope, and the motor never drives
    (positive power) above its no-load speed, whatever external forces do to the joint."""
    env = make(action_mode=mode)
    stall, w0 = env.robot.effort_limit, env.robot.velocity_limit
    taus, speeds = [], []
    prev: list[np.ndarray] = []

    def hook(sim: Physics, _q: np.ndarray) -> None:
        if prev:  # the torque of a step was computed from the velocity at its start
            taus.append(sim.joint_torque())
            speeds.append(prev[-1])
        prev.append(sim.joint_vel())

    env.substep_hook = hook
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(600):
        _, _, term, trunc, _ = env.step(rng.choice([-1.0, 1.0], 6).astype(np.float32))
        if term or trunc:
            env.reset()
            prev.clear()
    tau, qd = np.array(taus), np.array(speeds)
    assert np.abs(tau).max() > 0.9 * stall.max()  # the rollout really is hard
    assert (np.abs(tau) <= stall + 1e-9).all()  # current limit
    driving = tau * np.sign(qd)
    assert (driving <= stall * (1.0 - np.abs(qd) / w0) + 1e-9).all()  # the torque-speed line
    assert not ((tau * qd > 0) & (np.abs(qd) > w0)).any()  # no drive above the no-load speed


ZERO_GAINS = PIDGains(kp=np.zeros(6), ki=np.zeros(6), kd=np.zeros(6))


def _gravity_free(robot: RobotConfig, q0: np.ndarray, gains: PIDGains | None = None) -> Simulator:
    sim = Simulator(robot, gains=gains)
    sim.model.opt.gravity[:] = 0.0
    sim.reset(q0)
    sim.data.qpos[1] += 0.5  # in the air: a pure step response of the joints, no contacts
    sim.forward()
    return sim


def test_in_mujoco_pid_matches_the_python_pid() -> None:
    """A 0.2 rad step on every joint. MuJoCo's servo at the model's 2 ms step, commanded every 20 ms, follows the
    Python PID (eq. 3) commanding the same motor's torque every 2-ms step (zero servo gains) to within 1 mrad: the
    controller inside MuJoCo is the paper's PID. Both stay within 2 cm·rad of the 0.1 ms Python PID (the continuous
    controller)."""
    robot, gains = load_robot(), load_gains().arrays()
    assert robot.simulation.timestep == pytest.approx(0.002)
    q0 = standing_pose(0.4)
    q1 = q0 + 0.2

    def python_pid(timestep: float) -> np.ndarray:
        sim = _gravity_free(with_timestep(robot, timestep), q0, ZERO_GAINS)
        pid = PIDController(gains, robot.effort_limit, timestep)
        out = []
        for _ in range(25):
            for _ in range(round(0.02 / timestep)):
                sim.step(pid(q1, sim.joint_pos(), np.zeros(6), sim.joint_vel()))
            out.append(sim.joint_pos())
        return np.array(out)

    sim = _gravity_free(robot, q0)
    servos = JointServos(sim, gains)
    servo = []
    for _ in range(25):
        servos.track(q1, n=10)
        servo.append(sim.joint_pos())
    reference = python_pid(1e-4)
    assert np.abs(reference[-1] - q0).min() > 0.12  # it moved most of the step in 0.5 s
    assert np.abs(np.array(servo) - python_pid(0.002)).max() < 1e-3
    assert np.abs(np.array(servo) - reference).max() < 0.02


def test_integral_stops_at_its_clamp_while_the_error_persists() -> None:
    """A target 0.5 rad beyond the knee's limit: the error never closes, and the anti-windup clamp holds the
    integral at ``stall/ki`` (its own torque never exceeds the stall torque); an I-only servo integrates from 0."""
    robot = load_robot()
    gains = load_gains().arrays()
    q0 = standing_pose(0.4)
    sim = _gravity_free(robot, q0)
    servos = JointServos(sim, gains)
    target = q0.copy()
    target[1] = robot.joint_upper[1] + 0.5
    for _ in range(250):  # 5 s: at the limit and at rest, 0.5 rad of error reaches the clamp in about 3.6 s
        servos.track(target, n=10)
    assert sim.joint_pos()[1] == pytest.approx(robot.joint_upper[1], abs=0.02)
    clamp = robot.effort_limit[1] / gains.ki[1]
    assert servos.integral[1] == pytest.approx(clamp)
    for _ in range(50):
        servos.track(target, n=10)
    assert servos.integral[1] == pytest.approx(clamp)  # not one step beyond
    servos.reset()
    assert servos.integral[1] == 0.0
    servos.track(target, n=1)
    assert 0.0 < servos.integral[1] < 0.01  # one 2-ms step of a ~0.4 rad error


def test_zero_action_standing_pose_does_not_drift() -> None:
    env = make()
    env.reset(seed=0)
    x0 = env.sim.waist_pos()
    waist = []
    for _ in range(500):  # 10 s
        _, _, term, trunc, _ = env.step(np.zeros(6, np.float32))
        assert not (term or trunc)
        waist.append(env.sim.waist_pos())
    assert np.abs(env.sim.waist_pos() - x0).max() < 0.01
    assert np.abs(np.array(waist[250:]) - waist[250]).max() < 1e-3  # settled: under 1 mm in the last 5 s
    assert np.abs(env.sim.joint_pos() - env.q_stand).max() < 0.03  # the integral removed most of the noise's error
    assert np.abs(env.sim.joint_vel()).max() < 5e-3


def test_reset_never_starts_inside_the_floor() -> None:
    env = make(reset_noise_scale=0.05)  # wider than the default noise
    deepest, touching = 0.0, 0
    for seed in range(200):
        env.reset(seed=seed)
        d = mj(env).data
        deepest = min([deepest, *(d.contact[i].dist for i in range(d.ncon))])
        touching += abs(env.sim.lowest_foot_point()) < 1e-9
    assert deepest > -5e-4
    assert touching == 200  # and never starts in the air either


def test_one_c_call_per_control_step_is_the_same_physics_as_single_steps() -> None:
    """The env's fast path (``advance(n)``) and its evaluation path (one step at a time, hook after each) give
    the same trajectory."""
    fast, slow = make(), make()
    slow.substep_hook = lambda _s, _q: None
    rng = np.random.default_rng(1)
    fast.reset(seed=3)
    slow.reset(seed=3)
    for _ in range(50):
        a = rng.uniform(-0.3, 0.3, 6).astype(np.float32)
        obs_f, *_ = fast.step(a)
        obs_s, *_ = slow.step(a)
        np.testing.assert_allclose(obs_f, obs_s, atol=1e-9)
    np.testing.assert_allclose(fast.servos.integral, slow.servos.integral, atol=1e-12)
