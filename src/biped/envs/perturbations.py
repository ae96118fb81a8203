"""Perturbations of the robot and its world, applied to a compiled model between episodes: link masses, motor
strength, and pushes on the waist. The envs draw them; evaluation and robustness tests set them directly.

Each changer keeps the nominal values it started from, so a draw never compounds on the last one.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from biped.robot import names
from biped.robot.mjcf import servo_actuator_ids
from biped.sim.simulator import Simulator


class MassScaler:
    """Scales the mass and rotational inertia of every link of the robot (one factor per link)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.ids = np.array([model.body(n).id for n in names.LINK_NAMES])
        self.mass0 = model.body_mass[self.ids].copy()
        self.inertia0 = model.body_inertia[self.ids].copy()

    def apply(self, factors: NDArray[np.float64]) -> None:
        f = np.asarray(factors, dtype=float).reshape(len(self.ids))
        self.model.body_mass[self.ids] = self.mass0 * f
        self.model.body_inertia[self.ids] = self.inertia0 * f[:, None]


class MotorStrength:
    """Scales each servo's whole torque: stall torque (the drive's clamp and the joint's current limit), its gains
    and its back-EMF, as a weaker or stronger motor (torque constant ×s) would. The PID computes the same command;
    the joint receives s times the torque. Call :meth:`apply` after any change of the servo gains."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.drive = servo_actuator_ids(model)
        self.emf = np.array([model.actuator(a).id for a in names.BACK_EMF_ACTUATORS])
        self.joints = np.array([model.joint(j).id for j in names.JOINT_NAMES])
        self.gain0 = model.actuator_gainprm[self.drive, 0].copy()
        self.force0 = model.actuator_forcerange[self.drive].copy()
        self.emf0 = model.actuator_biasprm[self.emf].copy()
        self.actfrc0 = model.jnt_actfrcrange[self.joints].copy()
        self.scale = np.ones(names.N_JOINTS)

    def apply(self, factors: NDArray[np.float64], kp: NDArray[np.float64], kd: NDArray[np.float64]) -> None:
        s = np.asarray(factors, dtype=float).reshape(names.N_JOINTS)
        m = self.model
        m.actuator_gainprm[self.drive, 0] = self.gain0 * s
        m.actuator_biasprm[self.drive, 1] = -kp * s
        m.actuator_biasprm[self.drive, 2] = -kd * s
        m.actuator_forcerange[self.drive] = self.force0 * s[:, None]
        m.actuator_biasprm[self.emf] = self.emf0 * s[:, None]
        m.jnt_actfrcrange[self.joints] = self.actfrc0 * s[:, None]
        self.scale = s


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
    """Writes the active push (if any) into the waist's ``xfrc_applied`` before each physics step."""

    def __init__(self, sim: Simulator) -> None:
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
        self.sim.data.xfrc_applied[self.sim.waist_id, 0] = force
