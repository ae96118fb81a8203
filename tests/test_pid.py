"""PID: step response against an independent simulation, anti-windup, saturation, gains config."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from biped.control.pid import PIDController, PIDGains, load_gains
from biped.errors import ConfigError


def _single(kp: float, ki: float, kd: float, limit: float = 1e9, dt: float = 1e-4) -> PIDController:
    return PIDController(PIDGains(np.array([kp]), np.array([ki]), np.array([kd])), [limit], dt)


def test_table_ii_defaults() -> None:
    g = load_gains().arrays()
    np.testing.assert_array_equal(g.kp, [60, 60, 20, 60, 60, 20])
    np.testing.assert_array_equal(g.ki, [10, 5, 4, 10, 5, 4])
    np.testing.assert_array_equal(g.kd, [20, 10, 8, 20, 10, 8])


def test_step_response_matches_ode_solution() -> None:
    """Unit-inertia joint I·q̈ = u under PID to a unit step, against scipy's ODE solver of the closed loop."""
    inertia, kp, ki, kd, dt = 0.05, 60.0, 10.0, 20.0, 1e-4
    pid = _single(kp, ki, kd, dt=dt)
    q, qd, ts, qs = 0.0, 0.0, [], []
    for k in range(int(1.0 / dt)):
        u = pid([1.0], [q], [0.0], [qd])[0]
        qd += u / inertia * dt  # semi-implicit Euler, as MuJoCo steps
        q += qd * dt
        ts.append((k + 1) * dt)
        qs.append(q)

    def closed_loop(_t: float, s: np.ndarray) -> list[float]:
        pos, vel, integ = s
        return [vel, (kp * (1 - pos) + ki * integ - kd * vel) / inertia, 1 - pos]

    ref = solve_ivp(closed_loop, (0, 1.0), [0.0, 0.0, 0.0], t_eval=ts, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(qs, ref.y[0], atol=2e-3)
    assert abs(qs[-1] - 1.0) < 0.05


def test_saturation_and_anti_windup() -> None:
    pid = _single(kp=10.0, ki=100.0, kd=0.0, limit=2.0, dt=0.01)
    # a huge persistent error: output saturates and the integrator stops at its clamp, limit/ki
    for _ in range(1000):
        u = pid([10.0], [0.0], [0.0], [0.0])
        assert abs(u[0]) <= 2.0
    assert u[0] == pytest.approx(2.0)
    assert pid.integral[0] == pytest.approx(2.0 / 100.0)
    # the stored integral is at most one limit's worth: a reversed error of 1 rad (kp·e = -10) reverses the output
    assert pid([-1.0], [0.0], [0.0], [0.0])[0] < 0.0


def test_integral_removes_steady_state_error() -> None:
    pid = _single(kp=20.0, ki=40.0, kd=2.0, dt=1e-3)
    q, qd, load = 0.0, 0.0, -3.0  # constant disturbance torque, e.g. gravity
    for _ in range(20000):
        u = pid([0.5], [q], [0.0], [qd])[0]
        qd += (u + load) / 0.05 * 1e-3
        q += qd * 1e-3
    assert q == pytest.approx(0.5, abs=1e-4)


def test_bad_gains_file(tmp_path: Path) -> None:
    p = tmp_path / "g.yaml"
    p.write_text("hip: {kp: .nan, ki: 1, kd: 1}\nknee: {kp: 1, ki: 1, kd: 1}\nankle: {kp: 1, ki: 1, kd: 1}\n")
    with pytest.raises(ConfigError, match=r"hip\.kp.*finite"):
        load_gains(p)
    p.write_text("hip: {kp: -1, ki: 1, kd: 1}\nknee: {kp: 1, ki: 1, kd: 1}\nankle: {kp: 1, ki: 1, kd: 1}\n")
    with pytest.raises(ConfigError, match=r"hip\.kp = -1: Input should be greater than or equal to 0"):
        load_gains(p)
