"""Gymnasium environments of the biped, registered on ``import biped`` (only Gymnasium is imported here; the
environment modules themselves, with MuJoCo, load on ``gym.make``).

- ``biped/BipedWalk-v0``: the paper's task (eq. 4 reward, §IV-B), kept as the reproduction;
- ``biped/BipedCommandWalk-v0``: walking at a commanded speed with the hybrid spline + RL controller
  (:mod:`biped.envs.command_walk`). Its keywords carry a ``task`` block; the paper's never do;
- ``biped/BipedPushRecovery-v0``: the walking task with each walk's push tried again and again from the state
  before it (:mod:`biped.envs.push_recovery`), for training; its ``task`` block holds a ``recovery`` block.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

ENV_ID = "biped/BipedWalk-v0"
WALK_ENV_ID = "biped/BipedCommandWalk-v0"
RECOVERY_ENV_ID = "biped/BipedPushRecovery-v0"
ENV_IDS: tuple[str, ...] = (ENV_ID, WALK_ENV_ID, RECOVERY_ENV_ID)
__all__ = ["ENV_ID", "ENV_IDS", "RECOVERY_ENV_ID", "WALK_ENV_ID", "env_id_for", "make_task_env", "register_envs"]


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="biped.envs.biped_walk:BipedWalkEnv")
    if WALK_ENV_ID not in gym.registry:
        gym.register(id=WALK_ENV_ID, entry_point="biped.envs.command_walk:BipedCommandWalkEnv")
    if RECOVERY_ENV_ID not in gym.registry:
        gym.register(id=RECOVERY_ENV_ID, entry_point="biped.envs.push_recovery:PushRecoveryEnv")


def env_id_for(env_kwargs: dict[str, Any]) -> str:
    """The env a set of keywords (a training config's, or a policy zip's) builds: the walking task when they
    carry a ``task`` block (its push-recovery training when that has a ``recovery`` block), else the paper's."""
    if "task" not in env_kwargs:
        return ENV_ID
    task = env_kwargs["task"]
    recovery = task.get("recovery") if isinstance(task, dict) else getattr(task, "recovery", None)
    return WALK_ENV_ID if recovery is None else RECOVERY_ENV_ID


def make_task_env(env_kwargs: dict[str, Any], render_mode: str | None = None) -> gym.Env[Any, Any]:
    """``gym.make`` of the env of :func:`env_id_for` with these keywords."""
    return gym.make(env_id_for(env_kwargs), render_mode=render_mode, **env_kwargs)


register_envs()
