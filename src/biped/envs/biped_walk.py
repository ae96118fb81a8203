"""``biped/BipedWalk-v0``: the paper's RL task (§IV-B) on the project's MuJoCo model, a task over the robot core
(:class:`biped.envs.robot_env.RobotEnv`)."""

from __future__ import annotations

from typing import Any, Literal, cast

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from biped.control.pid import GainsConfig
from biped.envs import rewards
from biped.envs.randomization import PAPER_FRICTION, FrictionRange
from biped.envs.robot_env import RobotEnv
from biped.errors import ConfigError
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.mjcf import Mount, set_servo_gains
from biped.sim.engines import check_engine
from biped.sim.simulator import CONTACT_THRESHOLD_N, Simulator
from biped.terrain.spec import Terrain

ActionMode = Literal["position", "torque"]
ACTION_MODES: tuple[ActionMode, ...] = ("position", "torque")

#: Observation layout: (name, size, unit). The env docstring's table is this list written out.
OBS_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("joint_pos", names.N_JOINTS, "rad"),
    ("joint_vel", names.N_JOINTS, "rad/s"),
    ("com_pos", 3, "m"),
    ("foot_contact", 2, "0/1"),
    ("waist_rpy", 3, "rad"),
    ("waist_angvel", 3, "rad/s"),
    ("com_vel", 3, "m/s"),
)
OBS_SIZE = sum(n for _, n, _ in OBS_LAYOUT)


def obs_slices() -> dict[str, slice]:
    """Where each named block lives in the observation vector."""
    out, i = {}, 0
    for name, n, _ in OBS_LAYOUT:
        out[name] = slice(i, i + n)
        i += n
    return out


def standing_pose(knee_bend: float) -> NDArray[np.float64]:
    """Both legs with the knee bent by ``knee_bend`` rad and the feet flat under the hips (waist level)."""
    leg = np.array([-knee_bend / 2, knee_bend, -knee_bend / 2])
    return np.concatenate([leg, leg])


