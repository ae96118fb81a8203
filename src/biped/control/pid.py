"""Per-joint PID (paper eq. 3) with anti-windup and torque saturation, and the Table II gains (``configs/pid.yaml``).

The robot runs this PID inside MuJoCo's step (:mod:`biped.control.servo`); :class:`PIDController` is the same law
written out in Python, one torque per physics step: the reference the servo is tested and benchmarked against.

``u = kp·e + ki·∫e dt + kd·ė`` with ``e = q_ref - q``. The derivative term uses ``ė = q̇_ref - q̇``: the reference
velocity comes analytically from the spline and the joint velocity from the simulator (an encoder-rate estimate on a
real robot), so there is no numerical differentiation, no derivative kick on reference steps and no filter lag.
Anti-windup is MuJoCo's servo's: a clamp of the integral's own contribution to the torque limit, the integral
updated before the output. Output is clipped to the actuator limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from biped.configio import StrictModel, load_yaml
from biped.paths import CONFIG_DIR
from biped.robot.names import JOINT_KINDS

Gain = Annotated[float, Field(ge=0.0)]
DEFAULT_GAINS_FILE = CONFIG_DIR / "pid.yaml"


class JointGains(StrictModel):
    kp: Gain  # N·m/rad
    ki: Gain  # N·m/(rad·s)
    kd: Gain  # N·m·s/rad


class GainsConfig(StrictModel):
    """Gains per joint kind, the same on both legs (paper Table II)."""

    hip: JointGains
    knee: JointGains
    ankle: JointGains

    def arrays(self) -> PIDGains:
        """Per-joint arrays in :data:`biped.robot.names.JOINT_NAMES` order."""
        rows = [getattr(self, k) for _ in range(2) for k in JOINT_KINDS]
        return PIDGains(
            kp=np.array([g.kp for g in rows]), ki=np.array([g.ki for g in rows]), kd=np.array([g.kd for g in rows])
        )


def load_gains(path: str | Path | None = None) -> GainsConfig:
    """Load gains; ``None`` gives the paper's Table II (``configs/pid.yaml``)."""
    return load_yaml(GainsConfig, DEFAULT_GAINS_FILE if path is None else path)


@dataclass(frozen=True)
class PIDGains:
    """Per-joint gain arrays, shape ``(N_JOINTS,)``."""

    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    kd: NDArray[np.float64]

    def integral_limit(self, torque_limit: ArrayLike) -> NDArray[np.float64]:
        """The anti-windup clamp of the error integral: the integral alone may never demand more than
        ``torque_limit`` (0 where ``ki`` is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.ki > 0, np.asarray(torque_limit, dtype=float) / self.ki, 0.0)


class PIDController:
    """Vector PID over all joints. Call once per physics step of length ``dt``."""

    def __init__(self, gains: PIDGains, torque_limit: ArrayLike, dt: float) -> None:
        if dt <= 0:
            raise ValueError(f"dt must be > 0 (got {dt})")
        self.gains = gains
        self.torque_limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), gains.kp.shape).copy()
        self.dt = dt
        self.integral = np.zeros_like(gains.kp)

    def reset(self) -> None:
        self.integral[:] = 0.0

    def set_gains(self, gains: PIDGains) -> None:
        """Swap gains live (as the paper's RQT tuning does); the integral state is kept."""
        self.gains = gains

    def __call__(
        self,
        q_ref: ArrayLike,
        q: ArrayLike,
        qd_ref: ArrayLike,
        qd: ArrayLike,
        tau_ff: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Torque command for one physics step."""
        g = self.gains
        e = np.asarray(q_ref, dtype=float) - np.asarray(q, dtype=float)
        ed = np.asarray(qd_ref, dtype=float) - np.asarray(qd, dtype=float)
        u_pd = g.kp * e + g.kd * ed
        if tau_ff is not None:
            u_pd = u_pd + np.asarray(tau_ff, dtype=float)
        lim = self.torque_limit
        # Anti-windup as MuJoCo's servo (biped.robot.mjcf): the integral is clamped so that its own torque never
        # exceeds the limit; it is updated before the output is computed (the dcmotor's ``actearly``).
        i_max = g.integral_limit(lim)
        self.integral = np.clip(self.integral + e * self.dt, -i_max, i_max)
        return np.clip(u_pd + g.ki * self.integral, -lim, lim)
