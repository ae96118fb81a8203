"""The walking task on N robots at once: ``biped/BipedCommandWalk-v0`` as one SB3 ``VecEnv`` over a
:class:`~biped.sim.batch.BatchSimulator`.

Every env of a training run is a row of one MuJoCo batch, stepped in C on every core with one call per physics step
of the control step (the spline reference changes at the physics rate). The task's own work (the reference gait and
its clock, the residual action, pushes, observation, reward terms, termination) is numpy over the N rows. What is
drawn per episode (command, friction, masses, motors, latency, pushes, the reset pose) comes from each env's own
generator through :meth:`BipedCommandWalkEnv.draw_episode`, and the per-step sensor noise from the same generators,
so env ``i`` seeded ``s`` lives the episode that the single env seeded ``s`` lives: ``tests/test_walk_batch.py``
checks trajectory, observation and reward against it.

A template single env (never stepped) holds what the task plans once: the reference gait of every command level,
the bounds, weights and spaces. The batch runs the configs the walking task trains with: the planar mount on flat
ground, the residual or pure action, no payload or incline randomization; anything else is one line.

With ``task.recovery`` the batch is the push-recovery task (:mod:`biped.envs.push_recovery`, there on one env by
copying it): each walk's physics rows and task rows are kept just before its push (:meth:`BatchSimulator.snapshot`,
MuJoCo's integration state), and the push is tried ``recovery.trials`` times from there, each trial a new impulse
and sign from ``randomization.push``, ended ``recovery.after_s`` s after the push (truncated) or at a fall.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from biped.control.hybrid import OBS_SCALE, SENSOR_BLOCKS, advance_clock, ramp_targets
from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_rewards import WALK_TERM_KEYS
from biped.errors import ConfigError
from biped.robot import names
from biped.sim.batch import BatchSimulator


def _check_supported(env: BipedCommandWalkEnv) -> None:
    """One line for what the batch does not run."""
    r = env.task.randomization
    if env.engine != "mujoco" or env.mount != "planar" or not env.terrain.is_flat:
        raise ConfigError(
            "vec_env: batch runs the MuJoCo engine, the planar mount and flat ground (use vec_env: dummy)"
        )
    if r.payload.high > 0 or r.incline.low != 0 or r.incline.high != 0:
        raise ConfigError("vec_env: batch has no payload or incline randomization (their ranges must be [0, 0])")


def _columns(blocks: Sequence[str], widths: dict[str, int]) -> list[tuple[str, slice]]:
    """Each block's columns when ``blocks`` are laid side by side."""
    edges = np.cumsum([0, *(widths[k] for k in blocks)]).tolist()
    return [(k, slice(a, b)) for k, a, b in zip(blocks, edges[:-1], edges[1:], strict=True)]


