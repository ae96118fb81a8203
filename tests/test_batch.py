"""The batched robot core: each simulation of a batch is the single simulator's physics, bit for bit, with its own
randomization; a simulation that blows up ends alone; sizes out of range are one line."""

from __future__ import annotations

import numpy as np
import pytest

from biped.control.pid import load_gains
from biped.control.servo import JointServos
from biped.envs.perturbations import MassScaler, MotorStrength
from biped.errors import ConfigError
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.sim.batch import BatchSimulator
from biped.sim.simulator import Simulator

CROUCH = np.array([-0.3, 0.6, -0.3] * 2)


def _singles(robot: RobotConfig, n: int) -> list[tuple[Simulator, JointServos]]:
    gains = load_gains().arrays()
    out = []
    for _ in range(n):
        sim = Simulator(robot, gains=gains)
        out.append((sim, JointServos(sim, gains)))
    return out


def test_each_simulation_is_the_single_simulators_physics(robot: RobotConfig) -> None:
    """Three robots with their own friction, link masses and motor strengths, random references for 40 control
    steps: the batch's rows equal three Simulators given the same, to the last bit."""
    n, rng = 3, np.random.default_rng(0)
    batch, singles = BatchSimulator(robot, n, nthread=2), _singles(robot, n)
    friction = np.array([0.5, 0.8, 1.0])
    mass = rng.uniform(0.8, 1.2, (n, len(names.LINK_NAMES)))
    motor = rng.uniform(0.7, 1.3, (n, names.N_JOINTS))
    poses = CROUCH + rng.uniform(-0.05, 0.05, (n, names.N_JOINTS))
    batch.set_friction(np.arange(n), friction)
    batch.set_mass_scale(np.arange(n), mass)
    batch.set_motor_strength(np.arange(n), motor)
    batch.reset(np.arange(n), poses)
    for i, (sim, servos) in enumerate(singles):
        sim.set_friction(float(friction[i]))
        MassScaler(sim.model, sim.data).apply(mass[i])
        MotorStrength(sim.model).apply(motor[i], servos.gains)
        sim.reset(poses[i])
    peak = 0.0
    for _ in range(40):
        q_ref = CROUCH + rng.uniform(-0.4, 0.4, (n, names.N_JOINTS))  # hard enough to saturate some servos
        batch.command(q_ref)
        batch.step(10)
        peak = max(peak, float(np.abs(batch.joint_torque()).max()))
        for i, (_, servos) in enumerate(singles):
            servos.track(q_ref[i], None, 10)
    assert batch.is_finite().all()
    assert peak > 0.9 * robot.effort_limit.max()  # the servos did saturate
    for i, (sim, _) in enumerate(singles):
        np.testing.assert_array_equal(batch.qpos[i], sim.data.qpos)
        np.testing.assert_array_equal(batch.qvel[i], sim.data.qvel)
        np.testing.assert_array_equal(batch.sensordata[i], sim.data.sensordata)
        np.testing.assert_array_equal(batch.waist_rpy()[i], sim.waist_rpy())
        assert bool(batch.non_foot_ground_contact()[i]) == sim.non_foot_ground_contact()
    assert len({float(batch.qpos[i, 0]) for i in range(n)}) == n  # the randomization made them differ


def test_a_simulation_that_blows_up_ends_alone(robot: RobotConfig) -> None:
    batch, singles = BatchSimulator(robot, 3, nthread=2), _singles(robot, 3)
    batch.reset(np.arange(3), np.tile(CROUCH, (3, 1)))
    for sim, _ in singles:
        sim.reset(CROUCH)
    batch.qvel[1, 0] = np.inf
    batch.command(np.tile(CROUCH, (3, 1)))
    batch.step(10)
    for _, servos in singles:
        servos.track(CROUCH, None, 10)
    np.testing.assert_array_equal(batch.is_finite(), [True, False, True])
    fallen, blown = batch.fall_reasons(0.3)
    np.testing.assert_array_equal(blown, [False, True, False])
    assert fallen[1] and not fallen[0] and not fallen[2]
    for i in (0, 2):
        np.testing.assert_array_equal(batch.qpos[i], singles[i][0].data.qpos)
    batch.reset([1], [CROUCH])  # a reset brings it back
    assert batch.is_finite().all()


@pytest.mark.parametrize(
    ("nsim", "nthread", "message"),
    [(0, 1, r"n_envs must be in \[1, 4096\]"), (5000, 1, "n_envs must be in"), (2, 999, r"batch threads must be in")],
)
def test_sizes_out_of_range_are_one_line(robot: RobotConfig, nsim: int, nthread: int, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        BatchSimulator(robot, nsim, nthread=nthread)


def test_one_call_per_control_step_is_the_same_physics(robot: RobotConfig) -> None:
    """``step_each`` (a rollout with the references of every substep and a push) equals a command and a step per
    substep, bit for bit."""
    n, rng = 3, np.random.default_rng(2)
    each, loop = BatchSimulator(robot, n, nthread=2), BatchSimulator(robot, n, nthread=2)
    for b in (each, loop):
        b.reset(np.arange(n), np.tile(CROUCH, (n, 1)))
    for _ in range(20):
        q = CROUCH + rng.uniform(-0.3, 0.3, (n, 10, names.N_JOINTS))
        qd = rng.uniform(-1.0, 1.0, (n, 10, names.N_JOINTS))
        push = rng.uniform(-20.0, 20.0, (n, 10))
        each.step_each(q, qd, push)
        for k in range(10):
            loop.xfrc_applied[:, loop.waist_id, 0] = push[:, k]
            loop.command(q[:, k], qd[:, k])
            loop.step(1)
    for field in ("qpos", "qvel", "act", "sensordata"):
        np.testing.assert_array_equal(getattr(each, field), getattr(loop, field))


def test_a_restored_snapshot_steps_as_it_did_after_the_snapshot(robot: RobotConfig) -> None:
    """``restore`` of a ``snapshot`` (MuJoCo's integration state and inputs of some rows) gives the same steps
    again, bit for bit, for the same controls, after those rows stepped elsewhere and one of them blew up; the row
    not restored keeps its own state."""
    n, rng = 3, np.random.default_rng(4)
    sim = BatchSimulator(robot, n, nthread=2)
    sim.reset(np.arange(n), np.tile(CROUCH, (n, 1)))
    refs = [CROUCH + rng.uniform(-0.3, 0.3, (n, 10, names.N_JOINTS)) for _ in range(15)]
    pushes = [rng.uniform(-20.0, 20.0, (n, 10)) for _ in range(15)]
    for q, p in zip(refs[:5], pushes[:5], strict=True):
        sim.step_each(q, np.zeros_like(q), p)
    snap, t = sim.snapshot([1, 2]), sim.time.copy()

    def run() -> np.ndarray:
        out = []
        for q, p in zip(refs[5:], pushes[5:], strict=True):
            sim.step_each(q, np.zeros_like(q), p)
            out.append(np.concatenate([sim.qpos, sim.qvel, sim.act], axis=1))
        return np.array(out)

    first = run()
    sim.qvel[2] = np.nan  # row 2 blows up in the next step: the restore clears it
    sim.step_each(refs[0], np.zeros_like(refs[0]))
    assert sim.failed[2] or not sim.is_finite()[2]
    row0 = sim.qpos[0].copy()
    sim.restore([1, 2], snap)
    assert np.array_equal(sim.time[[1, 2]], t[[1, 2]]) and sim.is_finite()[[1, 2]].all()
    np.testing.assert_array_equal(sim.qpos[0], row0)
    again = run()
    np.testing.assert_array_equal(again[:, 1:], first[:, 1:])