def position_targets(
    action: NDArray[np.float64], q0: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Map a normalized action to joint targets: 0 → the standing pose, −1 → the lower limit, +1 → the upper limit
    (piecewise linear, so every target lies within the joint limits)."""
    a = np.minimum(np.maximum(action, -1.0), 1.0)
    return q0 + a * np.where(a >= 0, hi - q0, q0 - lo)


class BipedWalkEnv(RobotEnv):
    """Walk forward on flat ground with the 6-DoF biped (paper §IV-B, eq. 4, Table III).

    ## Action space
    ``Box(-1, 1, (6,), float32)``, one entry per joint in ``JOINT_NAMES`` order (left hip, knee, ankle, right hip,
    knee, ankle). Held for one control step of ``frame_skip`` physics steps (default: 0.02 s, ``CONTROL_DT``, over
    the robot config's physics timestep), stepped by MuJoCo in one go (:meth:`Simulator.advance`).

    - ``action_mode="position"`` (default): joint targets, 0 = the standing pose, −1/+1 = the lower/upper joint
      limit (piecewise linear), tracked by the paper's PID (Table II) with zero reference velocity, its P and D
      inside MuJoCo's step at the physics rate, its I advanced once per control step
      (:class:`biped.control.servo.JointServos`).
    - ``action_mode="torque"``: the servos' drive command (PWM), ±1 = ± the stall torque (8.9 N·m) at zero speed;
      the motor's back-EMF and current limit shape what reaches the joint (``docs/robot.md``).

    ## Observation space
    ``Box(-inf, inf, (26,), float32)``: the paper's state (joint angles, joint velocities, CoM position, foot
    contacts) plus what the reward needs (waist orientation and angular velocity, CoM velocity).

    | Index | Observation                                                   | Name / frame                   | Unit  |
    |-------|---------------------------------------------------------------|--------------------------------|-------|
    | 0-5   | joint angles                                                  | ``JOINT_NAMES`` order          | rad   |
    | 6-11  | joint angular velocities                                      | ``JOINT_NAMES`` order          | rad/s |
    | 12    | CoM x relative to the midpoint of the two sole points         | world x (forward)              | m     |
    | 13    | CoM y relative to the midpoint of the two sole points         | world y (left)                 | m     |
    | 14    | CoM height above the floor                                    | world z                        | m     |
    | 15-16 | foot contact (left, right): touch force > 1 N                 | 0 or 1                         | -     |
    | 17-19 | waist roll, pitch, yaw (ZYX Euler; + pitch = leaning forward) | world                          | rad   |
    | 20-22 | waist angular velocity (x, y, z)                              | world                          | rad/s |
    | 23-25 | CoM linear velocity (x, y, z)                                 | world                          | m/s   |

    The CoM x/y are relative to the feet so that the observation does not grow with the distance walked. On the
    ``planar`` mount the lateral quantities (13, 17, 19, 20, 22, 24) are identically zero: the boom removes them.

    ## Rewards
    Eq. (4), each term in ``info`` under its key (``biped.envs.rewards.TERM_KEYS``), the reward being their sum:

    - ``reward_forward`` = ``b1·vx`` (CoM forward velocity, m/s)
    - ``reward_lateral`` = ``−b2·vy²``; ``reward_vertical`` = ``−b3·vz²``
    - ``reward_orientation`` = ``−b4·(b5·pitch² + b6·roll² + b7·yaw²)``
    - ``reward_vertical_accel`` = ``−b8·|az|``: Table III's "vertical acceleration" (eq. 4 prints ``|z'|``), with
      az the mean vertical CoM acceleration over the control step, m/s²
    - ``reward_control`` = ``−b9·Σa²`` over the normalized action
    - ``reward_healthy`` = ``healthy_reward`` per step while upright: **not** in the paper, 0 by default

    Defaults are Table III: b1..b9 = 100, 10, 50, 20, 1, 1, 1, 5, 0.005 (keywords ``forward_weight`` ...
    ``control_weight``). On the planar mount the lateral, roll and yaw terms are always 0.

    ## Starting state
    Standing on both flat feet with the knees bent by ``knee_bend`` (0.4 rad), the lowest sole point on the floor,
    plus joint-angle noise U(−``reset_noise_scale``, +``reset_noise_scale``) rad; zero velocity. The floor friction
    is drawn from U(``friction_range``) (paper: 0.5 to 1.0) each episode and reported as ``info["friction"]``.

    ## Terrain
    ``terrain`` (``"slope:5"``, ``"stairs:0.03:0.25"``, ... :mod:`biped.terrain`; default flat) shapes the ground;
    the fall test measures the waist above the ground under it. The observation's CoM height stays world z.

    ## Episode end
    - Truncation after ``episode_duration`` (20 s = 1000 control steps).
    - Termination on a fall: the waist height leaves ``healthy_z_range`` (m), ``|pitch|`` or ``|roll|`` exceeds
      ``max_tilt`` (rad), or any body other than a foot touches the floor (``info["fell"]``).
    - Termination when the physics is no longer finite (NaN/inf state, or MuJoCo's instability warning):
      ``info["nonfinite"]`` is True, the last finite observation is returned and the reward is 0.

    ## Info
    The reward terms, ``friction``, ``distance`` (CoM x travelled since reset, m), ``x_position``, ``fell``,
    ``nonfinite``, ``healthy``.

    ## Evaluation hook
    ``env.unwrapped.substep_hook(sim, q_ref)``, when set, runs after every physics step: ``biped eval`` records
    a full-rate :class:`~biped.sim.trajectory.Trajectory` with it. ``env.unwrapped.sim`` is the
    :class:`~biped.sim.simulator.Simulator` (:class:`~biped.envs.robot_env.RobotEnv`, the robot core).

    ## Arguments
    Every tunable is a keyword of the constructor, reachable through ``gym.make("biped/BipedWalk-v0", **kw)``.
    """

    def __init__(
        self,
        robot: RobotConfig | dict[str, Any] | None = None,
        mount: Mount = "planar",
        action_mode: ActionMode = "position",
        frame_skip: int | None = None,
        episode_duration: float = 20.0,
        forward_weight: float = 100.0,
        lateral_weight: float = 10.0,
        vertical_weight: float = 50.0,
        orientation_weight: float = 20.0,
        pitch_weight: float = 1.0,
        roll_weight: float = 1.0,
        yaw_weight: float = 1.0,
        vertical_accel_weight: float = 5.0,
        control_weight: float = 0.005,
        healthy_reward: float = 0.0,
        friction_range: tuple[float, float] | FrictionRange = (PAPER_FRICTION.low, PAPER_FRICTION.high),
        healthy_z_range: tuple[float, float] | None = None,
        max_tilt: float = 1.0,
        knee_bend: float = 0.4,
        reset_noise_scale: float = 0.02,
        gains: GainsConfig | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        terrain: str | Terrain | None = None,
        engine: str = "mujoco",
    ) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES} (got {action_mode!r})")
        if action_mode == "torque" and check_engine(engine) != "mujoco":
            raise ConfigError(f"the {engine} engine runs position-mode policies without rendering (MuJoCo does all)")
        super().__init__(
            robot=robot,
            mount=mount,
            frame_skip=frame_skip,
            episode_duration=episode_duration,
            friction_range=friction_range,
            healthy_z_range=healthy_z_range,
            max_tilt=max_tilt,
            reset_noise_scale=reset_noise_scale,
            gains=gains,
            render_mode=render_mode,
            render_size=render_size,
            terrain=terrain,
            engine=engine,
        )
        self.action_mode: ActionMode = action_mode
        self.weights = rewards.RewardWeights(
            forward=forward_weight,
            lateral=lateral_weight,
            vertical=vertical_weight,
            orientation=orientation_weight,
            pitch=pitch_weight,
            roll=roll_weight,
            yaw=yaw_weight,
            vertical_accel=vertical_accel_weight,
            control=control_weight,
            healthy=healthy_reward,
        )
        self.q_stand = standing_pose(knee_bend)
        if action_mode == "torque" and isinstance(self.sim, Simulator):
            set_servo_gains(self.sim.model, 0.0, 0.0, 0.0)  # the servos take the action as a torque command

        self.action_space = spaces.Box(-1.0, 1.0, (names.N_JOINTS,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
        self._q_ref = self.q_stand.copy()
        self._last_obs = np.zeros(OBS_SIZE, np.float32)
        self._obs = np.zeros(OBS_SIZE)

    # ------------------------------------------------------------------ task accessors
    def _observation(self, rpy: NDArray[np.float64] | None = None) -> NDArray[np.float32]:
        """The observation table above (``rpy``: the current :meth:`Simulator.waist_rpy`, if known)."""
        sim, obs = self.sim, self._obs
        com = sim.com_pos()
        soles = sim.sole_positions()
        obs[0:6] = sim.joint_pos()
        obs[6:12] = sim.joint_vel()
        obs[12:14] = com[:2] - 0.5 * (soles[0, :2] + soles[1, :2])
        obs[14] = com[2]
        obs[15:17] = sim.foot_forces() > CONTACT_THRESHOLD_N
        obs[17:20] = sim.waist_rpy() if rpy is None else rpy
        obs[20:23] = sim.waist_angvel()
        obs[23:26] = sim.com_vel()
        return obs.astype(np.float32)

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        self.friction = self.friction_range.sample(rng)
        self.sim.set_friction(self.friction)
        noise = rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, names.N_JOINTS)
        q0 = np.clip(self.q_stand + noise, self.q_lower, self.q_upper)
        self.sim.reset(q0)
        self.servos.reset()
        self._start_episode()
        self._q_ref = q0.copy()  # in torque mode, the measured angles after each step
        obs = self._observation()
        self._last_obs = obs
        return obs, self._info(fell=False, nonfinite=False, healthy=True)

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(names.N_JOINTS)
        self._steps += 1
        truncated = self._steps >= self.max_steps
        if not np.isfinite(a).all():
            return self._blown_up()
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        sim = self.sim
        hook = self.substep_hook
        if self.action_mode == "position":
            self._q_ref = position_targets(a, self.q_stand, self.q_lower, self.q_upper)
            q_ref = self._q_ref
            self.servos.track(q_ref, n=self.frame_skip, hook=None if hook is None else lambda s: hook(s, q_ref))
        elif hook is None:
            cast(Simulator, sim).step(a * self.effort, self.frame_skip)  # torque mode: MuJoCo only
            self._q_ref = sim.joint_pos()
        else:
            command = a * self.effort
            for _ in range(self.frame_skip):
                cast(Simulator, sim).step(command)
                self._q_ref = sim.joint_pos()
                hook(sim, self._q_ref)
        rpy = sim.waist_rpy()
        healthy = self.is_healthy(rpy)  # the fall test checks finiteness first
        if not healthy and not sim.is_finite():
            return self._blown_up()
        com_vel = sim.com_vel()
        terms = rewards.reward_terms(self.weights, com_vel, self._vz_prev, rpy, a, self.control_dt, healthy=healthy)
        self._vz_prev = float(com_vel[2])
        reward = rewards.total(terms)
        obs = self._observation(rpy)
        self._last_obs = obs
        info = self._info(fell=not healthy, nonfinite=False, healthy=healthy)
        info.update(terms)
        return obs, reward, not healthy, truncated and healthy, info

    def _blown_up(self) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """End the episode cleanly on a non-finite state: last finite observation, zero reward."""
        info = self._info(fell=False, nonfinite=True, healthy=False, finite=False)
        info.update(dict.fromkeys(rewards.TERM_KEYS, 0.0))
        return self._last_obs.copy(), 0.0, True, False, info
