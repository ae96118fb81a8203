"""The imitation warm start of a pure walking policy (``warm_start`` of a training config).

A pure policy's action is the servos' joint targets, with nothing planned under it; the reference gait is what its
reward imitates (``reward.imitation``). From random weights PPO has to find the whole gait through its exploration
noise, and it did not (docs/pure.md). So, before PPO, the run learns the reference by regression, as
motion-imitation work starts from its clip:

1. :func:`collect`: the batched envs (the run's own, with its randomization and pushes) replay the reference for
   ``steps`` env steps (:meth:`~biped.envs.walk_batch.BatchedCommandWalk.reference_action`: the targets that make
   the servos follow it), each replayed action with Gaussian noise (DART: the states a noisy policy visits,
   labelled with what the reference does there). Every observation is kept with the replayed action and with the
   discounted return that followed it.
2. :func:`fit`: the actor's mean is fitted to the replayed actions and the critic to the returns (Adam, minibatch
   MSE), so that PPO starts from a walking policy and a critic that already values it.

PPO then trains feedback on top: what to do when the state is not the reference's (pushes, other masses, friction,
the fast gait that the replayed targets do not reach). The run's env steps are the warm start's plus PPO's; both
are fixed by the config, so a seed gives one policy.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.envs.walk_batch import BatchedCommandWalk
from biped.rl.config import WarmStartConfig

#: Steps at the end of each env's collection whose returns are cut short by the end of the data: not used to fit
#: the critic (``1 / (1 - gamma)`` is 100 control steps at gamma 0.99).
RETURN_HORIZON = 300


@dataclass(frozen=True)
class Demonstrations:
    """What :func:`collect` keeps, one row per env step."""

    obs: NDArray[np.float32]  # (M, obs)
    actions: NDArray[np.float32]  # (M, 6): the replayed (noise-free) reference action
    returns: NDArray[np.float32]  # (M,): discounted return from that step
    value_mask: NDArray[np.bool_]  # (M,): the return is complete enough to fit the critic on
    falls: int  # episodes that fell while replaying (noise, pushes)
    episodes: int  # episodes that ended


def collect(env: BatchedCommandWalk, cfg: WarmStartConfig, gamma: float, seed: int) -> Demonstrations:
    """Replay the reference in ``env`` for ``cfg.steps`` env steps (rounded up to the envs) with noisy actions."""
    n = env.num_envs
    t_max = -(-cfg.steps // n)
    rng = np.random.default_rng(seed)
    obs_dim = env.observation_space.shape[0]  # type: ignore[index]
    obs_buf = np.zeros((t_max, n, obs_dim), np.float32)
    act_buf = np.zeros((t_max, n, env.n_act), np.float32)
    rew_buf = np.zeros((t_max, n))
    done_buf = np.zeros((t_max, n), dtype=bool)
    obs = np.asarray(env.reset())
    falls = episodes = 0
    for t in range(t_max):
        a_ref = env.reference_action()
        obs_buf[t], act_buf[t] = obs, a_ref
        a = np.clip(a_ref + rng.normal(0.0, cfg.noise, a_ref.shape), -1.0, 1.0) if cfg.noise > 0 else a_ref
        step = env.step(a.astype(np.float32))
        obs, rew_buf[t], done_buf[t] = np.asarray(step[0]), step[1], step[2]
        for info, d in zip(step[3], done_buf[t], strict=True):
            if d:
                episodes += 1
                falls += bool(info["fell"])
    returns = np.zeros((t_max, n))
    g = np.zeros(n)
    for t in range(t_max - 1, -1, -1):  # a truncated episode's return is cut there too (a warm start's estimate)
        g = rew_buf[t] + gamma * g * ~done_buf[t]
        returns[t] = g
    mask = np.zeros((t_max, n), dtype=bool)
    mask[: max(t_max - RETURN_HORIZON, 1)] = True
    return Demonstrations(
        obs_buf.reshape(-1, obs_dim),
        act_buf.reshape(-1, env.n_act),
        returns.reshape(-1).astype(np.float32),
        mask.reshape(-1),
        falls,
        episodes,
    )


def fit(model: Any, demos: Demonstrations, cfg: WarmStartConfig, seed: int) -> dict[str, float]:
    """Fit the SBX PPO ``model``'s actor mean to the replayed actions and its critic to the returns, in place.
    Returns the mean squared errors before and after."""
    import jax
    import jax.numpy as jnp
    import optax

    policy = model.policy
    actor, critic = policy.actor_state, policy.vf_state
    obs, act = jnp.asarray(demos.obs), jnp.asarray(demos.actions)
    ret = jnp.asarray(demos.returns)
    vmask = jnp.asarray(demos.value_mask, dtype=jnp.float32)

    def actor_loss(p: Any, o: Any, a: Any) -> Any:
        return jnp.mean((actor.apply_fn(p, o).mean() - a) ** 2)

    def critic_loss(p: Any, o: Any, r: Any, m: Any) -> Any:
        v = critic.apply_fn(p, o).reshape(-1)
        return jnp.sum(m * (v - r) ** 2) / jnp.maximum(jnp.sum(m), 1.0)

    opt = optax.adam(cfg.learning_rate)

    @jax.jit
    def update(pa: Any, sa: Any, pv: Any, sv: Any, o: Any, a: Any, r: Any, m: Any) -> tuple[Any, Any, Any, Any]:
        ga = jax.grad(actor_loss)(pa, o, a)
        ua, sa = opt.update(ga, sa, pa)
        gv = jax.grad(critic_loss)(pv, o, r, m)
        uv, sv = opt.update(gv, sv, pv)
        return optax.apply_updates(pa, ua), sa, optax.apply_updates(pv, uv), sv

    def losses(pa: Any, pv: Any) -> tuple[float, float]:
        return float(actor_loss(pa, obs, act)), float(critic_loss(pv, obs, ret, vmask))

    pa, pv = actor.params, critic.params
    before = losses(pa, pv)
    sa, sv = opt.init(pa), opt.init(pv)
    rng = np.random.default_rng(seed)
    m, b = len(demos.obs), min(cfg.batch_size, len(demos.obs))
    for _ in range(cfg.epochs):
        order = rng.permutation(m)
        for k in range(0, m - b + 1, b):
            i = jnp.asarray(order[k : k + b])
            pa, sa, pv, sv = update(pa, sa, pv, sv, obs[i], act[i], ret[i], vmask[i])
    policy.actor_state, policy.vf_state = actor.replace(params=pa), critic.replace(params=pv)
    after = losses(pa, pv)
    return {
        "actor_mse_before": before[0],
        "actor_mse_after": after[0],
        "critic_mse_before": before[1],
        "critic_mse_after": after[1],
    }


def warm_start(model: Any, env: BatchedCommandWalk, cfg: WarmStartConfig, gamma: float, seed: int) -> dict[str, Any]:
    """:func:`collect` then :func:`fit`; the summary written to the run's ``warm_start.json``."""
    t0 = time.perf_counter()
    demos = collect(env, cfg, gamma, seed)
    t1 = time.perf_counter()
    report: dict[str, Any] = {
        "env_steps": len(demos.obs),
        "episodes_ended": demos.episodes,
        "episodes_fell": demos.falls,
        "collect_s": round(t1 - t0, 1),
    }
    report.update({k: round(v, 6) for k, v in fit(model, demos, cfg, seed).items()})
    report["fit_s"] = round(time.perf_counter() - t1, 1)
    return report


__all__ = ["Demonstrations", "collect", "fit", "warm_start"]
