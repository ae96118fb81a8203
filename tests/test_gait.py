"""Gait generation: swing curves, LIPM CoM, keyframe splines (eq. 2), start/stop joins, workspace errors."""

from __future__ import annotations

import numpy as np
import pytest

from biped.errors import GaitError
from biped.gait.com import PiecewiseCoM, com_position, periodic_com, transition_com
from biped.gait.generator import Gait, cycles_for, make_gait
from biped.gait.params import GaitParams, load_gait
from biped.gait.swing import blend, swing_height, swing_progress
from biped.robot.config import RobotConfig
from biped.sim.simulator import Simulator

DURATION = 4.0  # one cycle between start and stop


def _with(**update: float) -> GaitParams:
    return GaitParams.model_validate({**load_gait().model_dump(), **update})


@pytest.fixture(scope="module")
def gait(robot: RobotConfig) -> Gait:
    return make_gait(robot, load_gait(), DURATION)


def test_swing_curves_start_and_end_at_rest() -> None:
    s = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(swing_progress(s), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(swing_height(s, 0.03), [0.0, 0.03, 0.0])
    np.testing.assert_allclose(blend(s), [0.0, 0.5, 1.0])
    h = 1e-5
    for f in (swing_progress, lambda x: swing_height(x, 1.0)):
        for end in (h, 1.0 - h):  # slope and curvature vanish at both ends
            assert abs((f(end + h) - f(end - h)) / (2 * h)) < 1e-6
            assert abs((f(end + h) - 2 * f(end) + f(end - h)) / h**2) < 1e-2


def test_com_position_matches_mujoco(robot: RobotConfig) -> None:
    sim = Simulator(robot)
    q = np.array([-0.3, 0.6, -0.2, 0.1, 0.4, 0.3])
    sim.reset(q, x=0.2, pitch=0.1)
    w = sim.waist_pos()
    np.testing.assert_allclose(com_position(robot, w[0], w[2], 0.1, q), sim.com_pos()[[0, 2]], atol=1e-9)


def test_periodic_lipm_solves_the_pendulum_equation() -> None:
    T, v, omega, n = 1.0, 0.2, 4.0, 512
    t = np.arange(n) * T / n
    p = v * t + 0.03 * np.sin(2 * np.pi * t / T)
    com = periodic_com(p, T, v, omega)
    x, _, xdd = com.state(t)
    np.testing.assert_allclose(xdd, omega**2 * (x - p), atol=1e-9)
    # the analytic particular solution of a sinusoidal ZMP: amplitude omega²/(omega² + w²)
    w = 2 * np.pi / T
    np.testing.assert_allclose(x - v * t, 0.03 * omega**2 / (omega**2 + w**2) * np.sin(w * t), atol=1e-9)


def test_transition_reaches_its_end_state_within_the_bounds() -> None:
    omega = 4.8
    piece: PiecewiseCoM = transition_com(0.0, 1.0, omega, (0.0, 0.0), (0.05, 0.3), 0.0, -0.04, 0.09, p_first=0.0)
    x, v, a = piece.state(np.array([0.0, 1.0]))
    np.testing.assert_allclose([x[0], v[0]], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose([x[1], v[1]], [0.05, 0.3], atol=1e-3)
    assert np.all((piece.p >= -0.04 - 1e-9) & (piece.p <= 0.09 + 1e-9))
    np.testing.assert_allclose(a, omega**2 * (x - piece.p[[0, -1]]), atol=1e-9)
    with pytest.raises(GaitError, match="support polygon"):
        transition_com(0.0, 0.3, omega, (0.0, 0.0), (0.3, 1.5), 0.0, -0.04, 0.09, label="start")


def test_spline_passes_through_keyframes_and_is_periodic_c2(gait: Gait) -> None:
    keys, cycle = gait.cycle_keys, gait.reference.cycle
    np.testing.assert_allclose(cycle(keys.t), keys.q, atol=1e-12)
    T = gait.plan.T
    for nu in range(3):  # angle, velocity and acceleration close the cycle
        np.testing.assert_allclose(cycle(0.0, nu), cycle(T, nu), atol=1e-9)
    # C2 at every interior keyframe: one-sided second derivatives agree
    eps = 1e-9
    inner = keys.t[1:-1]
    np.testing.assert_allclose(cycle(inner - eps, 2), cycle(inner + eps, 2), atol=1e-5)
    assert len(keys.t) >= 40


def test_start_and_stop_join_the_cycle_without_jumps(gait: Gait) -> None:
    ref, eps = gait.reference, 1e-7
    assert np.all(ref(0.0, 1) == 0.0)
    for t_join in (ref.t_start, ref.t_stop):
        for nu in range(2):
            np.testing.assert_allclose(ref(t_join - eps, nu), ref(t_join + eps, nu), atol=1e-5)
    np.testing.assert_allclose(ref(ref.t_end + 0.5, 1), 0.0)
    np.testing.assert_allclose(ref(ref.t_end - eps), ref(ref.t_end + eps), atol=1e-6)
    np.testing.assert_allclose(ref(ref.t_end, 1), 0.0, atol=1e-9)
    # a dense look at the whole reference: no jump anywhere (finite differences stay bounded)
    t = np.arange(0.0, DURATION, 1e-3)
    assert np.max(np.abs(np.diff(ref(t), axis=0))) < 0.01


def test_plan_keeps_the_zmp_on_the_feet_and_the_swing_foot_up(gait: Gait, robot: RobotConfig) -> None:
    plan = gait.plan
    assert gait.zmp_error < 0.003  # whole-body ZMP of the spline reference within 3 mm of the plan
    t = np.arange(0.0, plan.t_end, 0.005)
    st = plan.world_state(t)
    d = robot.dimensions
    down = st.foot_z <= 1e-9
    heel = np.where(down, st.foot_x - d.heel_length, np.inf).min(axis=1)
    toe = np.where(down, st.foot_x + d.foot_length - d.heel_length, -np.inf).max(axis=1)
    assert np.all((st.zmp >= heel) & (st.zmp <= toe))
    assert np.max(st.foot_z) == pytest.approx(load_gait().step_height)
    # before the walk the robot stands still where it starts (finite differences at t = 0 look there)
    before = plan.world_state(np.array([-0.01, 0.0]))
    np.testing.assert_allclose(before.waist_x[0], before.waist_x[1], atol=1e-9)
    # footholds: half step, full strides, half step back beside the other foot
    left = plan.footholds[plan.footholds[:, 1] == 0, 2]
    right = plan.footholds[plan.footholds[:, 1] == 1, 2]
    np.testing.assert_allclose(np.diff(left)[:-1], 0.3)
    np.testing.assert_allclose(left[-1], right[-1])


def test_duration_sets_the_number_of_cycles() -> None:
    g = load_gait()
    assert cycles_for(g, 20.0) == 12
    with pytest.raises(GaitError, match="duration"):
        cycles_for(g, 2.0)


def test_unreachable_stride_fails_before_simulation_naming_the_limit(robot: RobotConfig) -> None:
    with pytest.raises(GaitError, match=r"stride_length = 0.9 m is out of reach.*at most 0\.\d+ m"):
        make_gait(robot, _with(stride_length=0.9), 20.0)
    straight = r"stride_length = 0.3 m is out of reach \(hip height 0.639 m.*at most 0\.0\d+ m"
    with pytest.raises(GaitError, match=straight):  # nearly straight legs: only a short stride
        make_gait(robot, _with(hip_height_ratio=0.999), 20.0)


def test_gait_params_reject_bad_values() -> None:
    from biped.configio import validate
    from biped.errors import ConfigError

    with pytest.raises(ConfigError, match="period"):
        validate(GaitParams, {"period": -1.3}, "gait")
    with pytest.raises(ConfigError, match="stride_length"):
        validate(GaitParams, {"stride_length": float("nan")}, "gait")
