"""``biped/BipedCommandWalk-v0``: walk at a commanded speed, the hybrid spline + RL controller of the paper's §VI.

A task over the robot core (:class:`biped.envs.robot_env.RobotEnv`) beside the paper's
(:class:`biped.envs.biped_walk.BipedWalkEnv`): the same robot, servos, fall test and rendering, another command,
action, observation and reward (``docs/rl.md``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from biped.control.hybrid import SENSOR_BLOCKS, HybridController, Readings, joint_bounds
from biped.control.pid import GainsConfig
from biped.envs.perturbations import (
    Incline,
    Level,
    MassScaler,
    MotorStrength,
    NominalOnly,
    Push,
    PushApplier,
    draw_pushes,
)
from biped.envs.randomization import PAPER_FRICTION, FrictionRange
from biped.envs.robot_env import RobotEnv
from biped.envs.walk_config import WalkTaskConfig, as_task
from biped.envs.walk_rewards import WALK_TERM_KEYS, eq4_weights, walk_terms, walk_total
from biped.errors import ConfigError
from biped.gait.library import SampledGait, gait_params_for_speed, sampled_gait
from biped.gait.params import GaitParams, load_gait
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.mjcf import Mount
from biped.sim.simulator import CONTACT_THRESHOLD_N, Simulator
from biped.terrain.spec import Terrain

#: Last push start before the reference walk's stop, s (a push during the stop tests the stop, not the walk).
PUSH_MARGIN = 1.0


@dataclass(frozen=True)
class EpisodeDraw:
    """One episode's command and randomization (:meth:`BipedCommandWalkEnv.draw_episode`)."""

    command: float  # m/s
    friction: float
    mass_scale: NDArray[np.float64]  # per link (LINK_NAMES order)
    motor_strength: NDArray[np.float64]  # per joint
    payload_kg: float
    incline_deg: float
    latency_steps: int  # physics steps the previous action is held into a control step
    pushes: tuple[Push, ...]

    def report(self, dt: float) -> dict[str, Any]:
        """The draws as ``info["randomization"]`` reports them."""
        return {
            "command_mps": self.command,
            "friction": self.friction,
            "mass_scale": self.mass_scale.tolist(),
            "payload_kg": self.payload_kg,
            "incline_deg": self.incline_deg,
            "motor_strength": self.motor_strength.tolist(),
            "latency_s": self.latency_steps * dt,
            "pushes": [(p.t0, p.impulse) for p in self.pushes],
        }


def command_levels(low: float, high: float, levels: int, default: float) -> tuple[float, ...]:
    """The commanded speeds of training: ``levels`` evenly spaced in ``[low, high]``, with the level nearest the
    reference gait's own speed moved onto it (so that its reference is exactly ``configs/gait.yaml``'s)."""
    if levels == 1 or high == low:
        return (low,)
    grid = np.linspace(low, high, levels)
    if low <= default <= high:
        grid[int(np.argmin(np.abs(grid - default)))] = default
    return tuple(float(v) for v in grid)


def reference_gait(
    robot: RobotConfig,
    task: WalkTaskConfig,
    speed: float,
    duration: float,
    base: GaitParams | None = None,
    dt: float | None = None,
) -> SampledGait:
    """The walking task's reference walk at ``speed`` m/s over ``duration`` s: ``base`` (default
    ``configs/gait.yaml``) blended towards the task's fast gait (:func:`gait_params_for_speed`), sampled at the
    physics rate (``dt``, default MuJoCo's for ``robot``)."""
    f = task.fast_gait
    params = gait_params_for_speed(
        load_gait() if base is None else base,
        speed,
        f.speed,
        f.period_on(robot.leg_length),
        f.hip_height_ratio,
        f.double_support_fraction,
        f.start_duration,
    )
    return sampled_gait(robot, params, duration, speed, dt)


