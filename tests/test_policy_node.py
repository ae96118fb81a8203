"""``biped ros policy``'s core without ROS: the same observation, gait clock and servo references as the env it was
trained in; stale input gives the standing pose; a policy of the paper's task is refused."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_config import evaluation_task
from biped.paths import MODELS_DIR
from biped.rl.algos import read_model_info
from biped.ros.policy_loop import STALE_AFTER_S, ImuSample, JointSample, PolicyCore, PolicyNodeError

WALK = MODELS_DIR / "walk.zip"


def sensors(env: BipedCommandWalkEnv, t: float) -> tuple[JointSample, ImuSample, np.ndarray]:
    sim = env.sim
    imu = sim.imu()
    return (
        JointSample(t, sim.joint_pos(), sim.joint_vel()),
        ImuSample(t, imu["quat"], imu["gyro"], imu["accel"]),
        sim.foot_contacts().astype(float),
    )


@pytest.fixture(scope="module")
def core_and_env() -> tuple[PolicyCore, BipedCommandWalkEnv]:
    core = PolicyCore(WALK, duration=20.0)
    kw: dict[str, Any] = dict(read_model_info(WALK).env_kwargs)
    kw["task"] = evaluation_task(kw["task"], speed=core.speed)
    env = BipedCommandWalkEnv(**kw)
    return core, env


def test_the_node_steps_the_policy_as_the_env_does(core_and_env: tuple[PolicyCore, BipedCommandWalkEnv]) -> None:
    core, env = core_and_env
    obs, _ = env.reset(seed=3, options={"speed": core.speed})
    core.controller.reset(env.gait, core.speed)
    core.t_policy = 0.0
    refs: list[np.ndarray] = []
    env.substep_hook = lambda sim, q_ref: refs.append(q_ref.copy())
    for k in range(100):  # 2 s: the start and the first steps
        t = env.sim.time
        cmd = core.step(t, *sensors(env, t))
        assert cmd is not None and len(cmd.points) == env.frame_skip
        a = core.controller.prev_action
        np.testing.assert_allclose(a, env_action := core.policy.predict(obs, deterministic=True)[0], atol=1e-6)
        refs.clear()
        obs, _, terminated, _, _ = env.step(np.asarray(env_action, np.float32))
        assert not terminated
        np.testing.assert_allclose([p.positions for p in cmd.points], refs, atol=1e-6, err_msg=f"step {k}")
        assert [p.time_from_start for p in cmd.points] == pytest.approx(env.sim.dt * np.arange(1, env.frame_skip + 1))
    assert core.acted == 100 and core.stale == 0
    assert core.controller.reference_time == pytest.approx(env.reference_time)


def test_stale_joint_states_command_the_standing_pose(core_and_env: tuple[PolicyCore, BipedCommandWalkEnv]) -> None:
    core, env = core_and_env
    env.reset(seed=0, options={"speed": core.speed})
    core.controller.reset(env.gait, core.speed)
    first = core.start(0.0)
    assert first.points[0].positions == pytest.approx(list(core.standing_pose))
    assert core.step(0.1, *sensors(env, 0.1)) is None  # still moving to the pose / settling
    t = core.t_policy or 0.0
    joints, imu, touch = sensors(env, t)
    assert core.step(t, joints, imu, touch) is not None and core.acted >= 1
    clock = core.controller.reference_time
    old = JointSample(t - STALE_AFTER_S - 0.01, joints.q, joints.qd)
    cmd = core.step(t + 0.02, old, imu, touch)
    assert cmd is not None and len(cmd.points) == 1
    np.testing.assert_allclose(cmd.points[0].positions, core.standing_pose)
    assert core.controller.reference_time == clock and core.stale == 1  # the gait clock waits
    assert core.step(t + 0.04, JointSample(t + 0.04, joints.q, joints.qd), imu, touch) is not None
    assert core.controller.reference_time > clock  # fresh data: the walk goes on


def test_a_paper_task_policy_is_refused(tmp_path: Path) -> None:
    with pytest.raises(PolicyNodeError, match="walking-task policies"):
        PolicyCore(MODELS_DIR / "ddpg_paper.zip")
    with pytest.raises(PolicyNodeError, match=r"--speed must be in \[0, 0.5\]"):
        PolicyCore(WALK, speed=0.9)
