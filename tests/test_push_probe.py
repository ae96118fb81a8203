"""``benchmarks/push_probe.py``'s warm start for a wider observation: the shipped policy with zero weights for the
extra inputs acts and values exactly as the shipped policy, whatever those inputs are."""

from __future__ import annotations

from types import ModuleType

import gymnasium as gym
import numpy as np

from biped.paths import MODELS_DIR
from conftest import load_benchmark


def probe() -> ModuleType:
    return load_benchmark("push_probe")


class Wider(gym.Env[np.ndarray, np.ndarray]):
    """Spaces only: the shipped policy's, with two more observation entries."""

    def __init__(self, obs: int, act: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs + 2,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act,), np.float32)


def test_zero_weights_for_extra_inputs_keep_the_policy_exactly() -> None:
    import jax.numpy as jnp
    from sbx import PPO

    src = PPO.load(MODELS_DIR / "walk.zip", device="cpu")
    n_obs, n_act = int(np.prod(src.observation_space.shape or ())), int(np.prod(src.action_space.shape or ()))
    model = PPO("MlpPolicy", Wider(n_obs, n_act), policy_kwargs=src.policy_kwargs, seed=0)
    probe()._copy_weights_padded(model, MODELS_DIR / "walk.zip")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(8, n_obs)).astype(np.float32)
    extra = np.concatenate([obs, 3.0 * rng.normal(size=(8, 2)).astype(np.float32)], axis=1)
    np.testing.assert_allclose(
        model.predict(extra, deterministic=True)[0], src.predict(obs, deterministic=True)[0], atol=1e-6
    )
    v_new = model.policy.vf_state.apply_fn(model.policy.vf_state.params, extra)
    v_src = src.policy.vf_state.apply_fn(src.policy.vf_state.params, obs)
    np.testing.assert_allclose(np.asarray(v_new), np.asarray(v_src), atol=1e-5)
    kernel = model.policy.actor_state.params["params"]["Dense_0"]["kernel"]
    assert kernel.shape[0] == n_obs + 2 and float(jnp.abs(kernel[n_obs:]).max()) == 0.0
