"""Shared fixtures."""

from __future__ import annotations

import os
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from biped.robot.config import RobotConfig, load_robot
from biped.sim.simulator import Simulator


@pytest.fixture(scope="session")
def robot() -> RobotConfig:
    return load_robot()


def mj(env: Any) -> Simulator:
    """The MuJoCo simulator of an env, for the tests that read MuJoCo's own model and data (an env's ``sim`` is
    typed as any engine's :class:`~biped.sim.engines.Physics`)."""
    sim = env.unwrapped.sim
    assert isinstance(sim, Simulator), f"a MuJoCo env was expected (engine {sim.engine})"
    return sim
