"""Shared fixtures."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from biped.robot.config import RobotConfig, load_robot


@pytest.fixture(scope="session")
def robot() -> RobotConfig:
    return load_robot()
