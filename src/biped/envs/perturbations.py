"""Perturbations of the robot and its world, applied to a compiled model between episodes: link masses (and a
payload), motor strength, the floor's incline, and pushes on the waist. The envs draw them; evaluation and
robustness tests set them directly.

Each changer keeps the nominal values it started from, so a draw never compounds on the last one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from biped.control.pid import PIDGains
from biped.errors import ConfigError
from biped.robot import names
from biped.robot.mjcf import servo_actuator_ids, strengthened_servo_rows
from biped.sim.engines import Physics
from biped.sim.simulator import Simulator


class MassScaler:
    """Scales the mass and rotational inertia of every link of the robot (one factor per link) and adds a payload
    (a point mass at the waist's centre of mass). With ``data``, MuJoCo's mass-dependent constants (subtree masses,
    which the CoM sensors divide by, and the constraint solver's inverse weights) are recomputed with
    ``mj_setConst``, which overwrites ``data``'s state: apply before a reset (or see :class:`Perturbed`)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None) -> None:
        self.model, self.data = model, data
        self.ids = np.array([model.body(n).id for n in names.LINK_NAMES])
        self.waist = model.body(names.WAIST).id
        self.mass0 = model.body_mass[self.ids].copy()
        self.inertia0 = model.body_inertia[self.ids].copy()

    def apply(self, factors: NDArray[np.float64], payload_kg: float = 0.0) -> None:
        f = np.asarray(factors, dtype=float).reshape(len(self.ids))
        self.model.body_mass[self.ids] = self.mass0 * f
        self.model.body_inertia[self.ids] = self.inertia0 * f[:, None]
        self.model.body_mass[self.waist] += payload_kg  # a point mass at the body's CoM adds no rotational inertia
        if self.data is not None:
            mujoco.mj_setConst(self.model, self.data)


#: The model fields of the servos that :class:`MotorStrength` scales, in :func:`strengthened_servo_rows`' order.
_SERVO_FIELDS = ("actuator_gainprm", "actuator_dynprm", "actuator_forcerange")


class MotorStrength:
    """Scales each servo's whole torque by ``s``, as a motor with ``s`` times the torque per volt would give: the PID's
    gains (the same error asks for ``s`` times the torque), the stall torque (the current limit) and the slope of the
    torque-speed line (the dcmotor's resistance ÷ ``s``); the no-load speed stays. Call :meth:`apply` after any
    change of the servo gains."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.drive = servo_actuator_ids(model)
        #: The servos' nominal parameter rows (the dcmotor's gains and resistance, its clamps, its current limit).
        self.nominal = (
            model.actuator_gainprm[self.drive].copy(),
            model.actuator_dynprm[self.drive].copy(),
            model.actuator_forcerange[self.drive].copy(),
        )
        self.scale = np.ones(names.N_JOINTS)

    def apply(self, factors: NDArray[np.float64], gains: PIDGains) -> None:
        s = np.asarray(factors, dtype=float).reshape(names.N_JOINTS)
        rows = strengthened_servo_rows(*self.nominal, self.model.actuator_actnum[self.drive], gains, s)
        for field, row in zip(_SERVO_FIELDS, rows, strict=True):
            getattr(self.model, field)[self.drive] = row
        self.scale = s


class NominalOnly:
    """Stands in for :class:`MassScaler` or :class:`MotorStrength` on an engine that has neither (PyBullet): it takes
    the nominal factors (all 1) and refuses any other."""

    def __init__(self, what: str, n: int, engine: str) -> None:
        self.what, self.engine = what, engine
        self.ids = np.arange(n)

    def apply(self, factors: NDArray[np.float64], *_: object) -> None:
        if not np.all(np.asarray(factors) == 1.0):
            raise ConfigError(f"the {self.engine} engine has no {self.what} randomization (its range must be [1, 1])")


class Incline:
    """Tilts the floor by ``deg`` degrees in the sagittal plane (+ uphill along +x) by turning gravity the other way:
    on a uniform incline, a flat floor under tilted gravity is the same physics, and no model is rebuilt. MuJoCo's
    world frame then stays the floor's: the env refers the IMU's orientation to gravity
    (:meth:`gravity_frame_quat`), as a real IMU reports it; its gyro and accelerometer (which feels the tilted
    gravity) need no change."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.g = float(np.linalg.norm(model.opt.gravity))
        self.deg = 0.0
        self.floor_quat = np.array([1.0, 0.0, 0.0, 0.0])  # the floor's frame in the gravity-aligned one

    def apply(self, deg: float) -> None:
        a = np.radians(deg)
        self.model.opt.gravity[:] = (-self.g * np.sin(a), 0.0, -self.g * np.cos(a))
        self.deg = float(deg)
        # the floor's frame is the gravity-aligned one pitched by -deg about y (an uphill's floor axis points up)
        self.floor_quat = np.array([np.cos(-0.5 * a), 0.0, np.sin(-0.5 * a), 0.0])

    def gravity_frame_quat(self, quat: NDArray[np.float64]) -> NDArray[np.float64]:
        """An orientation ``(w, x, y, z)`` in the floor's frame, referred to a gravity-aligned frame."""
        if self.deg == 0.0:
            return quat
        out = np.empty(4)
        mujoco.mju_mulQuat(out, self.floor_quat, np.asarray(quat, dtype=float))
        return out


class Level:
    """Stands in for :class:`Incline` on an engine without it (PyBullet): it takes 0° and refuses any other."""

    def __init__(self, engine: str) -> None:
        self.engine = engine
        self.deg = 0.0

    def apply(self, deg: float) -> None:
        if deg != 0.0:
            raise ConfigError(f"the {self.engine} engine has no incline randomization (its range must be [0, 0])")

    def gravity_frame_quat(self, quat: NDArray[np.float64]) -> NDArray[np.float64]:
        return quat


@dataclass(frozen=True)
class Push:
    """A horizontal force on the waist from ``t0`` for ``duration`` s; ``impulse`` N·s, + = forward."""

    t0: float
    duration: float
    impulse: float

    @property
    def force(self) -> float:
        return self.impulse / self.duration

    def active(self, t: float) -> bool:
        return self.t0 <= t < self.t0 + self.duration


def draw_pushes(
    rng: np.random.Generator, n: int, window: tuple[float, float], impulse: tuple[float, float], duration: float
) -> tuple[Push, ...]:
    """``n`` pushes at uniform random times in ``window`` (s, the push starts there), impulses uniform in
    ``impulse`` (N·s) with a random sign, sorted by time."""
    if n == 0 or window[1] <= window[0]:
        return ()
    t0 = np.sort(rng.uniform(window[0], window[1], n))
    mag = rng.uniform(impulse[0], impulse[1], n) if impulse[1] > impulse[0] else np.full(n, impulse[0])
    sign = rng.choice([-1.0, 1.0], n)
    return tuple(Push(float(t), duration, float(m * s)) for t, m, s in zip(t0, mag, sign, strict=True))


class PushApplier:
    """Puts the active push (if any) on the waist before each physics step (:meth:`Physics.push_waist`)."""

    def __init__(self, sim: Physics) -> None:
        self.sim = sim
        self.pushes: tuple[Push, ...] = ()
        self.force = 0.0

    def reset(self, pushes: tuple[Push, ...]) -> None:
        self.pushes = pushes
        self.set(0.0)

    def any_during(self, t0: float, t1: float) -> bool:
        """Whether a push acts at some time in ``[t0, t1)``."""
        return any(p.t0 < t1 and p.t0 + p.duration > t0 for p in self.pushes)

    def update(self, t: float) -> None:
        force = 0.0
        for p in self.pushes:
            if p.active(t):
                force += p.force
        if force != self.force:
            self.set(force)

    def set(self, force: float) -> None:
        self.force = force
        self.sim.push_waist(force)


@dataclass(frozen=True)
class Perturbation:
    """One fixed condition for every episode of an env (the robustness suite's cells): a payload on the waist
    (kg), every servo's strength scaled by ``motor_strength``, and, with ``push_impulse``, one push on the waist of
    that impulse (N·s, sign alternating with the episode) at a seeded random time of ``push_window`` (s)."""

    payload_kg: float = 0.0
    motor_strength: float = 1.0
    push_impulse: float = 0.0
    push_duration: float = 0.1
    push_window: tuple[float, float] = (3.0, 14.0)


class Perturbed(gym.Wrapper[Any, Any, Any, Any]):
    """Applies a :class:`Perturbation` to any of the biped's envs (the paper's or the walking task) after its own
    reset, with the same changers the walking task randomizes with. Pushes are applied on the control grid, so
    their impulse is exact for a duration that is a whole number of control steps."""

    def __init__(self, env: gym.Env[Any, Any], perturbation: Perturbation, seed: int = 0) -> None:
        super().__init__(env)
        base = env.unwrapped
        self.sim: Simulator = base.sim  # type: ignore[attr-defined]
        self.control_dt: float = base.control_dt  # type: ignore[attr-defined]
        self.gains = base.servos.gains  # type: ignore[attr-defined]
        self.p = perturbation
        self.masses = MassScaler(self.sim.model, self.sim.data)
        self.motors = MotorStrength(self.sim.model)
        self.rng = np.random.default_rng(seed)
        self.episode = 0
        self.push: Push | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        sim, p = self.sim, self.p
        if p.payload_kg:
            spec = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(sim.model, spec))
            mujoco.mj_getState(sim.model, sim.data, state, spec)
            self.masses.apply(np.ones(len(self.masses.ids)), p.payload_kg)
            mujoco.mj_setState(sim.model, sim.data, state, spec)
            sim.forward()
        if p.motor_strength != 1.0:
            self.motors.apply(np.full(names.N_JOINTS, p.motor_strength), self.gains)
        self.push = None
        if p.push_impulse:
            steps = np.arange(round(p.push_window[0] / self.control_dt), round(p.push_window[1] / self.control_dt))
            t0 = float(self.rng.choice(steps)) * self.control_dt
            sign = 1.0 if self.episode % 2 == 0 else -1.0
            self.push = Push(t0, p.push_duration, sign * p.push_impulse)
        self.episode += 1
        info = dict(info)
        info["perturbation"] = {
            "payload_kg": p.payload_kg,
            "motor_strength": p.motor_strength,
            "push": None if self.push is None else (self.push.t0, self.push.impulse),
        }
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self.push is not None:
            t = self.sim.time + 0.5 * self.sim.dt  # the control step about to run starts at sim.time
            self.sim.data.xfrc_applied[self.sim.waist_id, 0] = self.push.force if self.push.active(t) else 0.0
        return self.env.step(action)  # type: ignore[return-value]
