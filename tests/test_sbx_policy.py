"""The SBX PPO policy with its rollout step compiled computes what SBX's own does, bit for bit."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import jax
import numpy as np
import pytest
from sbx import PPO
from sbx.ppo.policies import PPOPolicy as SbxPPOPolicy

from biped.rl.sbx_policy import PPOPolicy


@pytest.fixture(scope="module")
def model() -> PPO:
    return PPO(
        PPOPolicy,
        gym.make("Pendulum-v1"),
        n_steps=64,
        batch_size=32,
        seed=3,
        device="cpu",
        policy_kwargs={"net_arch": [16, 16]},
    )


def test_keys_and_samples_are_sbx_own(model: PPO) -> None:
    policy = model.policy
    assert isinstance(policy, PPOPolicy)
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    for _ in range(3):
        key = policy.key
        policy.reset_noise()
        expected_key, expected_noise = jax.random.split(key, 2)  # SBX's reset_noise, eagerly
        np.testing.assert_array_equal(jax.random.key_data(policy.key), jax.random.key_data(expected_key))
        np.testing.assert_array_equal(jax.random.key_data(policy.noise_key), jax.random.key_data(expected_noise))
        ours = policy.predict_all(obs, policy.noise_key)
        sbx = SbxPPOPolicy._predict_all(policy.actor_state, policy.vf_state, obs, policy.noise_key)
        for a, b in zip(ours, sbx, strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_a_trained_model_saves_and_loads_with_it(model: PPO, tmp_path: Path) -> None:
    model.learn(128)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(loaded.policy, PPOPolicy)
    obs = np.zeros((2, 3), np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
