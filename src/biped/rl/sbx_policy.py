"""SBX's PPO policy with its per-step calls compiled: what every PPO run of ``backend: sbx`` trains.

SBX's rollout loop asks the policy for a new noise key every step (``reset_noise``: an eager ``jax.random.split``,
about a millisecond of op-by-op dispatch) and then samples with ``predict_all``, a compiled function of the whole
actor and critic train states (optimizer moments included, flattened on every call). Here the split is compiled
and ``predict_all`` takes only the two networks' parameters. Both compute what SBX's do, bit for bit (the same keys,
the same actions, log-probabilities and values: ``tests/test_sbx_policy.py``), in less time per step
(``benchmarks/bench_batch.py`` times the training).
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from sbx.ppo.policies import PPOPolicy as SbxPPOPolicy


@jax.jit
def _split(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    new, noise = jax.random.split(key, 2)
    return new, noise


class PPOPolicy(SbxPPOPolicy):
    """:class:`sbx.ppo.policies.PPOPolicy` with a compiled :meth:`reset_noise` and a :meth:`predict_all` over the
    parameters alone."""

    def build(self, key: jax.Array, lr_schedule: Any, max_grad_norm: float) -> jax.Array:
        key = super().build(key, lr_schedule, max_grad_norm)
        actor_apply, vf_apply = self.actor_state.apply_fn, self.vf_state.apply_fn

        @jax.jit
        def predict_all(
            actor_params: Any, vf_params: Any, observations: jax.Array, key: jax.Array
        ) -> tuple[jax.Array, jax.Array, jax.Array]:
            dist = actor_apply(actor_params, observations)
            actions = dist.sample(seed=key)
            return actions, dist.log_prob(actions), vf_apply(vf_params, observations).flatten()

        self._predict_params = predict_all
        return key

    def reset_noise(self, batch_size: int = 1) -> None:
        self.key, self.noise_key = _split(self.key)

    def predict_all(self, observation: np.ndarray, key: jax.Array) -> Any:
        return self._predict_params(self.actor_state.params, self.vf_state.params, observation, key)
