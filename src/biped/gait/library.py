"""Reference gaits by commanded speed, sampled at the physics rate, for controllers that walk at a command.

:func:`gait_params_for_speed` turns a speed into spline-gait parameters (the paper's gait with a shorter stride
below its 0.23 m/s; above it, towards a faster gait with a shorter period, lower hips and shorter double support).
:func:`sampled_gait` plans that walk once per process (:func:`biped.gait.generator.make_gait`, about a second) and
keeps the joint references on the physics grid, exactly the samples ``biped walk`` tracks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from biped.gait.generator import make_gait
from biped.gait.params import GaitParams
from biped.robot.config import RobotConfig

#: The slowest reference is this stride (m): a walk in place (``GaitParams`` needs a stride > 0).
MIN_STRIDE = 0.002


@dataclass(frozen=True)
class SampledGait:
    """One planned walk on the physics grid ``t_k = k·dt``, ``k = 0..n``."""

    speed: float  # commanded mean speed while walking, m/s
    params: GaitParams
    dt: float
    q: NDArray[np.float64]  # (n + 1, 6) joint references, rad
    qd: NDArray[np.float64]  # (n + 1, 6) rad/s
    com_x: NDArray[np.float64]  # (n + 1,) planned CoM x, m
    waist_x0: float  # waist x at t = 0 (the walk's initial pose)
    t_start: float  # periodic walking from here ...
    t_stop: float  # ... to here, s

    @property
    def period(self) -> float:
        return self.params.period

    def phase(self, t: float) -> float:
        """Cycle phase in [0, 1) at time ``t``: 0 when the left foot lifts off in the periodic walk (extended
        before the start and after the stop at the same rate, so that the clock never jumps)."""
        return ((t - self.params.start_duration) / self.params.period) % 1.0


def gait_params_for_speed(
    base: GaitParams,
    speed: float,
    fast_speed: float,
    fast_period: float,
    fast_hip_height_ratio: float,
    fast_double_support: float,
    fast_start: float,
) -> GaitParams:
    """Gait parameters for ``speed`` m/s: ``base`` (``configs/gait.yaml``) itself at its own speed, the same gait
    with stride ``speed × period`` below it, and a linear blend towards the fast gait above it."""
    if not (math.isfinite(speed) and 0.0 <= speed <= fast_speed + 1e-9):
        raise ValueError(f"speed must be in [0, {fast_speed}] m/s (got {speed})")
    v0 = base.speed
    if abs(speed - v0) < 1e-12:
        return base
    if speed < v0:
        return base.model_copy(update={"stride_length": max(MIN_STRIDE, speed * base.period)})
    a = (speed - v0) / (fast_speed - v0)
    period = base.period + a * (fast_period - base.period)
    return base.model_copy(
        update={
            "period": period,
            "stride_length": speed * period,
            "hip_height_ratio": base.hip_height_ratio + a * (fast_hip_height_ratio - base.hip_height_ratio),
            "double_support_fraction": base.double_support_fraction
            + a * (fast_double_support - base.double_support_fraction),
            "start_duration": base.start_duration + a * (fast_start - base.start_duration),
        }
    )


def sampled_gait(
    robot: RobotConfig, params: GaitParams, duration: float, speed: float, dt: float | None = None
) -> SampledGait:
    """The walk of ``params`` over ``duration`` s, sampled every ``dt`` s (default: the physics step of ``robot``'s
    MuJoCo model; another engine's step for another engine), cached per process."""
    step = robot.simulation.timestep if dt is None else float(dt)
    return _sampled(robot.model_dump_json(), params.model_dump_json(), float(duration), float(speed), step)


@lru_cache(maxsize=64)
def _sampled(robot_json: str, params_json: str, duration: float, speed: float, dt: float) -> SampledGait:
    robot = RobotConfig.model_validate_json(robot_json)
    params = GaitParams.model_validate_json(params_json)
    gait = make_gait(robot, params, duration)
    t = np.arange(round(duration / dt) + 1, dtype=float) * dt  # the grid of biped.eval.walk.run_walk
    q, qd = gait.reference(t), gait.reference(t, 1)
    com_x = gait.plan.world_state(t).com_x
    first = gait.plan.world_state(0.0)
    t_start, t_stop = gait.walking_window
    for a in (q, qd, com_x):
        a.setflags(write=False)
    return SampledGait(speed, params, dt, q, qd, com_x, float(first.waist_x[0]), t_start, t_stop)
