"""The robot core that every task's Gymnasium env stands on: the robot, its physics and servos, the control step,
the fall test, the floor's friction, rendering and the evaluation hook.

A task (the paper's :class:`biped.envs.biped_walk.BipedWalkEnv`, the walking task's
:class:`biped.envs.command_walk.BipedCommandWalkEnv`) is a subclass that adds only what the task is: its action,
observation, reward, reset and termination. No task subclasses another. The batched walking task
(:mod:`biped.envs.walk_batch`) reads its robot, servos and task from one such env.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from biped.control.pid import GainsConfig, load_gains
from biped.envs.randomization import PAPER_FRICTION, FrictionRange
from biped.errors import ConfigError
from biped.robot.config import RobotConfig, load_robot
from biped.robot.mjcf import MOUNTS, Mount
from biped.sim.engines import Physics, check_engine, make_physics
from biped.sim.simulator import Simulator
from biped.terrain.spec import Terrain, parse_terrain

#: Control period of the policy, s (paper: 50 Hz).
CONTROL_DT = 0.02


def control_frame_skip(dt: float) -> int:
    """Physics steps of ``dt`` s per control step of :data:`CONTROL_DT` (at least one)."""
    return max(1, round(CONTROL_DT / dt))


class RobotEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """The biped in its physics, for a task to act on (module docstring).

    ``robot`` (a :class:`RobotConfig`, its dict as a policy stores it, or None for ``configs/robot.yaml``) on the
    ``mount``, over ``terrain`` (:mod:`biped.terrain`; None: the flat floor), on ``engine`` (:mod:`biped.sim.engines`),
    its servos running ``gains`` (None: Table II). A control step is ``frame_skip`` physics steps (None:
    :data:`CONTROL_DT` over the robot's timestep); an episode is truncated after ``episode_duration`` s. A fall is
    the waist height leaving ``healthy_z_range`` (m; None: 0.55 to 1.5 leg lengths), ``|pitch|`` or ``|roll|`` over
    ``max_tilt`` (rad), or a body other than a foot on the floor. The floor friction of an episode is drawn from
    ``friction_range``; ``reset_noise_scale`` is the task's joint-angle noise at reset, rad.

    ``env.substep_hook(sim, q_ref)``, when set, runs after every physics step with the joint targets (evaluation
    records with it); ``env.sim`` is the physics (:class:`~biped.sim.simulator.Simulator` on MuJoCo).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}  # noqa: RUF012

    def __init__(
        self,
        robot: RobotConfig | dict[str, Any] | None = None,
        mount: Mount = "planar",
        frame_skip: int | None = None,
        episode_duration: float = 20.0,
        friction_range: tuple[float, float] | FrictionRange = (PAPER_FRICTION.low, PAPER_FRICTION.high),
        healthy_z_range: tuple[float, float] | None = None,
        max_tilt: float = 1.0,
        reset_noise_scale: float = 0.02,
        gains: GainsConfig | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        terrain: str | Terrain | None = None,
        engine: str = "mujoco",
    ) -> None:
        if mount not in MOUNTS:
            raise ValueError(f"mount must be one of {MOUNTS} (got {mount!r})")
        if frame_skip is not None and frame_skip < 1:
            raise ValueError(f"frame_skip must be >= 1 (got {frame_skip})")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} (got {render_mode!r})")
        # a dict is a robot description stored with a policy (biped.rl.algos); None is configs/robot.yaml
        self.robot = (
            load_robot() if robot is None else RobotConfig.model_validate(robot) if isinstance(robot, dict) else robot
        )
        self.mount: Mount = mount
        #: The ground (``KIND:PARAMS`` or a :class:`~biped.terrain.Terrain`; None: the paper's flat floor).
        self.terrain = parse_terrain(terrain, "terrain")
        #: The physics engine (:mod:`biped.sim.engines`; policies are trained on MuJoCo, ``pybullet`` checks them).
        self.engine = check_engine(engine)
        if self.engine != "mujoco" and render_mode is not None:
            raise ConfigError(f"the {engine} engine runs position-mode policies without rendering (MuJoCo does all)")
        sim, servos = make_physics(
            self.engine, self.robot, (load_gains() if gains is None else gains).arrays(), mount, self.terrain
        )
        self.sim: Physics = sim
        self.servos = servos
        self.frame_skip = control_frame_skip(self.sim.dt) if frame_skip is None else int(frame_skip)
        self.control_dt = self.sim.dt * self.frame_skip
        self.max_steps = round(episode_duration / self.control_dt)
        if self.max_steps < 1:
            raise ValueError(f"episode_duration must cover at least one control step (got {episode_duration})")
        self.friction_range = (
            friction_range if isinstance(friction_range, FrictionRange) else FrictionRange(*friction_range)
        )
        leg = self.robot.leg_length
        self.healthy_z_range = (0.55 * leg, 1.5 * leg) if healthy_z_range is None else tuple(healthy_z_range)
        self.max_tilt = float(max_tilt)
        self.reset_noise_scale = float(reset_noise_scale)
        self.q_lower, self.q_upper = self.robot.joint_lower, self.robot.joint_upper
        self.effort = self.robot.effort_limit
        self.render_mode = render_mode
        self._render_size = render_size
        self._renderer: mujoco.Renderer | None = None

        self._steps = 0  # control steps since reset
        self._x0 = 0.0  # CoM x at reset
        self._x_last = 0.0  # CoM x at the last finite state
        self._vz_prev = 0.0  # CoM vertical velocity at the end of the last control step
        self._q_ref = np.zeros(len(self.q_lower))
        self._last_obs = np.zeros(0, np.float32)
        self.friction = self.sim.friction
        #: Called after every physics step with the simulator and the joint targets (evaluation records with it).
        self.substep_hook: Callable[[Physics, NDArray[np.float64]], None] | None = None

    def is_healthy(self, rpy: NDArray[np.float64] | None = None) -> bool:
        """Upright: waist height within range, small pitch and roll, and only the feet touch the floor."""
        lo, hi = self.healthy_z_range
        return self.sim.fall_reason(lo, hi, self.max_tilt, rpy) is None

    @property
    def q_ref(self) -> NDArray[np.float64]:
        """The joint targets of the last control step, rad."""
        return self._q_ref.copy()

    def _start_episode(self) -> None:
        """Book-keeping of a reset once the robot stands in its start state: the step count, the start position."""
        self._steps = 0
        self._x0 = float(self.sim.com_pos()[0])
        self._x_last = self._x0
        self._vz_prev = float(self.sim.com_vel()[2])

    def _info(self, fell: bool, nonfinite: bool, healthy: bool, finite: bool = True) -> dict[str, Any]:
        """What every task's info holds: ``friction``, ``x_position``, ``distance`` (CoM x since reset, m),
        ``fell``, ``nonfinite``, ``healthy``."""
        if finite:
            self._x_last = float(self.sim.com_pos()[0])
        return {
            "friction": self.friction,
            "x_position": self._x_last,
            "distance": self._x_last - self._x0,
            "fell": fell,
            "nonfinite": nonfinite,
            "healthy": healthy,
        }

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            h, w = self._render_size
            self._renderer = mujoco.Renderer(self.sim.render_model, h, w)
        self._renderer.update_scene(cast(Simulator, self.sim).data, camera="side")  # rendering: MuJoCo only
        frame: NDArray[np.uint8] = self._renderer.render()
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
