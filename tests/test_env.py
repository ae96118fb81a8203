"""The RL environment: checkers, the reward of eq. (4), seeding, friction randomization, episode ends."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import biped  # noqa: F401  (registers the environments)
from biped.envs import ENV_ID, ENV_IDS, RECOVERY_ENV_ID, WALK_ENV_ID
from biped.envs.biped_walk import ACTION_MODES, OBS_SIZE, BipedWalkEnv, obs_slices, position_targets
from biped.envs.randomization import FrictionRange, parse_friction
from biped.envs.rewards import TERM_KEYS
from biped.errors import ConfigError
from biped.robot.mjcf import MOUNTS, servo_ctrl_slices
from conftest import mj

SL = obs_slices()


def make(**kw: Any) -> BipedWalkEnv:
    env = gym.make(ENV_ID, **kw).unwrapped
    assert isinstance(env, BipedWalkEnv)
    return env


def random_actions(n: int, seed: int = 0, scale: float = 0.5) -> np.ndarray:
    return (scale * np.random.default_rng(seed).uniform(-1, 1, (n, 6))).astype(np.float32)


@pytest.mark.parametrize(("mount", "mode"), [("planar", "position"), ("planar", "torque"), ("free", "position")])
def test_passes_gymnasium_and_sb3_checkers(mount: str, mode: str) -> None:
    env = make(mount=mount, action_mode=mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)  # any checker complaint fails the test
        warnings.filterwarnings("ignore", message=".*render_mode.*")  # we do not ask for a render mode here
        # unbounded observations, as in Gymnasium's own MuJoCo envs
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is.*infinity.*")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


# the paper's keywords; the walking task and its push-recovery training have their own tests
@pytest.mark.parametrize(
    "env_id", [e for e in gym.registry if e.startswith("biped/") and e not in (WALK_ENV_ID, RECOVERY_ENV_ID)]
)
@pytest.mark.parametrize("mount", MOUNTS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_every_registered_env_makes_steps_and_stays_finite(env_id: str, mount: str, mode: str) -> None:
    env = gym.make(env_id, mount=mount, action_mode=mode)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (OBS_SIZE,) == env.observation_space.shape
    assert obs.dtype == np.float32
    assert env.action_space.shape == (6,)
    for a in random_actions(30, seed=1):
        obs, reward, terminated, truncated, _ = env.step(a)
        assert obs.shape == (OBS_SIZE,)
        assert np.isfinite(obs).all() and np.isfinite(float(reward))
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()


def test_registered_ids() -> None:
    assert set(ENV_IDS) <= set(gym.registry)
    assert ENV_ID == "biped/BipedWalk-v0"


def test_timing_matches_the_paper() -> None:
    env = make()
    assert env.control_dt == pytest.approx(0.02) == env.robot.simulation.timestep * env.frame_skip
    assert env.max_steps == 1000  # 20 s episodes


@pytest.mark.parametrize("mount", MOUNTS)
def test_reward_is_exactly_the_sum_of_its_terms(mount: str) -> None:
    env = make(mount=mount, healthy_reward=0.3)
    env.reset(seed=0)
    n = 0
    for a in random_actions(200, seed=2, scale=0.3):
        _, reward, terminated, truncated, info = env.step(a)
        terms = [info[k] for k in TERM_KEYS]
        assert reward == sum(terms)
        n += 1
        if terminated or truncated:
            env.reset()
    assert n == 200


def test_reward_terms_follow_eq4_with_table3_weights() -> None:
    env = make()
    obs0, _ = env.reset(seed=5)
    a = np.array([0.2, -0.1, 0.3, -0.2, 0.1, 0.05], dtype=np.float32)
    obs, _, _, _, info = env.step(a)
    v = obs[SL["com_vel"]].astype(float)
    roll, pitch, yaw = obs[SL["waist_rpy"]].astype(float)
    vz_prev = float(obs0[SL["com_vel"]][2])
    assert info["reward_forward"] == pytest.approx(100.0 * v[0], rel=1e-5, abs=1e-5)
    assert info["reward_lateral"] == pytest.approx(-10.0 * v[1] ** 2, rel=1e-5, abs=1e-5)
    assert info["reward_vertical"] == pytest.approx(-50.0 * v[2] ** 2, rel=1e-5, abs=1e-5)
    assert info["reward_orientation"] == pytest.approx(-20.0 * (pitch**2 + roll**2 + yaw**2), rel=1e-5, abs=1e-5)
    assert info["reward_vertical_accel"] == pytest.approx(-5.0 * abs(v[2] - vz_prev) / 0.02, rel=1e-4, abs=1e-4)
    assert info["reward_control"] == pytest.approx(-0.005 * float(np.sum(a.astype(float) ** 2)))
    assert info["reward_healthy"] == 0.0  # not in the paper: off by default
    # on the planar mount the boom removes lateral motion, roll and yaw
    assert info["reward_lateral"] == 0.0
    assert obs[SL["waist_rpy"]][0] == 0.0 and obs[SL["waist_rpy"]][2] == 0.0


def test_every_weight_is_a_keyword() -> None:
    a = random_actions(5, seed=4)
    base, scaled = (
        make(),
        make(
            forward_weight=200.0,
            lateral_weight=20.0,
            vertical_weight=100.0,
            orientation_weight=40.0,
            vertical_accel_weight=10.0,
            control_weight=0.01,
        ),
    )
    base.reset(seed=1)
    scaled.reset(seed=1)
    for act in a:
        _, _, _, _, i1 = base.step(act)
        _, _, _, _, i2 = scaled.step(act)
        for k in TERM_KEYS:
            assert i2[k] == pytest.approx(2.0 * i1[k], rel=1e-9, abs=1e-12)
    pitch_only = make(pitch_weight=0.0)
    pitch_only.reset(seed=1)
    _, _, _, _, info = pitch_only.step(a[0])
    assert info["reward_orientation"] == 0.0  # planar: pitch is the only orientation error


def test_seeding_makes_episodes_reproducible() -> None:
    acts = random_actions(60, seed=7)

    def rollout(seed: int) -> tuple[np.ndarray, list[float], float]:
        env = make()
        obs, info = env.reset(seed=seed)
        out, rews = [obs], []
        for a in acts:
            obs, r, term, trunc, _ = env.step(a)
            out.append(obs)
            rews.append(r)
            if term or trunc:
                break
        return np.array(out), rews, info["friction"]

    o1, r1, f1 = rollout(11)
    o2, r2, f2 = rollout(11)
    o3, _, f3 = rollout(12)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2 and f1 == f2
    assert f3 != f1 and not np.array_equal(o1[0], o3[0])


def test_friction_is_drawn_in_range_and_applied_to_the_model() -> None:
    env = make()
    draws = []
    for seed in range(25):
        _, info = env.reset(seed=seed)
        mu = info["friction"]
        assert 0.5 <= mu <= 1.0
        assert mj(env).model.geom_friction[mj(env).floor_id, 0] == mu
        draws.append(mu)
        env.step(np.zeros(6, np.float32))
        d = mj(env).data
        assert d.ncon > 0  # the contacts of the feet take the floor's friction
        assert all(d.contact[i].friction[0] == pytest.approx(mu) for i in range(d.ncon))
    assert np.ptp(draws) > 0.2  # really randomized
    fixed = make(friction_range=(0.7, 0.7))
    assert fixed.reset(seed=0)[1]["friction"] == 0.7


def test_friction_range_parsing() -> None:
    assert parse_friction("0.6:0.9") == FrictionRange(0.6, 0.9)
    assert parse_friction("0.8") == FrictionRange(0.8, 0.8)
    for bad in ("0.9:0.6", "a:b", "0:1", "1:2:3", "nan:1"):
        with pytest.raises(ConfigError, match="friction"):
            parse_friction(bad)


def test_non_finite_physics_ends_the_episode_cleanly() -> None:
    env = make()
    env.reset(seed=0)
    mj(env).data.qvel[:] = np.nan
    obs, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))
    assert terminated and not truncated
    assert info["nonfinite"] and reward == 0.0
    assert np.isfinite(obs).all()
    assert all(info[k] == 0.0 for k in TERM_KEYS)
    # a NaN action is refused the same way, and the env keeps working after a reset
    env.reset(seed=1)
    _, _, terminated, _, info = env.step(np.full(6, np.nan, np.float32))
    assert terminated and info["nonfinite"]
    obs, _ = env.reset(seed=2)
    _, _, terminated, _, info = env.step(np.zeros(6, np.float32))
    assert not terminated and not info["nonfinite"]


def test_standing_holds_and_a_collapse_is_a_fall() -> None:
    env = make()
    env.reset(seed=0)
    for _ in range(100):  # 2 s of the standing targets (action 0) under the paper's PID
        _, _, terminated, _, info = env.step(np.zeros(6, np.float32))
        assert not terminated
    assert info["healthy"]
    limp = make(action_mode="torque")  # zero torque: the robot folds and falls
    limp.reset(seed=0)
    steps = 0
    terminated = False
    while not terminated and steps < 200:
        _, _, terminated, _, info = limp.step(np.zeros(6, np.float32))
        steps += 1
    assert terminated and info["fell"] and not info["nonfinite"] and steps < 100


def test_truncation_after_episode_duration() -> None:
    env = make(episode_duration=0.2)
    env.reset(seed=0)
    for i in range(10):
        _, _, terminated, truncated, _ = env.step(np.zeros(6, np.float32))
        assert not terminated
        assert truncated == (i == 9)


def test_position_actions_map_into_the_joint_limits() -> None:
    env = make()
    lo, hi, q0 = env.q_lower, env.q_upper, env.q_stand
    np.testing.assert_allclose(position_targets(np.zeros(6), q0, lo, hi), q0)
    np.testing.assert_allclose(position_targets(np.ones(6), q0, lo, hi), hi)
    np.testing.assert_allclose(position_targets(-np.ones(6), q0, lo, hi), lo)
    grid = np.linspace(-1.5, 1.5, 31)[:, None] * np.ones(6)
    targets = np.array([position_targets(a, q0, lo, hi) for a in grid])
    assert (targets >= lo - 1e-12).all() and (targets <= hi + 1e-12).all()
    assert (np.diff(targets, axis=0) >= 0).all()  # monotone


def test_torque_actions_scale_to_the_actuator_limits() -> None:
    env = make(action_mode="torque")
    env.reset(seed=0)
    env.step(np.ones(6, np.float32))
    np.testing.assert_allclose(mj(env).data.ctrl[servo_ctrl_slices(mj(env).model)[2]], env.robot.effort_limit)


def test_observation_layout_is_documented() -> None:
    assert OBS_SIZE == 26
    assert SL["joint_pos"] == slice(0, 6) and SL["com_vel"] == slice(23, 26)
    doc = BipedWalkEnv.__doc__ or ""
    for idx in ("0-5", "6-11", "12", "13", "14", "15-16", "17-19", "20-22", "23-25"):
        assert f"| {idx} " in doc


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="mount"):
        make(mount="wall")
    with pytest.raises(ValueError, match="action_mode"):
        make(action_mode="velocity")
    with pytest.raises(ConfigError, match="friction"):
        make(friction_range=(1.0, 0.5))


def test_render_rgb_array() -> None:
    env = make(render_mode="rgb_array", render_size=(48, 64))
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()