class BipedCommandWalkEnv(RobotEnv):
    """Walk forward at a commanded speed for ``episode_duration`` s (``task``: :class:`WalkTaskConfig`).

    ## Reference gait
    Per episode a speed is drawn from :func:`command_levels` (0 = walking in place; the default 0.23 m/s is
    ``configs/gait.yaml``'s gait exactly) and its spline walk is planned for the episode (start, periodic walk,
    stop; :mod:`biped.gait.library`).

    ## Action space
    ``Box(-1, 1, (6,))``. ``action.mode = residual`` (default): joint offsets ``a·bound`` added to the reference
    gait's angles at every physics step, the reference's velocity as ``q̇_ref``, tracked by the Table II PID at the
    physics rate: with ``a = 0`` the env runs ``biped walk`` exactly. ``pure``: joint angles ``q_home + a·bound``
    (``q_home`` the spline walk's standing pose, clipped to the limits) with zero reference velocity, no gait.
    A new action reaches the servos after the episode's latency (0 to one control step).

    ## Observation space
    The blocks of ``task.observation`` in order (:data:`ACTOR_OBSERVATIONS`, sensors and controller state only,
    scaled by :data:`OBS_SCALE`, with the configured sensor noise). No world-frame CoM quantity is observed.

    ## Rewards
    :mod:`biped.envs.walk_rewards`, each term in ``info``.

    ## Randomization
    Per episode, inside the configured ranges and reported in ``info``: floor friction, each link's mass scale, a
    payload on the waist, each servo's strength, the floor's incline (gravity tilted, :class:`Incline`; the IMU's
    orientation is referred to gravity), the latency, and the pushes (times and impulses); sensor noise every step.

    ## Episode end
    A fall (the robot core's test) or a non-finite state terminates, ``episode_duration`` truncates.
    """

    def __init__(
        self,
        robot: RobotConfig | dict[str, Any] | None = None,
        mount: Mount = "planar",
        task: WalkTaskConfig | dict[str, Any] | None = None,
        friction_range: tuple[float, float] | FrictionRange = (PAPER_FRICTION.low, PAPER_FRICTION.high),
        episode_duration: float = 20.0,
        gait: GaitParams | dict[str, Any] | None = None,
        gains: GainsConfig | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        terrain: str | Terrain | None = None,
        engine: str = "mujoco",
    ) -> None:
        self.task = as_task(task)
        w = self.task.reward
        super().__init__(
            robot=robot,
            mount=mount,
            episode_duration=episode_duration,
            friction_range=friction_range,
            reset_noise_scale=self.task.reset_noise,
            gains=gains,
            render_mode=render_mode,
            render_size=render_size,
            terrain=terrain,
            engine=engine,
        )
        self.weights = eq4_weights(w)  # eq. (4)'s penalties as the walking reward weighs them
        self.episode_duration = float(episode_duration)
        self.gait_base = load_gait() if gait is None else gait if isinstance(gait, GaitParams) else GaitParams(**gait)
        c = self.task.command
        self.speeds = command_levels(c.low, c.high, c.levels, self.gait_base.speed)
        bound = joint_bounds(self.task.action)
        span = self.q_upper - self.q_lower
        if np.any(bound > span):
            j = int(np.argmax(bound > span))
            raise ValueError(
                f"action.bound of {names.JOINT_NAMES[j]} = {bound[j]} rad exceeds its joint range {span[j]:.3f} rad"
            )
        self.masses: MassScaler | NominalOnly
        self.motors: MotorStrength | NominalOnly
        self.incline: Incline | Level
        if isinstance(self.sim, Simulator):
            self.masses, self.motors = MassScaler(self.sim.model, self.sim.data), MotorStrength(self.sim.model)
            self.incline = Incline(self.sim.model)
        else:
            self.masses = NominalOnly("link-mass", len(names.LINK_NAMES), self.engine)
            self.motors = NominalOnly("motor-strength", names.N_JOINTS, self.engine)
            self.incline = Level(self.engine)
            r = self.task.randomization
            if r.payload.high > 0 or r.incline.low != 0 or r.incline.high != 0:
                raise ConfigError(
                    f"the {self.engine} engine has no payload or incline randomization (their ranges must be [0, 0])"
                )
        self.pusher = PushApplier(self.sim)
        self.obs_names = self.task.observation
        self.n_actions = self.task.action.size
        self.action_space = spaces.Box(-1.0, 1.0, (self.n_actions,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.task.observation_size(),), np.float32)

        for v in self.speeds:  # plan every level now (about a second each, once per process), not mid-training
            self.gait_for(v)
        self.gait: SampledGait = self.gait_for(self.gait_base.speed)
        self.command = self.gait.speed
        #: The reference gait, its clock and the action on it (shared with ``biped ros policy``).
        self.controller = HybridController(
            self.gait, self.task.action, self.obs_names, self.q_lower, self.q_upper, self.frame_skip
        )
        #: The pose the pure action is centred on: the spline walk's standing start.
        self.q_home = self.controller.q_home
        self._k = 0  # physics steps since reset
        self._latency_steps = 0
        self._randomization: dict[str, Any] = {}
        self._window_x: list[float | None] = [None, None]  # CoM x at the walking window's start and last seen
        self._window_t = [0.0, 0.0]

    # ------------------------------------------------------------------ reference
    def gait_for(self, speed: float) -> SampledGait:
        """The reference walk at ``speed`` m/s for one episode (planned once per process and speed)."""
        return reference_gait(self.robot, self.task, speed, self.episode_duration, self.gait_base, self.sim.dt)

    def follow(self, gait: SampledGait, t: float) -> None:
        """Walk on with ``gait`` (another command level's reference, :meth:`gait_for`) from its time ``t`` s: the
        reference, its clock and the command change; the robot's state and the last action stay (a live change of
        command, ``biped play``)."""
        steps = t / gait.dt
        c = self.controller
        c.gait, c.command = gait, float(gait.speed)
        c.rk = int(np.floor(steps))
        c.rf = steps - c.rk
        self.gait, self.command = gait, float(gait.speed)
        self._k = c.rk

    @property
    def residual_bound(self) -> NDArray[np.float64]:
        """The action's bound per joint, rad at ``|a| = 1``."""
        return self.controller.bound

    @property
    def reference_time(self) -> float:
        """Where the reference gait is now, s (the simulation time unless ``action.timing`` paced it)."""
        return self.controller.reference_time

    @property
    def walking_window(self) -> tuple[float, float]:
        """The episode's periodic-walking interval (the reference's), s."""
        return self.gait.t_start, self.gait.t_stop

    # ------------------------------------------------------------------ observation
    def _observation(self, rpy: NDArray[np.float64] | None = None) -> NDArray[np.float32]:
        """The controller's observation of the sensors, with this step's sensor noise (drawn block by block in the
        observation's order)."""
        sim, rng, noise = self.sim, self.np_random, self.task.randomization.noise
        imu = sim.imu()
        read = {
            "joint_pos": sim.joint_pos(),
            "joint_vel": sim.joint_vel(),
            "imu_quat": self.incline.gravity_frame_quat(imu["quat"]),
            "imu_gyro": imu["gyro"],
            "imu_accel": imu["accel"],
            "foot_touch": (sim.foot_forces() > CONTACT_THRESHOLD_N).astype(float),
        }
        for name in self.obs_names:
            sd = getattr(noise, name, 0.0) if name in SENSOR_BLOCKS else 0.0
            if sd > 0:
                read[name] = read[name] + rng.normal(0.0, sd, read[name].shape)
        return self.controller.observation(Readings(**read))

    # ------------------------------------------------------------------ episodes
    def draw_episode(self, rng: np.random.Generator, speed: float | None = None) -> EpisodeDraw:
        """This episode's command and randomization, drawn from ``rng`` in a fixed order (the batched task draws
        each of its envs' episodes with this too: the same seed gives the same episode). ``speed`` fixes the
        command."""
        r = self.task.randomization
        command = float(self.speeds[int(rng.integers(len(self.speeds)))] if speed is None else speed)
        gait = self.gait_for(command)
        friction = self.friction_range.sample(rng)
        mass = rng.uniform(r.mass_scale.low, r.mass_scale.high, len(self.masses.ids))
        motor = rng.uniform(r.motor_strength.low, r.motor_strength.high, names.N_JOINTS)
        # drawn only from a range (so that a task without them keeps every other draw of a seed as it was)
        payload, incline = (
            float(rng.uniform(v.low, v.high)) if v.high > v.low else v.low for v in (r.payload, r.incline)
        )
        latency = float(rng.uniform(r.latency.low, r.latency.high))
        t0, t1 = gait.t_start, gait.t_stop - PUSH_MARGIN
        if t1 <= t0:  # a walk too short for the margin: anywhere in its walking phase
            t1 = gait.t_stop
        pushes = draw_pushes(
            rng, r.push.per_episode, (t0, t1), (r.push.impulse.low, r.push.impulse.high), r.push.duration
        )
        return EpisodeDraw(
            command, friction, mass, motor, payload, incline, min(self.frame_skip, round(latency / self.sim.dt)), pushes
        )

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """``options={"speed": v}`` fixes this episode's command (any value the fast gait covers)."""
        super().reset(seed=seed)
        speed = None if options is None else options.get("speed")
        draw = self.draw_episode(self.np_random, speed)
        self.command = draw.command
        self.gait = self.gait_for(self.command)
        self.friction = draw.friction
        self.sim.set_friction(self.friction)
        self.masses.apply(draw.mass_scale, draw.payload_kg)
        self.motors.apply(draw.motor_strength, self.servos.gains)
        self.incline.apply(draw.incline_deg)
        self._latency_steps = draw.latency_steps
        self.pusher.reset(draw.pushes)
        self._randomization = draw.report(self.sim.dt)
        rng = self.np_random
        q0 = self.gait.q[0]
        if self.reset_noise_scale > 0:
            q0 = q0 + rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, names.N_JOINTS)
        q0 = np.clip(q0, self.q_lower, self.q_upper)
        self.sim.reset(q0, x=self.gait.waist_x0, pitch=self.gait_base.waist_pitch)
        self.servos.reset()
        self._start_episode()
        self._k = 0
        self.controller.reset(self.gait, self.command)
        self._q_ref = self.controller.standing_reference
        self._window_x = [None, None]
        obs = self._observation()
        self._last_obs = obs
        return obs, self._info(fell=False, nonfinite=False, healthy=True)

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(self.n_actions)
        self._steps += 1
        truncated = self._steps >= self.max_steps
        if not np.isfinite(a).all():
            return self._blown_up()
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        sim, servos, hook, pusher = self.sim, self.servos, self.substep_hook, self.pusher
        x_before, com_before = float(sim.com_pos()[0]), self.gait.com_x[min(self._k, len(self.gait.com_x) - 1)]
        t = sim.time
        prev_action = self.controller.prev_action
        q_refs, qd_refs = self.controller.targets(a, self._latency_steps)
        a = self.controller.prev_action  # clipped to [-1, 1]
        if hook is None and not pusher.any_during(t, t + self.control_dt) and pusher.force == 0.0:
            servos.track_each(q_refs, qd_refs)
            self._k += self.frame_skip
        else:  # one physics step at a time: the push switches on and off between steps, the hook records each
            for j in range(self.frame_skip):
                pusher.update(sim.time)
                servos.track_each(q_refs[j : j + 1], qd_refs[j : j + 1])
                self._k += 1
                if hook is not None:
                    hook(sim, q_refs[j])
            pusher.update(sim.time)
        self._q_ref = q_refs[-1]
        rpy = sim.waist_rpy()
        healthy = self.is_healthy(rpy)
        if not healthy and not sim.is_finite():
            return self._blown_up()
        com_vel = sim.com_vel()
        x_now = float(sim.com_pos()[0])
        k_ref = min(self._k, len(self.gait.com_x) - 1)
        v = (x_now - x_before) / self.control_dt
        v_target = (self.gait.com_x[k_ref] - com_before) / self.control_dt
        terms = walk_terms(
            self.task.reward,
            self.weights,
            v,
            float(v_target),
            com_vel,
            self._vz_prev,
            rpy,
            a,
            prev_action,
            self.control_dt,
            healthy,
            self.controller.rate,
            float(np.abs(sim.joint_torque() * sim.joint_vel()).sum()) if self.task.reward.power > 0 else 0.0,
            self._pose_error() if self.task.reward.imitation > 0 else 0.0,
        )
        self._vz_prev = float(com_vel[2])
        self._track_window(sim.time, x_now)
        reward = walk_total(terms)
        obs = self._observation(rpy)
        self._last_obs = obs
        info = self._info(fell=not healthy, nonfinite=False, healthy=healthy)
        info.update(terms)
        info["speed_mps"] = v
        info["target_speed_mps"] = float(v_target)
        info["push_force_n"] = pusher.force
        return obs, reward, not healthy, truncated and healthy, info

    def _pose_error(self) -> float:
        """Σ(q − q_ref)² of the joints against the reference gait at the reference clock now, rad²."""
        e = self.sim.joint_pos() - self.controller.reference_angles
        return float(np.dot(e, e))

    def _track_window(self, t: float, x: float) -> None:
        """CoM x when the walking window opens and (last seen) before it closes: the walking speed."""
        t0, t1 = self.walking_window
        if self._window_x[0] is None and t >= t0:
            self._window_x[0], self._window_t[0] = x, t
        if self._window_x[0] is not None and t <= t1:
            self._window_x[1], self._window_t[1] = x, t

    def walking_speed(self) -> float | None:
        """Mean CoM speed over the walking window so far (None before it opens), m/s."""
        (x0, x1), (t0, t1) = self._window_x, self._window_t
        if x0 is None or x1 is None or t1 <= t0:
            return None
        return (x1 - x0) / (t1 - t0)

    def _blown_up(self) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """End the episode cleanly on a non-finite state: last finite observation, zero reward."""
        self.pusher.set(0.0)
        info = self._info(fell=False, nonfinite=True, healthy=False, finite=False)
        info.update(dict.fromkeys(WALK_TERM_KEYS, 0.0))
        return self._last_obs.copy(), 0.0, True, False, info

    def _info(self, fell: bool, nonfinite: bool, healthy: bool, finite: bool = True) -> dict[str, Any]:
        info = super()._info(fell, nonfinite, healthy, finite)
        info["command_mps"] = self.command
        info["phase"] = self.gait.phase(self.reference_time)
        info["clock_rate"] = self.controller.rate
        info["randomization"] = copy.deepcopy(self._randomization)  # each info its own (Gymnasium's rule)
        info["walking_speed_mps"] = self.walking_speed()
        return info
