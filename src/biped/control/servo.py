"""The joints' PID (paper eq. 3) run inside MuJoCo's step: one command per control step, no Python per physics step.

``u = kp·e + ki·∫e dt + kd·ė`` with ``e = q_ref - q`` and ``ė = q̇_ref - q̇`` is split between MuJoCo and Python:

- **P and D** are the drive actuator's bias (``biasprm = [0, -kp, -kd]``, :mod:`biped.robot.mjcf`), evaluated by
  MuJoCo at every physics step and integrated *implicitly* by ``implicitfast``, so stiff gains stay stable with a
  small armature and a coarse timestep;
- **the reference and I** go in through ``ctrl = kp·q_ref + (kd + b)·q̇_ref + ki·I (+ τ_ff)``, written once per
  command, where ``b·q̇_ref`` (``b`` = stall torque / no-load speed) is the velocity feed-forward that cancels the
  motor's back-EMF at the reference speed, as a servo's firmware does (Dynamixel: "Feedforward 1st Gain"); without
  it the back-EMF acts as extra damping that makes the tracking lag (``back_emf_compensation=False`` turns it
  off; the RL env's references have ``q̇_ref = 0``, where it changes nothing);
- **I** (the error integral) is advanced after each command, over the steps it was held, by the trapezoidal rule on
  the errors before and after, with the same anti-windup as :class:`biped.control.pid.PIDController`: conditional
  integration (freeze while the output is saturated in the direction of the error) and a clamp of the integral's
  own contribution to the torque limit. Holding I for one command (20 ms in the RL env) is the only approximation;
  ``tests/test_servo.py`` bounds its effect against the Python PID at 0.1 ms.

The drive's clamp at ± the stall torque is the voltage limit; the motor's back-EMF and current limit are separate
actuators and a joint limit in the model, so what reaches the joint obeys the servo's torque-speed line.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains
from biped.robot import names
from biped.robot.mjcf import set_servo_gains
from biped.sim.simulator import Simulator

SubstepHook = Callable[[Simulator], None]


class JointServos:
    """The six servos of a :class:`Simulator`, tracking joint references with the PID inside MuJoCo's step."""

    def __init__(self, sim: Simulator, gains: PIDGains, back_emf_compensation: bool = True) -> None:
        self.sim = sim
        self._ids = sim.servo_ids
        self.limit = sim.robot.effort_limit
        #: Velocity feed-forward ``b·qd_ref`` that cancels the back-EMF at the reference speed (N·m·s/rad).
        self.velocity_ff = sim.robot.back_emf_damping if back_emf_compensation else np.zeros(names.N_JOINTS)
        self.integral = np.zeros(names.N_JOINTS)
        self.gains = gains
        self.set_gains(gains)

    def set_gains(self, gains: PIDGains) -> None:
        """New gains from the next command on (live tuning); the integral state is kept."""
        self.gains = gains
        self._i_max = gains.integral_limit(self.limit)
        set_servo_gains(self.sim.model, gains.kp, gains.kd)

    def reset(self) -> None:
        self.integral[:] = 0.0

    def track(
        self,
        q_ref: ArrayLike,
        qd_ref: ArrayLike | None = None,
        n: int = 1,
        tau_ff: ArrayLike | None = None,
        hook: SubstepHook | None = None,
    ) -> None:
        """Hold the reference ``(q_ref, qd_ref)`` (rad, rad/s; ``qd_ref`` None = 0) and the feed-forward ``tau_ff``
        (N·m) for ``n`` physics steps, then advance the integral. ``hook(sim)``, if given, runs after every physics
        step (the steps are then taken one C call each; the physics is the same)."""
        g, sim = self.gains, self.sim
        q_ref = np.asarray(q_ref, dtype=float)
        ff = None if tau_ff is None else np.asarray(tau_ff, dtype=float)
        e0 = q_ref - sim.joint_pos()
        if qd_ref is not None:
            qd_ref = np.asarray(qd_ref, dtype=float)
        sim.data.ctrl[self._ids] = reference_drive(g, self.velocity_ff, self.integral, q_ref, qd_ref, ff)
        if hook is None:
            sim.advance(n)
        else:
            for _ in range(n):
                sim.advance(1)
                hook(sim)
        e1 = q_ref - sim.joint_pos()
        ed1 = -sim.joint_vel() if qd_ref is None else qd_ref - sim.joint_vel()
        u_pd = g.kp * e1 + g.kd * ed1
        if ff is not None:
            u_pd += ff
        self._integrate(e0, e1, u_pd, n * sim.dt)

    def track_each(self, q_refs: NDArray[np.float64], qd_refs: NDArray[np.float64]) -> None:
        """One physics step per row of ``q_refs``/``qd_refs`` (``(n, 6)``): the same arithmetic as ``n`` calls of
        ``track(q_refs[k], qd_refs[k], 1)``, bit for bit, with the per-call overhead taken out (the walking env
        feeds the spline reference at the physics rate through this)."""
        import mujoco

        g, sim = self.gains, self.sim
        model, data = sim.model, sim.data
        qpos, qvel, qa, da = data.qpos, data.qvel, sim.qadr, sim.dofadr
        ctrl_view, ids = data.ctrl, self._ids
        kp, ki, kd, limit, i_max = g.kp, g.ki, g.kd, self.limit, self._i_max
        kd_ff = g.kd + self.velocity_ff
        half_dt = 0.5 * sim.dt
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        integral = self.integral
        for q_ref, qd_ref in zip(q_refs, qd_refs, strict=True):
            e0 = q_ref - qpos[qa]
            ctrl = kp * q_ref + ki * integral
            ctrl += kd_ff * qd_ref
            ctrl_view[ids] = ctrl
            step2(model, data)
            step1(model, data)
            e1 = q_ref - qpos[qa]
            u_pd = kp * e1 + kd * (qd_ref - qvel[da])
            trial = integral + half_dt * (e0 + e1)
            u_trial = u_pd + ki * trial
            windup = (np.abs(u_trial) > limit) & (u_trial * e1 > 0)
            integral = np.minimum(np.maximum(np.where(windup, integral, trial), -i_max), i_max)
        self.integral = integral

    def _integrate(
        self, e0: NDArray[np.float64], e1: NDArray[np.float64], u_pd: NDArray[np.float64], duration: float
    ) -> None:
        self.integral = advance_integral(self.integral, e0, e1, u_pd, duration, self.gains.ki, self.limit, self._i_max)


