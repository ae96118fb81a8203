"""The walking task's controller, apart from any simulator: what the policy sees and what its action becomes.

:class:`HybridController` holds the reference gait, its clock (which the policy may pace, ``action.timing``), the
action now applied and the previous action. From sensor readings it builds the actor's observation; from an action
it makes the servo references of the next control step (the spline gait plus the residual, or the pure pose). The
env ``biped/BipedCommandWalk-v0`` steps the physics with it, and ``biped ros policy`` runs the same object on ROS
topics, so a policy meets one observation layout and one action meaning everywhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from biped.envs.walk_config import ActionConfig
from biped.gait.library import SampledGait
from biped.robot import names

#: Scale of each observation block (the network sees value × scale): velocities and the command to order one.
OBS_SCALE: dict[str, float] = {"joint_vel": 0.1, "imu_gyro": 0.25, "imu_accel": 1.0 / 9.81, "command": 2.0}
#: The observation blocks that are sensor readings (the others are the controller's own state).
SENSOR_BLOCKS: tuple[str, ...] = ("joint_pos", "joint_vel", "imu_quat", "imu_gyro", "imu_accel", "foot_touch")


def joint_bounds(action: ActionConfig) -> NDArray[np.float64]:
    """The action's bound per joint in ``JOINT_NAMES`` order, rad at ``|a| = 1`` (``action.bound``: per kind)."""
    return np.tile(np.asarray(action.bound, dtype=float), 2)