class BatchedCommandWalk(VecEnv):
    """``n_envs`` walking-task envs as one batch (the keywords of :class:`BipedCommandWalkEnv`, ``nthread`` threads:
    default one per core)."""

    def __init__(self, env_kwargs: dict[str, Any], n_envs: int, nthread: int | None = None) -> None:
        kwargs = dict(env_kwargs)
        if kwargs.pop("render_mode", None) is not None:
            raise ConfigError("vec_env: batch does not render (evaluate a model to film it)")
        self.template = env = BipedCommandWalkEnv(**kwargs)
        _check_supported(env)
        super().__init__(n_envs, env.observation_space, env.action_space)
        self.sim = BatchSimulator(env.robot, n_envs, nthread, env.servos.gains)
        self.ctrl_cfg = env.controller.action
        self.frame_skip, self.dt, self.control_dt = env.frame_skip, env.sim.dt, env.control_dt
        levels = [env.gait_for(v) for v in env.speeds]
        self._level_of = {v: k for k, v in enumerate(env.speeds)}
        self.Q = np.stack([g.q for g in levels])  # (levels, T, 6)
        self.QD = np.stack([g.qd for g in levels])
        self.COM = np.stack([g.com_x for g in levels])  # (levels, T)
        self.period = np.array([g.params.period for g in levels])
        self.start = np.array([g.params.start_duration for g in levels])
        self.waist_x0 = np.array([g.waist_x0 for g in levels])
        self.bound = env.controller.bound
        self.q_lower, self.q_upper = env.q_lower, env.q_upper
        self.q_home = env.controller.q_home
        gains = env.servos.gains
        self.lead = gains.kd / gains.kp  # s: how far a held target must lead the reference (reference_action)
        self.n_act, self.obs_names = env.n_actions, env.obs_names
        self.max_steps = env.max_steps
        self.healthy_z, self.max_tilt = env.healthy_z_range, env.max_tilt
        self.w, self.w4 = env.task.reward, env.weights
        if self.w.power > 0:
            self.sim.derived("qfrc_actuator")  # bound before the first step: the power term reads it after each
        n = n_envs
        # The sensor noise of a step is one draw per env over every noisy block, in the observation's order: the
        # single env's block-by-block draws from the same generator, bit for bit (``normal(0, sd)`` is
        # ``sd * standard_normal()``).
        noise = env.task.randomization.noise
        noisy = [k for k in self.obs_names if k in SENSOR_BLOCKS and float(getattr(noise, k, 0.0)) > 0]
        read = self._readings(np.arange(n))
        widths = {k: v.shape[1] for k, v in read.items()}
        widths.update(prev_action=self.n_act, command=1, clock=2, gait_ref=names.N_JOINTS)
        self._noise_slices = _columns(noisy, widths)
        self._noise_sd = np.repeat([float(getattr(noise, k)) for k in noisy], [widths[k] for k in noisy])
        self._obs_slices = _columns(self.obs_names, widths)  # each block's columns of the observation
        self._obs_width = self._obs_slices[-1][1].stop
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(n)]
        self.level = np.zeros(n, dtype=np.int64)
        self.command = np.zeros(n)
        self.rk, self.rf, self.rate = np.zeros(n, dtype=np.int64), np.zeros(n), np.ones(n)
        self.offset = np.zeros((n, names.N_JOINTS))
        self.offset_before = np.zeros((n, names.N_JOINTS))
        self.prev_action = np.zeros((n, self.n_act))
        self.k, self.steps = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.latency = np.zeros(n, dtype=np.int64)
        self.x0, self.vz_prev = np.zeros(n), np.zeros(n)
        self.friction = np.zeros(n)
        pushes = max(1, env.task.randomization.push.per_episode)
        self.push_t0, self.push_force = np.full((n, pushes), np.inf), np.zeros((n, pushes))
        self.push_duration = env.task.randomization.push.duration
        self.ep_return, self.ep_length, self.ep_start = np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n)
        self.ep_terms = np.zeros((n, len(WALK_TERM_KEYS)))  # this episode's sum of each reward term, per env
        #: The last step's reward terms, falls, blow-ups, distances and speeds, an ``(N,)`` column each.
        self.step_info: dict[str, NDArray[Any]] = {}
        self.last_obs = np.zeros((n, env.observation_space.shape[0]), np.float32)  # type: ignore[index]
        self._actions = np.zeros((n, self.n_act))
        #: Push-recovery trials (``task.recovery``): the trial of each env's walk (1 = the walk itself) and what was
        #: kept just before its push (physics rows, task rows, the observation the policy acted on), if it began.
        self.recovery = env.task.recovery
        self.trial = np.ones(n, dtype=np.int64)
        self._kept: list[tuple[dict[str, NDArray[np.float64]], dict[str, Any]] | None] = [None] * n

    #: What the info of an episode's last step holds of that step (with ``friction``, ``command_mps``, the
    #: episode's ``episode_terms`` and SB3's keys): the single env's per-step info. Every step's values of every
    #: env are :attr:`step_info`'s columns.
    _INFO_KEYS = (*WALK_TERM_KEYS, "fell", "nonfinite", "distance", "speed_mps")

    #: The task's rows that a push-recovery trial restores (with the physics), besides the observation.
    _TRIAL_ROWS = ("rk", "rf", "rate", "offset", "offset_before", "prev_action", "k", "steps", "x0", "vz_prev")

    # ------------------------------------------------------------------ episodes
    def _reset_envs(self, ids: Sequence[int] | NDArray[np.int64]) -> None:
        """New episodes for the envs ``ids``: each draws from its own generator as the single env does."""
        env, sim = self.template, self.sim
        ids = list(ids)
        poses, masses, motors = [], [], []
        for i in ids:
            rng = self.rngs[i]
            draw = env.draw_episode(rng)
            lvl = self._level_of[draw.command]
            self.level[i], self.command[i], self.friction[i] = lvl, draw.command, draw.friction
            masses.append(draw.mass_scale)
            motors.append(draw.motor_strength)
            self.latency[i] = draw.latency_steps
            self.push_t0[i], self.push_force[i] = np.inf, 0.0
            for j, p in enumerate(draw.pushes):
                self.push_t0[i, j], self.push_force[i, j] = p.t0, p.force
            q0 = self.Q[lvl, 0]
            if env.reset_noise_scale > 0:
                q0 = q0 + rng.uniform(-env.reset_noise_scale, env.reset_noise_scale, names.N_JOINTS)
            poses.append(np.clip(q0, self.q_lower, self.q_upper))
        sim.set_friction(ids, self.friction[ids])
        sim.set_mass_scale(ids, np.array(masses))
        sim.set_motor_strength(ids, np.array(motors))
        sim.reset(ids, poses, x=self.waist_x0[self.level[ids]], pitch=env.gait_base.waist_pitch)
        self.rk[ids], self.rf[ids], self.rate[ids] = 0, 0.0, 1.0
        self.offset[ids] = 0.0 if self.ctrl_cfg.mode == "residual" else self._pure(np.zeros((len(ids), 6)))
        self.offset_before[ids] = self.offset[ids]
        self.prev_action[ids] = 0.0
        self.k[ids], self.steps[ids] = 0, 0
        self.x0[ids] = sim.com_pos()[ids, 0]
        self.vz_prev[ids] = sim.com_vel()[ids, 2]
        self.ep_return[ids], self.ep_length[ids], self.ep_terms[ids] = 0.0, 0, 0.0
        self.ep_start[ids] = time.perf_counter()
        self.trial[ids] = 1
        for i in ids:
            self._kept[i] = None

    def _keep(self, ids: NDArray[np.int64]) -> None:
        """Keep the envs ``ids`` as they are now, before the control step in which their push starts."""
        snaps = self.sim.snapshot(ids)
        for j, i in enumerate(ids):
            rows: dict[str, Any] = {k: np.copy(getattr(self, k)[i]) for k in self._TRIAL_ROWS}
            rows["obs"] = self.last_obs[i].copy()
            self._kept[i] = ({f: v[j : j + 1] for f, v in snaps.items()}, rows)

    def _retry(self, ids: list[int]) -> NDArray[np.float32]:
        """The next trial of the envs ``ids``' pushes from their kept states, each with a new impulse; their
        observations."""
        kept = [self._kept[i] for i in ids]
        self.sim.restore(ids, {f: np.concatenate([k[0][f] for k in kept]) for f in kept[0][0]})  # type: ignore[index]
        p = self.template.task.randomization.push
        obs = np.empty((len(ids), self.last_obs.shape[1]), np.float32)
        for j, (i, (_, rows)) in enumerate(zip(ids, kept, strict=True)):  # type: ignore[misc]
            for k in self._TRIAL_ROWS:
                getattr(self, k)[i] = rows[k]
            rng = self.rngs[i]
            sign = float(rng.choice([-1.0, 1.0]))
            self.push_force[i, 0] = float(rng.uniform(p.impulse.low, p.impulse.high)) * sign / p.duration
            obs[j] = rows["obs"]
        self.trial[ids] += 1
        self.ep_return[ids], self.ep_length[ids], self.ep_terms[ids] = 0.0, 0, 0.0
        self.ep_start[ids] = time.perf_counter()
        return obs

    def reference_action(self) -> NDArray[np.float64]:
        """Pure mode: the action of every env whose held targets make its servos follow the reference gait over the
        next control step, as a share of the bound about the standing pose (clipped to [-1, 1]): the reference's
        angles mid-step, led by ``kd/kp`` times its velocities, which is the velocity feed-forward the spline walk
        gives its PID (``kp·(q_ref + kd/kp·q̇_ref − q) − kd·q̇ = kp·(q_ref − q) + kd·(q̇_ref − q̇)``). The labels of an
        imitation warm start (:mod:`biped.rl.imitation`). Ramped targets (``action.ramp``) carry ``feed_forward``
        of that velocity feed-forward themselves: their action is the reference's angles at the end of the control
        step, where the ramp ends, led by ``(1 - feed_forward)·kd/kp`` times its velocities there."""
        if self.ctrl_cfg.mode != "pure":
            raise ConfigError("a reference action is the pure action's (action.mode: pure)")
        last = self.Q.shape[1] - 1
        if self.ctrl_cfg.ramp:
            k = np.minimum(self.rk + self.frame_skip, last)
            q = self.Q[self.level, k] + (1.0 - self.ctrl_cfg.feed_forward) * self.lead * self.QD[self.level, k]
        else:
            k = np.minimum(self.rk + self.frame_skip // 2, last)
            q = self.Q[self.level, k] + self.lead * self.QD[self.level, k]
        a: NDArray[np.float64] = np.clip((q - self.q_home) / self.bound, -1.0, 1.0)
        return a

    def _reference_angles(self, rows: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """:attr:`HybridController.reference_angles` of the envs ``rows`` (None: all)."""
        rows = np.arange(self.num_envs) if rows is None else rows
        angles: NDArray[np.float64] = self.Q[self.level[rows], np.minimum(self.rk[rows], self.Q.shape[1] - 1)]
        return angles

    def _pure(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.minimum(np.maximum(self.q_home + a * self.bound, self.q_lower), self.q_upper)

    # ------------------------------------------------------------------ the task, over the N rows
    def _targets(self, a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`HybridController.targets` of every env: ``(N, frame_skip, 6)`` references each."""
        n, fs = self.num_envs, self.frame_skip
        joint = a[:, : names.N_JOINTS]
        new = joint * self.bound if self.ctrl_cfg.mode == "residual" else self._pure(joint)
        held = np.arange(fs)[None, :] < self.latency[:, None]  # (N, fs): the previous action's steps
        offsets = np.where(held[:, :, None], self.offset[:, None, :], new[:, None, :])
        before, old = self.offset_before, self.offset
        self.offset_before, self.offset = old, new
        self.prev_action = a
        if self.ctrl_cfg.mode == "pure":  # the clock runs at rate 1
            self.rk = self.rk + fs
            if self.ctrl_cfg.ramp:
                return ramp_targets(before, old, new, self.latency, fs, self.dt, self.ctrl_cfg.feed_forward)
            return offsets, np.zeros((n, fs, names.N_JOINTS))
        timing = self.ctrl_cfg.timing
        rate = 1.0 + timing * a[:, names.N_JOINTS] if timing > 0 else np.ones(n)
        rates = np.where(held, self.rate[:, None], rate[:, None])
        k, f, rk, rf = advance_clock(self.rk, self.rf, rates)
        frac = f[:, :, None]
        last = self.Q.shape[1] - 1
        k0 = np.minimum(k, last)
        k1 = np.minimum(k0 + 1, last)
        lvl = self.level[:, None]
        q0, q1 = self.Q[lvl, k0], self.Q[lvl, k1]
        qd0, qd1 = self.QD[lvl, k0], self.QD[lvl, k1]
        q = q0 + frac * (q1 - q0)
        qd = rates[:, :, None] * (qd0 + frac * (qd1 - qd0))
        self.rk, self.rf = rk, rf
        self.rate = rate
        return np.minimum(np.maximum(q + offsets, self.q_lower), self.q_upper), qd

    def _push_forces(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The push on each waist at the times ``t`` (``(N, n)``), N·s / s
        (:class:`~biped.envs.perturbations.PushApplier`)."""
        t0 = self.push_t0[:, None, :]
        on = (t0 <= t[:, :, None]) & (t[:, :, None] < t0 + self.push_duration)
        return np.where(on, self.push_force[:, None, :], 0.0).sum(axis=2)

    def _readings(self, rows: NDArray[np.int64]) -> dict[str, NDArray[np.float64]]:
        """The sensor blocks of the envs ``rows``, as the robot reads them (no noise)."""
        sim = self.sim
        return {
            "joint_pos": sim.joint_pos()[rows],
            "joint_vel": sim.joint_vel()[rows],
            "imu_quat": sim.sensor(names.IMU_QUAT)[rows],
            "imu_gyro": sim.sensor(names.IMU_GYRO)[rows],
            "imu_accel": sim.sensor(names.IMU_ACCEL)[rows],
            "foot_touch": sim.foot_contacts()[rows].astype(float),
        }

    def _observation(self, ids: NDArray[np.int64] | None = None) -> NDArray[np.float32]:
        """The actor's observation of the envs ``ids`` (None: all), with this step's sensor noise from each env's
        generator."""
        rows = np.arange(self.num_envs) if ids is None else ids
        read = self._readings(rows)
        if self._noise_slices:
            z = np.empty((len(rows), len(self._noise_sd)))
            for j, i in enumerate(rows):
                self.rngs[i].standard_normal(out=z[j])
            z *= self._noise_sd
            for name, cols in self._noise_slices:
                read[name] = read[name] + z[:, cols]
        out = np.empty((len(rows), self._obs_width))
        for name, cols in self._obs_slices:
            if name in SENSOR_BLOCKS:
                v = read[name]
                if name == "imu_quat":
                    v = v / np.maximum(np.sqrt((v * v).sum(axis=1, keepdims=True)), 1e-9)
            elif name == "prev_action":
                v = self.prev_action[rows]
            elif name == "command":
                v = self.command[rows, None]
            elif name == "clock":
                level = self.level[rows]
                t = (self.rk[rows] + self.rf[rows]) * self.dt
                phi = 2.0 * np.pi * (((t - self.start[level]) / self.period[level]) % 1.0)
                v = np.stack([np.sin(phi), np.cos(phi)], axis=1)
            else:  # gait_ref
                v = self._reference_angles(rows)
            scale = OBS_SCALE.get(name, 1.0)
            out[:, cols] = v if scale == 1.0 else v * scale
        return out.astype(np.float32)

    def _terms(
        self,
        v: NDArray[np.float64],
        v_target: NDArray[np.float64],
        com_vel: NDArray[np.float64],
        rpy: NDArray[np.float64],
        a: NDArray[np.float64],
        prev: NDArray[np.float64],
        healthy: NDArray[np.bool_],
    ) -> dict[str, NDArray[np.float64]]:
        """:func:`biped.envs.walk_rewards.walk_terms` of every env."""
        w, w4, dt = self.w, self.w4, self.control_dt
        da = a - prev
        rate = self.rate if self.ctrl_cfg.timing > 0 else np.ones(self.num_envs)
        n = len(v)
        power = np.abs(self.sim.joint_torque() * self.sim.joint_vel()).sum(axis=1) if w.power > 0 else np.zeros(n)
        if w.imitation > 0:
            e = self.sim.joint_pos() - self._reference_angles()
            imitation = w.imitation * np.exp(-(e * e).sum(axis=1) / w.imitation_sigma**2)
        else:
            imitation = np.zeros(n)
        rates = {
            "reward_tracking": w.tracking * np.exp(-(((v - v_target) / w.tracking_sigma) ** 2)),
            "reward_alive": np.where(healthy, w.alive, 0.0),
            "reward_lateral": -w4.lateral * com_vel[:, 1] ** 2,
            "reward_vertical": -w4.vertical * com_vel[:, 2] ** 2,
            "reward_orientation": -w4.orientation
            * (w4.pitch * rpy[:, 1] ** 2 + w4.roll * rpy[:, 0] ** 2 + w4.yaw * rpy[:, 2] ** 2),
            "reward_vertical_accel": -w4.vertical_accel * np.abs((com_vel[:, 2] - self.vz_prev) / dt),
            "reward_control": -w4.control * (a * a).sum(axis=1),
            "reward_action_rate": -w.action_rate * (da * da).sum(axis=1),
            "reward_pace": -w.pace * (rate - 1.0) ** 2,
            "reward_power": -w.power * power,
            "reward_imitation": imitation,
        }
        return {k: r * dt for k, r in rates.items()}

    # ------------------------------------------------------------------ VecEnv
    def reset(self) -> VecEnvObs:
        for i, seed in enumerate(self._seeds):
            if seed is not None:
                self.rngs[i] = seeding.np_random(seed)[0]
        self._reset_seeds()
        self._reset_options()
        self._reset_envs(range(self.num_envs))
        self.last_obs = self._observation()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.last_obs.copy()

    def step_async(self, actions: NDArray[np.float64]) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, self.n_act)

    def step_wait(self) -> VecEnvStepReturn:
        sim, n = self.sim, self.num_envs
        kept = np.array([k is not None for k in self._kept])  # walks kept before their push (recovery trials)
        if self.recovery is not None:  # keep the walks whose push starts in this control step
            starting = ~kept & (sim.time + self.control_dt > self.push_t0[:, 0] + 1e-9)
            if starting.any():
                self._keep(np.flatnonzero(starting))
                kept |= starting
        a_raw = self._actions
        bad_action: NDArray[np.bool_] = ~np.asarray(np.isfinite(a_raw).all(axis=1), dtype=bool)
        a = np.minimum(np.maximum(np.where(bad_action[:, None], 0.0, a_raw), -1.0), 1.0)
        self.steps += 1
        truncated = self.steps >= self.max_steps
        x_before = sim.com_pos()[:, 0].copy()
        last = self.COM.shape[1] - 1
        com_before = self.COM[self.level, np.minimum(self.k, last)]
        prev = self.prev_action
        q_refs, qd_refs = self._targets(a)
        # a push acts in this control step, or one still acts from the last (PushApplier.any_during, for all envs)
        t = sim.time
        starts = (self.push_t0 < (t + self.control_dt)[:, None]) & (self.push_t0 + self.push_duration > t[:, None])
        pushing = bool(starts.any()) or bool(sim.xfrc_applied[:, sim.waist_id, 0].any())
        forces = None
        if pushing:  # the force at the start of each substep, on MuJoCo's clock (time advances by dt per step)
            times = np.empty((n, self.frame_skip))
            times[:, 0] = t
            for j in range(1, self.frame_skip):
                times[:, j] = times[:, j - 1] + self.dt
            forces = self._push_forces(times)
        sim.step_each(q_refs, qd_refs, forces)
        self.k += self.frame_skip
        lo, hi = self.healthy_z
        rpy = sim.waist_rpy()
        fallen, blown = sim.fall_reasons(lo, hi, self.max_tilt, rpy)
        blown |= bad_action
        healthy = ~fallen & ~blown
        com_vel = sim.com_vel()
        x_now = sim.com_pos()[:, 0]
        v = (x_now - x_before) / self.control_dt
        v_target = (self.COM[self.level, np.minimum(self.k, last)] - com_before) / self.control_dt
        terms = self._terms(v, v_target, com_vel, rpy, a, prev, healthy)
        self.vz_prev = com_vel[:, 2].copy()
        reward = np.zeros(n)
        for key in WALK_TERM_KEYS:
            reward = reward + terms[key]
        obs = self._observation()
        reward = np.where(blown, 0.0, reward)
        obs[blown] = self.last_obs[blown]
        terminated = ~healthy
        if self.recovery is not None:  # a trial ends after_s after its push
            truncated = truncated | (kept & (sim.time >= self.push_t0[:, 0] + self.recovery.after_s - 1e-9))
        done = terminated | truncated
        self.ep_return += reward
        self.ep_length += 1
        # What the single env's info holds, a column per key over the envs; an env's info is a dict of Python
        # values only where its episode ends, not one per env and step
        columns = {k: np.where(blown, 0.0, terms[k]) for k in WALK_TERM_KEYS}
        self.ep_terms += np.stack(list(columns.values()), axis=1)
        columns.update(fell=fallen & ~blown, nonfinite=blown, distance=x_now - self.x0, speed_mps=v)
        self.step_info = columns
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        ended = np.flatnonzero(done)
        now = time.perf_counter()
        for i in ended:
            info = infos[i] = {k: columns[k][i].item() for k in self._INFO_KEYS}
            info.update(friction=float(self.friction[i]), command_mps=float(self.command[i]))
            info["episode_terms"] = dict(zip(WALK_TERM_KEYS, self.ep_terms[i].tolist(), strict=True))
            if self.recovery is not None:
                info["trial"] = int(self.trial[i])  # the trial that episode was
            info["terminal_observation"] = obs[i].copy()
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            info["episode"] = {
                "r": float(self.ep_return[i]),
                "l": int(self.ep_length[i]),
                "t": round(now - self.ep_start[i], 6),
            }
        if self.recovery is not None and len(ended):
            trials = self.recovery.trials
            retry = [int(i) for i in ended if self._kept[i] is not None and self.trial[i] < trials]
            if retry:
                obs[retry] = self._retry(retry)
            ended = np.array([i for i in ended if int(i) not in retry], dtype=np.int64)
        if len(ended):
            self._reset_envs(ended)
            obs[ended] = self._observation(ended)
        self.last_obs = obs
        return obs.copy(), reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.template.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.template, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise ConfigError(f"a batched env has no per-env attribute to set ({attr_name})")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kw: Any) -> list[Any]:
        raise ConfigError(f"a batched env has no per-env method to call ({method_name})")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
