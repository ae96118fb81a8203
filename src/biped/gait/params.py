"""Gait parameters of the cubic-spline walk (``configs/gait.yaml``) and the phase timing they imply."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field

from biped.configio import StrictModel, load_yaml
from biped.paths import CONFIG_DIR
from biped.robot.config import RobotConfig

DEFAULT_GAIT_FILE = CONFIG_DIR / "gait.yaml"


class GaitParams(StrictModel):
    """One periodic walking gait plus its start and stop. Lengths in m, times in s, angles in rad.

    A gait cycle is two steps. Within a cycle each foot swings once, for ``single_support_time``; the two
    double-support phases together take ``double_support_fraction`` of the cycle.
    """

    stride_length: Annotated[float, Field(gt=0.0, le=1.0)] = 0.30
    """Distance between two touchdowns of the same foot (paper: 0.3 m); one step is half of it."""
    period: Annotated[float, Field(gt=0.0, le=10.0)] = 1.30
    """Gait cycle (paper: 1.3 s)."""
    double_support_fraction: Annotated[float, Field(ge=0.05, le=0.8)] = 0.20
    """Share of the cycle during which both feet are on the ground."""
    step_height: Annotated[float, Field(gt=0.0, le=0.2)] = 0.03
    """Clearance of the swing sole at mid-swing."""
    hip_height_ratio: Annotated[float, Field(gt=0.3, lt=1.0)] = 0.9375
    """Hip axis above the floor while walking, as a share of the robot's straight-leg height
    (``RobotConfig.leg_length``): 0.9375 is 0.60 m on the paper's legs (0.64 m). Stated relative to the legs, the
    gait follows a changed robot; :meth:`hip_height` gives it in metres."""
    waist_pitch: Annotated[float, Field(ge=-0.5, le=0.5)] = 0.0
    """Commanded waist pitch (+ = nose down); it is passive and held by the stance hip."""
    zmp_offset: Annotated[float, Field(ge=-0.05, le=0.1)] = 0.0
    """Planned ZMP ahead of the stance ankle during single support."""
    start_duration: Annotated[float, Field(ge=0.2, le=10.0)] = 1.0
    """Standing double support before the first lift-off, in which the CoM accelerates."""
    stop_duration: Annotated[float, Field(ge=0.2, le=10.0)] = 1.0
    """Double support after the last touchdown, in which the CoM comes to rest."""
    keyframe_interval: Annotated[float, Field(gt=0.001, le=0.2)] = 0.025
    """Largest spacing of the joint keyframes (each phase is split evenly, phase boundaries are keyframes)."""
    knee: Literal["forward", "backward"] = "forward"
    """IK knee branch."""

    def hip_height(self, robot: RobotConfig) -> float:
        """The hip axis above the floor while walking on ``robot``, m."""
        return self.hip_height_ratio * robot.leg_length

    @property
    def step_time(self) -> float:
        """Half a cycle: lift-off of one foot to lift-off of the other, s."""
        return self.period / 2.0

    @property
    def double_support_time(self) -> float:
        """One double-support phase, s."""
        return self.period * self.double_support_fraction / 2.0

    @property
    def single_support_time(self) -> float:
        """One swing, s."""
        return self.step_time - self.double_support_time

    @property
    def speed(self) -> float:
        """Commanded mean forward speed, m/s."""
        return self.stride_length / self.period


def load_gait(path: str | Path | None = None) -> GaitParams:
    """Load gait parameters; ``None`` gives the defaults (``configs/gait.yaml``)."""
    return load_yaml(GaitParams, DEFAULT_GAIT_FILE if path is None else path)