def ramp_targets(
    before: NDArray[np.float64],
    old: NDArray[np.float64],
    new: NDArray[np.float64],
    latency: int | NDArray[np.int64],
    frame_skip: int,
    dt: float,
    feed_forward: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The servo references of one control step of ramped pure targets (``action.ramp``): each action's targets
    move linearly from the last action's over ``frame_skip`` physics steps of ``dt`` s, delayed by ``latency``
    steps, so that the first ``latency`` steps finish the last ramp (``before`` → ``old``) and the rest start this
    one (``old`` → ``new``); the reference velocity is ``feed_forward`` times the ramp's slope. Targets
    ``(..., 6)``, latency ``(...)``; returns ``(..., frame_skip, 6)`` positions and velocities (one function for the
    single env and the batch)."""
    j = np.arange(frame_skip)
    lat = np.asarray(latency)[..., None]
    last = j < lat  # (..., frame_skip): the last action's ramp
    i = np.where(last, frame_skip - lat + j, j - lat)  # the step within its ramp
    frac = ((i + 1) / frame_skip)[..., None]
    start = np.where(last[..., None], before[..., None, :], old[..., None, :])
    end = np.where(last[..., None], old[..., None, :], new[..., None, :])
    q: NDArray[np.float64] = start + frac * (end - start)
    qd: NDArray[np.float64] = (end - start) * (feed_forward / (frame_skip * dt))
    return q, qd


def advance_clock(
    rk: int | NDArray[np.int64], rf: float | NDArray[np.float64], rates: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """The reference gait's clock over one control step, at ``rates`` ``(..., frame_skip)`` samples per physics
    step from the sample ``rk`` plus the fraction ``rf`` (``(...)`` each): the sample ``k`` and the fraction at the
    start of every physics step, ``(..., frame_skip)`` each, and the clock after the step (``rk``, ``rf``). With
    rate 1 the fractions stay exactly 0 (no interpolation). One function for the single env and the batch."""
    steps = np.cumsum(rates, axis=-1)  # sequential sums, the same order for every caller
    rf = np.asarray(rf)
    pos = rf[..., None] + np.concatenate([np.zeros_like(steps[..., :1]), steps[..., :-1]], axis=-1)
    whole = np.floor(pos)
    end = rf + steps[..., -1]
    k: NDArray[np.int64] = np.asarray(rk)[..., None] + whole.astype(np.int64)
    rk_next: NDArray[np.int64] = np.asarray(rk) + np.floor(end).astype(np.int64)
    return k, pos - whole, rk_next, end - np.floor(end)


@dataclass(frozen=True)
class Readings:
    """One sample of the robot's sensors, joint arrays in ``JOINT_NAMES`` order."""

    joint_pos: NDArray[np.float64]  # rad
    joint_vel: NDArray[np.float64]  # rad/s
    imu_quat: NDArray[np.float64]  # waist IMU orientation (w, x, y, z)
    imu_gyro: NDArray[np.float64]  # rad/s, IMU frame
    imu_accel: NDArray[np.float64]  # m/s², IMU frame (gravity included, as an accelerometer measures it)
    foot_touch: NDArray[np.float64]  # (left, right): 1 touching, 0 not

    def block(self, name: str) -> NDArray[np.float64]:
        v: NDArray[np.float64] = getattr(self, name)
        return v


class HybridController:
    """The reference gait and the policy's action on it, stepped ``frame_skip`` physics steps of ``dt`` at a time."""

    def __init__(
        self,
        gait: SampledGait,
        action: ActionConfig,
        observation: Sequence[str],
        q_lower: NDArray[np.float64],
        q_upper: NDArray[np.float64],
        frame_skip: int,
        q_home: NDArray[np.float64] | None = None,
    ) -> None:
        self.action = action
        self.observation_names = tuple(observation)
        self.q_lower, self.q_upper = q_lower, q_upper
        self.frame_skip = frame_skip
        self.bound = joint_bounds(action)
        self.n_actions = action.size
        #: The pose the pure action is centred on (default: the gait's standing start).
        self.q_home = (gait.q[0] if q_home is None else q_home).copy()
        self.reset(gait, 0.0)

    def reset(self, gait: SampledGait, command: float) -> None:
        """Start ``gait`` (commanded ``command`` m/s) from its first sample, with a zero action."""
        self.gait, self.command = gait, float(command)
        self.rk, self.rf = 0, 0.0  # the reference gait's time, in physics steps: index and fraction
        self.rate = 1.0  # the reference clock's rate now applied
        self.offset = self.action_offset(np.zeros(names.N_JOINTS))
        self.offset_before = self.offset  # the targets the last action's ramp started from (action.ramp)
        self.prev_action = np.zeros(self.n_actions)

    @property
    def reference_time(self) -> float:
        """Where the reference gait is now, s (the time since reset unless ``action.timing`` paced it)."""
        return (self.rk + self.rf) * self.gait.dt

    @property
    def reference_angles(self) -> NDArray[np.float64]:
        """The reference gait's joint angles at its clock now (the last sample once it has ended), rad."""
        return self.gait.q[min(self.rk, len(self.gait.q) - 1)]

    @property
    def standing_reference(self) -> NDArray[np.float64]:
        """The servo reference of a zero action at the gait's start: the pose to hold when the inputs go stale."""
        if self.action.mode == "pure":
            return self.q_home.copy()
        return np.minimum(np.maximum(self.gait.q[0], self.q_lower), self.q_upper)

    def action_offset(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint offsets (residual) or joint targets (pure) of the joint part of an action in [-1, 1]."""
        if self.action.mode == "residual":
            return a * self.bound
        return np.minimum(np.maximum(self.q_home + a * self.bound, self.q_lower), self.q_upper)

    def clock_rate(self, a: NDArray[np.float64]) -> float:
        timing = self.action.timing
        return 1.0 + timing * float(a[names.N_JOINTS]) if timing > 0 else 1.0

    def targets(
        self, a: NDArray[np.float64], latency_steps: int = 0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The servo references of the next ``frame_skip`` physics steps for action ``a`` (clipped to [-1, 1]),
        ``(frame_skip, 6)`` each: the previous action's for ``latency_steps`` steps, then this one's, on the reference
        gait (residual, its clock advancing at the old then the new rate, interpolated between samples) or alone
        (pure: the targets themselves, held with a zero reference velocity or ramped, :func:`ramp_targets`; the clock
        advancing at rate 1). Advances
        the reference clock and makes the action the previous action."""
        a = np.minimum(np.maximum(np.asarray(a, dtype=np.float64), -1.0), 1.0)
        new, old, rate = self.action_offset(a[: names.N_JOINTS]), self.offset, self.clock_rate(a)
        n, d, g = self.frame_skip, latency_steps, self.gait
        offsets = np.empty((n, names.N_JOINTS))
        offsets[:d], offsets[d:] = old, new
        before, self.offset_before = self.offset_before, old
        self.offset, self.prev_action = new, a
        if self.action.mode == "pure":  # the reference gait is only the clock (and the reward's): it runs at rate 1
            self.rk += n
            if self.action.ramp:
                return ramp_targets(before, old, new, d, n, g.dt, self.action.feed_forward)
            return offsets, np.zeros((n, names.N_JOINTS))
        rates = np.full(n, rate)
        rates[:d] = self.rate
        k, f, rk, rf = advance_clock(self.rk, self.rf, rates)
        frac = f[:, None]
        last = len(g.q) - 1
        k0 = np.minimum(k, last)
        k1 = np.minimum(k0 + 1, last)
        q = g.q[k0] + frac * (g.q[k1] - g.q[k0])
        qd = rates[:, None] * (g.qd[k0] + frac * (g.qd[k1] - g.qd[k0]))
        self.rk, self.rf = int(rk), float(rf)
        self.rate = rate
        return np.minimum(np.maximum(q + offsets, self.q_lower), self.q_upper), qd

    def observation(self, readings: Readings) -> NDArray[np.float32]:
        """The actor's observation: the configured blocks in order, each scaled by :data:`OBS_SCALE` (the IMU
        quaternion normalized)."""
        parts: list[NDArray[np.float64]] = []
        for name in self.observation_names:
            if name in SENSOR_BLOCKS:
                v = readings.block(name)
                if name == "imu_quat":
                    v = v / max(float(np.linalg.norm(v)), 1e-9)
            elif name == "prev_action":
                v = self.prev_action
            elif name == "command":
                v = np.array([self.command])
            elif name == "clock":
                phi = 2.0 * math.pi * self.gait.phase(self.reference_time)
                v = np.array([math.sin(phi), math.cos(phi)])
            else:  # gait_ref
                v = self.reference_angles
            parts.append(v * OBS_SCALE.get(name, 1.0))
        return np.concatenate(parts).astype(np.float32)