def reference_drive(
    gains: PIDGains,
    velocity_ff: NDArray[np.float64],
    integral: NDArray[np.float64],
    q_ref: NDArray[np.float64],
    qd_ref: NDArray[np.float64] | None,
    tau_ff: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """The servo drive's reference part, ``kp·q_ref + ki·I + (kd + b)·q̇_ref + τ_ff`` (N·m; ``qd_ref`` and ``tau_ff``
    None = 0): the PID torque is this minus ``kp·q + kd·q̇``, which each engine applies at its own step."""
    ctrl = gains.kp * q_ref + gains.ki * integral
    if qd_ref is not None:
        ctrl += (gains.kd + velocity_ff) * qd_ref
    if tau_ff is not None:
        ctrl += tau_ff
    return ctrl


def advance_integral(
    integral: NDArray[np.float64],
    e0: NDArray[np.float64],
    e1: NDArray[np.float64],
    u_pd: NDArray[np.float64],
    duration: float,
    ki: NDArray[np.float64],
    limit: NDArray[np.float64],
    i_max: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The error integral after ``duration`` seconds from error ``e0`` to ``e1`` (trapezoidal rule), with the
    anti-windup of :class:`biped.control.pid.PIDController`: unchanged where the output ``u_pd + ki·I`` is saturated
    in the direction of the error, and the integral's own contribution clamped to ``limit`` (``i_max = limit/ki``)."""
    trial = integral + (0.5 * duration) * (e0 + e1)
    u_trial = u_pd + ki * trial
    # saturated in the direction of the error: |u| over the limit with u and e of the same sign
    windup = (np.abs(u_trial) > limit) & (u_trial * e1 > 0)
    return np.minimum(np.maximum(np.where(windup, integral, trial), -i_max), i_max)
