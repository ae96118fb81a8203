"""The physics engines a walk or an environment can run on, and what they all provide.

``mujoco`` (:mod:`biped.sim.simulator`, the default: every trained policy and every figure not marked otherwise)
and ``pybullet`` (:mod:`biped.sim.bullet`, a second engine for sim-to-sim checks). Tasks read the physics only
through :class:`Physics` and drive the joints only through :class:`Servos`, so a task runs on either unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains
from biped.errors import ConfigError
from biped.robot.config import RobotConfig
from biped.robot.mjcf import Mount
from biped.terrain.spec import Terrain

if TYPE_CHECKING:
    import mujoco

Engine = Literal["mujoco", "pybullet"]
ENGINES: tuple[Engine, ...] = ("mujoco", "pybullet")


class Physics(Protocol):
    """The named accessors every engine's simulator has (:class:`~biped.sim.simulator.Simulator` documents each)."""

    robot: RobotConfig
    mount: Mount
    engine: str

    @property
    def dt(self) -> float: ...
    @property
    def time(self) -> float: ...
    @property
    def total_mass(self) -> float: ...
    @property
    def friction(self) -> float: ...
    def set_friction(self, mu: float) -> None: ...
    def reset(self, q_joints: ArrayLike | None = None, x: float = 0.0, pitch: float = 0.0) -> None: ...
    def joint_pos(self) -> NDArray[np.float64]: ...
    def joint_vel(self) -> NDArray[np.float64]: ...
    def joint_torque(self) -> NDArray[np.float64]: ...
    def waist_pos(self) -> NDArray[np.float64]: ...
    def waist_quat(self) -> NDArray[np.float64]: ...
    def waist_rpy(self) -> NDArray[np.float64]: ...
    def waist_angvel(self) -> NDArray[np.float64]: ...
    def imu(self) -> dict[str, NDArray[np.float64]]: ...
    def com_pos(self) -> NDArray[np.float64]: ...
    def com_vel(self) -> NDArray[np.float64]: ...
    def foot_forces(self) -> NDArray[np.float64]: ...
    def foot_contacts(self) -> NDArray[np.bool_]: ...
    def foot_wrenches(self) -> NDArray[np.float64]: ...
    def sole_positions(self) -> NDArray[np.float64]: ...
    def fall_reason(
        self,
        min_height: float,
        max_height: float = np.inf,
        max_tilt: float = 1.0,
        rpy: NDArray[np.float64] | None = None,
    ) -> str | None: ...
    def is_finite(self) -> bool: ...
    def lowest_foot_point(self) -> float: ...
    def push_waist(self, force_x: float) -> None: ...
    def render_qpos(self) -> NDArray[np.float64]: ...
    @property
    def render_model(self) -> mujoco.MjModel: ...


class Servos(Protocol):
    """The joints' PID of an engine (:class:`~biped.control.servo.JointServos` documents each)."""

    gains: PIDGains

    @property
    def integral(self) -> NDArray[np.float64]: ...

    def set_gains(self, gains: PIDGains) -> None: ...
    def reset(self) -> None: ...
    def track(
        self,
        q_ref: ArrayLike,
        qd_ref: ArrayLike | None = None,
        n: int = 1,
        tau_ff: ArrayLike | None = None,
        hook: Callable[[Any], None] | None = None,
    ) -> None: ...
    def track_each(self, q_refs: NDArray[np.float64], qd_refs: NDArray[np.float64]) -> None: ...


def check_engine(engine: str) -> Engine:
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)} (got {engine!r})")
    return engine


def make_physics(
    engine: str, robot: RobotConfig, gains: PIDGains, mount: Mount = "planar", terrain: Terrain | None = None
) -> tuple[Physics, Servos]:
    """A simulator of ``robot`` on ``engine`` and its servos with ``gains``."""
    if check_engine(engine) == "pybullet":
        from biped.sim.bullet import BulletServos, BulletSimulator

        bullet = BulletSimulator(robot, mount, terrain=terrain)
        return bullet, BulletServos(bullet, gains)
    from biped.control.servo import JointServos
    from biped.sim.simulator import Simulator

    sim = Simulator(robot, mount, terrain=terrain, gains=gains)
    return sim, JointServos(sim, gains)


def physics_timestep(engine: str, robot: RobotConfig) -> float:
    """The physics step of ``engine`` for ``robot``, s (MuJoCo's is the robot config's)."""
    if check_engine(engine) == "pybullet":
        from biped.sim.bullet import TIMESTEP

        return TIMESTEP
    return robot.simulation.timestep
