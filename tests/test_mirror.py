"""The left-right mirror (``action.mirror``, :mod:`biped.control.mirror`): its maps are the robot's own symmetry in
MuJoCo, the spline gait is symmetric under them, and a mirrored env is the plain env seen through the mirror in
its half-cycle (same physics, same reward)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from biped.control.hybrid import SENSOR_BLOCKS
from biped.control.mirror import JOINT_MIRROR, Mirror, in_mirrored_half
from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_config import NO_RANDOMIZATION, WalkTaskConfig
from biped.gait.params import load_gait
from biped.robot import names
from conftest import mj
from test_cli_rl import assert_one_line_error, run_cli
from test_walk_task import SHORT, V0, nominal_task, walk_config

RESIDUAL = {"mode": "residual", "bound": [0.3, 0.3, 0.3], "timing": 0.5}


def test_the_maps_swap_the_legs_and_are_their_own_inverse() -> None:
    other: dict[names.Side, names.Side] = {"left": "right", "right": "left"}
    expected = [names.joint_name(other[s], k) for s in names.SIDES for k in names.JOINT_KINDS]
    assert [names.JOINT_NAMES[i] for i in JOINT_MIRROR] == expected
    m = Mirror(WalkTaskConfig().observation, 7)
    rng = np.random.default_rng(0)
    obs, a = rng.normal(size=(5, 40)).astype(np.float32), rng.normal(size=(5, 7))
    np.testing.assert_array_equal(m.observation(m.observation(obs)), obs)
    np.testing.assert_array_equal(m.action(m.action(a)), a)
    np.testing.assert_array_equal(m.action(a)[:, :3], a[:, 3:6])
    np.testing.assert_array_equal(m.action(a)[:, 6], a[:, 6])  # the clock pace is the same for either leg
    # a layout of a few blocks in another order
    few = Mirror(("clock", "foot_touch", "command"), 7)
    np.testing.assert_array_equal(few.observation(np.array([0.5, 0.25, 1, 0, 0.75])), [-0.5, -0.25, 0, 1, 0.75])
    assert [in_mirrored_half("left_swing", p) for p in (0.0, 0.49, 0.5, 0.99)] == [True, True, False, False]
    assert [in_mirrored_half("right_swing", p) for p in (0.0, 0.49, 0.5, 0.99)] == [False, False, True, True]
    assert not in_mirrored_half("none", 0.2)


def _sensors(env: BipedCommandWalkEnv) -> np.ndarray:
    sim = mj(env)
    imu = sim.imu()
    touch = (sim.foot_forces() > 1.0).astype(float)
    return np.concatenate([sim.joint_pos(), sim.joint_vel(), imu["quat"], imu["gyro"], imu["accel"], touch])


def test_the_mirror_image_of_a_3d_motion_is_a_motion_of_the_robot() -> None:
    """On the free mount (the waist may roll and move sideways), a robot started in the mirror image of another's
    state and driven with the mirror image of its servo targets reads the mirror image of its sensors: the legs'
    order, the IMU's signs and the foot sensors of :class:`Mirror` are MuJoCo's own symmetry of this robot."""
    task = nominal_task(action={"mode": "pure", "bound": [0.3, 0.3, 0.3]})
    a_env, b_env = (BipedCommandWalkEnv(task=task, mount="free", episode_duration=SHORT) for _ in range(2))
    for env in (a_env, b_env):
        env.reset(seed=0, options={"speed": 0.0})
    sa, sb = mj(a_env), mj(b_env)
    qa, va = sa.data.qpos.copy(), sa.data.qvel.copy()
    # a: rolled 0.1 rad, the legs apart, drifting sideways and yawing
    roll = 0.1
    qa[3:7] = [np.cos(roll / 2), np.sin(roll / 2), 0.0, 0.0]
    qa[7:] += [0.05, -0.1, 0.02, -0.08, 0.1, 0.0]
    va[:6] = [0.1, 0.2, 0.0, 0.3, -0.2, 0.4]
    sa.data.qpos[:], sa.data.qvel[:] = qa, va
    # b: its mirror image in the sagittal plane y -> -y
    qb, vb = qa.copy(), va.copy()
    qb[1] = -qa[1]
    qb[3:7] = qa[3:7] * [1, -1, 1, -1]
    qb[7:] = qa[7:][JOINT_MIRROR]
    vb[:6] = va[:6] * [1, -1, 1, -1, 1, -1]  # linear velocity a vector, angular velocity an axial one
    vb[6:] = va[6:][JOINT_MIRROR]
    sb.data.qpos[:], sb.data.qvel[:] = qb, vb
    for s in (sa, sb):
        mujoco.mj_forward(s.model, s.data)
    m = Mirror(SENSOR_BLOCKS, 6)
    rng = np.random.default_rng(1)
    lateral = []
    for _ in range(15):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        a_env.step(a)
        b_env.step(m.action(a).astype(np.float32))
        np.testing.assert_allclose(_sensors(b_env), m.observation(_sensors(a_env)), atol=1e-6)
        lateral.append(np.abs(sa.imu()["gyro"][[0, 2]]).max())
    assert min(lateral) > 0.01  # the motion is not planar: the signs of roll and yaw were tested


def test_the_spline_gait_is_symmetric() -> None:
    """In the periodic walk, the mirror image of the spline walk's observation now is its observation half a cycle
    later: what a mirrored half-cycle shows a policy is a state of the gait it knows."""
    env = BipedCommandWalkEnv(task=nominal_task(action=RESIDUAL), episode_duration=8.0)
    obs, _ = env.reset(seed=0, options={"speed": V0})
    seen = [obs]
    for _ in range(env.max_steps - 1):
        obs, *_ = env.step(np.zeros(7, np.float32))
        seen.append(obs)
    half = round(load_gait().period / 2 / env.control_dt)
    t0, t1 = env.walking_window
    k = np.arange(round(t0 / env.control_dt) + 1, round(t1 / env.control_dt) - half - 1)
    o = np.array(seen)
    err = np.abs(env.controller.mirror.observation(o[k]) - o[k + half]).mean(axis=0)
    joints = slice(0, 6)
    assert err[joints].max() < 0.02 < o[k, joints].std(axis=0).min()  # the legs: a tenth of how much they move


def _twins(mirror: str, **task: Any) -> tuple[BipedCommandWalkEnv, BipedCommandWalkEnv]:
    r = {**NO_RANDOMIZATION.model_dump(), "noise": {"joint_pos": 0.01, "imu_gyro": 0.05}, "push": {"per_episode": 1}}
    plain = BipedCommandWalkEnv(task=nominal_task(action=RESIDUAL, randomization=r, **task), episode_duration=SHORT)
    mirrored = BipedCommandWalkEnv(
        task=nominal_task(action={**RESIDUAL, "mirror": mirror}, randomization=r, **task), episode_duration=SHORT
    )
    return plain, mirrored


@pytest.mark.parametrize("half", ["left_swing", "right_swing"])
def test_a_mirrored_env_is_the_plain_env_seen_in_the_mirror(half: str) -> None:
    """Driven with the same robot actions (given through the mirror in the mirrored half-cycle), the mirrored env
    runs the plain env's physics bit for bit, with its reward (the action-rate term on the robot's actions), and shows
    the mirror image of its observation exactly when the clock is in ``half``."""
    plain, mirrored = _twins(half)
    m = mirrored.controller.mirror
    o1, _ = plain.reset(seed=5)
    o2, info = mirrored.reset(seed=5)
    rng = np.random.default_rng(2)
    seen = set()
    for _ in range(plain.max_steps):
        assert info["mirrored"] == in_mirrored_half(half, info["phase"])  # type: ignore[arg-type]
        seen.add(bool(info["mirrored"]))
        np.testing.assert_array_equal(o2, m.observation(o1) if info["mirrored"] else o1)
        a = rng.uniform(-1, 1, 7).astype(np.float32)
        o1, r1, term1, trunc1, info1 = plain.step(a)
        o2, r2, term2, trunc2, info = mirrored.step(m.action(a).astype(np.float32) if info["mirrored"] else a)
        assert (r2, term2, trunc2) == (r1, term1, trunc1)
        np.testing.assert_array_equal(mj(mirrored).data.qpos, mj(plain).data.qpos)
        assert info["reward_action_rate"] == info1["reward_action_rate"]
        if term1 or trunc1:
            break
    assert seen == {True, False}


def test_a_zero_action_is_the_spline_walk_with_or_without_the_mirror() -> None:
    plain, mirrored = _twins("left_swing")
    for env in (plain, mirrored):
        env.reset(seed=1, options={"speed": V0})
    for _ in range(plain.max_steps):
        plain.step(np.zeros(7, np.float32))
        mirrored.step(np.zeros(7, np.float32))
    np.testing.assert_array_equal(mj(mirrored).data.qpos, mj(plain).data.qpos)


@pytest.mark.parametrize(
    ("action", "field"),
    [
        ({"mode": "pure", "bound": [0.3, 0.3, 0.3], "mirror": "left_swing"}, "action.mirror needs action.mode"),
        ({"mode": "residual", "mirror": "both"}, "mirror"),
    ],
)
def test_a_bad_mirror_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], action: dict[str, Any], field: str
) -> None:
    run = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(walk_config(tmp_path, action=action)), "--out", str(run)], capsys)
    assert_one_line_error(code, err, field)
    assert "left_swing" in err or "needs" in err
    assert not run.exists()
