"""The joints' servos: the paper's PID (eq. 3, Table II) run by MuJoCo's ``dcmotor`` controller inside ``mj_step``.

``tau = kp·e + ki·x_I + kd·ė + tau_ff`` with ``e = q_ref - q`` and ``ė = q̇_ref - q̇`` is computed by MuJoCo at every
physics step (:mod:`biped.robot.mjcf`): the error integral ``x_I`` is the actuator's activation, clamped to
``± stall/ki`` (the anti-windup: the integral alone never asks for more than the stall torque), and the motor's
voltage and current limits shape what reaches the joint. Python writes only the references, once per command:
``ctrl = (q_ref, q̇_ref, tau_ff)`` per servo. The paper's PID of :class:`biped.control.pid.PIDController` is the
same law, stepped in Python (``tests/test_servo.py`` compares the two).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains
from biped.robot.mjcf import servo_actuator_ids, servo_ctrl_slices, set_servo_gains
from biped.sim.simulator import Simulator

SubstepHook = Callable[[Simulator], None]


class JointServos:
    """The six servos of a :class:`Simulator`, tracking joint references with MuJoCo's PID."""

    def __init__(self, sim: Simulator, gains: PIDGains) -> None:
        self.sim = sim
        self._pos, self._vel, self._ff = servo_ctrl_slices(sim.model)
        ids = servo_actuator_ids(sim.model)
        #: Which servos carry an integral (the model's ``ki > 0``) and its activation slot (the dcmotor's last).
        self._has_integral = sim.model.actuator_actnum[ids] > 0
        self._act = (sim.model.actuator_actadr[ids] + sim.model.actuator_actnum[ids] - 1)[self._has_integral]
        self.gains = gains
        self.set_gains(gains)

    @property
    def integral(self) -> NDArray[np.float64]:
        """The servos' error integrals ``x_I`` now, rad·s (``JOINT_NAMES`` order; 0 where the servo has none)."""
        out = np.zeros(len(self._has_integral))
        out[self._has_integral] = self.sim.data.act[self._act]
        return out

    def set_gains(self, gains: PIDGains) -> None:
        """New gains from the next physics step on (live tuning); the integral state is kept."""
        self.gains = gains
        set_servo_gains(self.sim.model, gains.kp, gains.kd, gains.ki)

    def reset(self) -> None:
        """Zero the integrals (``Simulator.reset`` zeroes them too)."""
        self.sim.data.act[self._act] = 0.0

    def command(self, q_ref: ArrayLike, qd_ref: ArrayLike | None = None, tau_ff: ArrayLike | None = None) -> None:
        """Write the references (rad, rad/s; None = 0) and the torque feed-forward (N·m; None = 0)."""
        ctrl = self.sim.data.ctrl
        ctrl[self._pos] = q_ref
        ctrl[self._vel] = 0.0 if qd_ref is None else qd_ref
        ctrl[self._ff] = 0.0 if tau_ff is None else tau_ff

    def track(
        self,
        q_ref: ArrayLike,
        qd_ref: ArrayLike | None = None,
        n: int = 1,
        tau_ff: ArrayLike | None = None,
        hook: SubstepHook | None = None,
    ) -> None:
        """Hold the reference ``(q_ref, qd_ref)`` and the feed-forward ``tau_ff`` for ``n`` physics steps.
        ``hook(sim)``, if given, runs after every physics step (the steps are then taken one C call each; the physics
        is the same)."""
        self.command(q_ref, qd_ref, tau_ff)
        sim = self.sim
        if hook is None:
            sim.advance(n)
        else:
            for _ in range(n):
                sim.advance(1)
                hook(sim)

    def track_each(self, q_refs: NDArray[np.float64], qd_refs: NDArray[np.float64]) -> None:
        """One physics step per row of ``q_refs``/``qd_refs`` (``(n, 6)``): the same physics as ``n`` calls of
        ``track(q_refs[k], qd_refs[k], 1)`` (the walking env feeds the spline reference at the physics rate)."""
        sim = self.sim
        model, data = sim.model, sim.data
        ctrl, pos, vel, ff = data.ctrl, self._pos, self._vel, self._ff
        ctrl[ff] = 0.0
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        for q_ref, qd_ref in zip(q_refs, qd_refs, strict=True):
            ctrl[pos] = q_ref
            ctrl[vel] = qd_ref
            step2(model, data)
            step1(model, data)
