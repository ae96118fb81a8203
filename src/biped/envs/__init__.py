"""Gymnasium environments of the biped, registered on ``import biped`` (only Gymnasium is imported here; the
environment module itself, with MuJoCo, loads on ``gym.make``)."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "biped/BipedWalk-v0"
ENV_IDS: tuple[str, ...] = (ENV_ID,)
__all__ = ["ENV_ID", "ENV_IDS", "register_envs"]


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="biped.envs.biped_walk:BipedWalkEnv")


register_envs()
