"""The ROS node's logic without ROS: command validation, waypoint interpolation, the sim core, the gains config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import ArrayLike

from biped.control.pid import GainsConfig, load_gains
from biped.robot.config import RobotConfig
from biped.robot.names import JOINT_NAMES, N_JOINTS
from biped.ros.command import CommandError, JointTrajectoryCommand, TrajectoryPoint, validate_command
from biped.ros.gains_config import PARAM_NAMES, gains_config_type, gains_to_params, params_to_gains
from biped.ros.gait_stream import StreamConfig, gait_window
from biped.ros.simloop import CROUCH, SimCore, SimState, run, steps_per_publish
from biped.ros.tracking import Hold, WaypointReference

SQUAT = np.array([-0.45, 0.9, -0.45] * 2)  # deeper crouch, feet still flat


def point(q: ArrayLike, t: float, qd: ArrayLike = ()) -> TrajectoryPoint:
    return TrajectoryPoint(positions=list(np.ravel(q)), time_from_start=t, velocities=list(np.ravel(qd)))


def squat_command(t_end: float = 1.0, **kw: float) -> JointTrajectoryCommand:
    return JointTrajectoryCommand(
        JOINT_NAMES, [point((CROUCH + SQUAT) / 2, t_end / 2), point(SQUAT, t_end)], stamp=kw.get("stamp", 0.0)
    )


# ----------------------------------------------------------------------------------------------- validation
def test_valid_command_is_reordered_to_joint_names() -> None:
    shuffled = list(reversed(JOINT_NAMES))
    q = np.arange(N_JOINTS, dtype=float) / 10
    cmd = JointTrajectoryCommand(shuffled, [point(q[::-1], 0.5, q[::-1] * 2)])
    v = validate_command(cmd)
    np.testing.assert_allclose(v.positions[0], q)
    assert v.velocities is not None
    np.testing.assert_allclose(v.velocities[0], 2 * q)
    np.testing.assert_allclose(v.times, [0.5])


def bad_commands() -> list[tuple[str, JointTrajectoryCommand, str]]:
    q = list(CROUCH)
    names = list(JOINT_NAMES)
    return [
        ("unknown joint", JointTrajectoryCommand([*names[:5], "left_toe"], [point(q, 1)]), "unknown joint.*left_toe"),
        ("missing joint", JointTrajectoryCommand(names[:5], [point(q[:5], 1)]), "missing joint.*right_ankle"),
        ("duplicate joint", JointTrajectoryCommand([*names[:5], names[0]], [point(q, 1)]), "duplicates: left_hip"),
        ("time equal", JointTrajectoryCommand(names, [point(q, 1), point(q, 1)]), "strictly increasing.*points\\[1\\]"),
        ("time decreasing", JointTrajectoryCommand(names, [point(q, 1), point(q, 0.5)]), "strictly increasing"),
        ("negative time", JointTrajectoryCommand(names, [point(q, -0.1)]), "time_from_start must be >= 0"),
        ("short positions", JointTrajectoryCommand(names, [point(q[:4], 1)]), "positions has 4 values; expected 6"),
        ("long velocities", JointTrajectoryCommand(names, [point(q, 1, [0.0] * 7)]), "velocities has 7.*0 or 6"),
        (
            "accelerations size",
            JointTrajectoryCommand(names, [TrajectoryPoint(q, 1.0, accelerations=[0.0])]),
            "accelerations has 1",
        ),
        ("effort size", JointTrajectoryCommand(names, [TrajectoryPoint(q, 1.0, effort=[0.0] * 3)]), "effort has 3"),
        (
            "velocities on some points",
            JointTrajectoryCommand(names, [point(q, 1, [0.0] * 6), point(q, 2)]),
            "every point or for none",
        ),
        ("nan position", JointTrajectoryCommand(names, [point([math.nan, *q[1:]], 1)]), "positions contains NaN"),
        ("inf velocity", JointTrajectoryCommand(names, [point(q, 1, [math.inf] + [0.0] * 5)]), "velocities contains"),
        ("nan time", JointTrajectoryCommand(names, [point(q, math.nan)]), "time_from_start contains NaN"),
        ("inf stamp", JointTrajectoryCommand(names, [point(q, 1)], stamp=math.inf), "header.stamp"),
    ]


@pytest.mark.parametrize(("label", "cmd", "message"), bad_commands(), ids=[b[0] for b in bad_commands()])
def test_bad_commands_are_rejected(label: str, cmd: JointTrajectoryCommand, message: str) -> None:
    with pytest.raises(CommandError, match=message):
        validate_command(cmd)


def test_empty_trajectory_is_a_valid_stop() -> None:
    v = validate_command(JointTrajectoryCommand(JOINT_NAMES, []))
    assert len(v) == 0


# ----------------------------------------------------------------------------------------------- interpolation
def test_linear_interpolation_without_velocities() -> None:
    v = validate_command(JointTrajectoryCommand(JOINT_NAMES, [point(np.ones(6), 1.0), point(np.full(6, 3.0), 2.0)]))
    ref = WaypointReference(v, now=10.0, q_now=np.zeros(6), qd_now=np.zeros(6))
    q, qd = ref.sample(10.5)
    np.testing.assert_allclose(q, 0.5)
    np.testing.assert_allclose(qd, 1.0)
    q, qd = ref.sample(11.5)
    np.testing.assert_allclose(q, 2.0)
    np.testing.assert_allclose(qd, 2.0)
    q, qd = ref.sample(12.5)  # after the end: hold the last point
    np.testing.assert_allclose(q, 3.0)
    np.testing.assert_allclose(qd, 0.0)


def test_hermite_interpolation_reproduces_a_cubic() -> None:
    """Waypoints with velocities sampled from a cubic polynomial give back that cubic between them."""
    c = np.array([0.3, -0.5, 0.2, 0.1])  # q(t) = c0 t^3 + c1 t^2 + c2 t + c3

    def f(t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.full(6, np.polyval(c, t)), np.full(6, np.polyval(np.polyder(c), t))

    pts = [point(f(t)[0], t, f(t)[1]) for t in (0.4, 0.8, 1.2)]
    ref = WaypointReference(validate_command(JointTrajectoryCommand(JOINT_NAMES, pts)), 0.0, *f(0.0))
    for t in np.linspace(0.0, 1.2, 13):
        q, qd = ref.sample(float(t))
        np.testing.assert_allclose(q, f(float(t))[0], atol=1e-12)
        np.testing.assert_allclose(qd, f(float(t))[1], atol=1e-12)


def test_stamped_points_in_the_past_are_dropped_or_rejected() -> None:
    v = validate_command(
        JointTrajectoryCommand(JOINT_NAMES, [point(np.ones(6), 0.5), point(np.full(6, 2.0), 1.0)], 4.0)
    )
    ref = WaypointReference(v, now=4.7, q_now=np.zeros(6), qd_now=np.zeros(6))
    assert ref.dropped == 1
    np.testing.assert_allclose(ref.sample(5.0)[0], 2.0)
    with pytest.raises(CommandError, match="lie in the past"):
        WaypointReference(v, now=5.5, q_now=np.zeros(6), qd_now=np.zeros(6))
    wall = validate_command(JointTrajectoryCommand(JOINT_NAMES, [point(np.ones(6), 0.5)], 1.7e9))  # a wall clock
    with pytest.raises(CommandError, match="ahead of simulation time"):
        WaypointReference(wall, now=12.0, q_now=np.zeros(6), qd_now=np.zeros(6))


# ----------------------------------------------------------------------------------------------- sim core
@pytest.fixture
def core(robot: RobotConfig) -> SimCore:
    c = SimCore(robot, load_gains())
    c.step(200)  # settle
    return c


def test_core_tracks_a_squat(core: SimCore) -> None:
    core.command(squat_command(1.0))
    errs = []
    for _ in range(15):
        core.step(100)
        s = core.snapshot()
        errs.append(np.abs(s.q_ref - s.q).max())
    np.testing.assert_allclose(s.q_ref, SQUAT)
    assert max(errs) < 0.05  # PID tracking within the paper's RMSE bound throughout
    assert np.abs(s.q - SQUAT).max() < 0.05


@pytest.mark.parametrize(("label", "cmd", "message"), bad_commands()[:3] + bad_commands()[6:7])
def test_core_rejects_and_holds(core: SimCore, label: str, cmd: JointTrajectoryCommand, message: str) -> None:
    core.command(squat_command(2.0))
    core.step(500)  # half way down
    q_mid = core.snapshot().q
    with pytest.raises(CommandError, match=message):
        core.command(cmd)
    assert isinstance(core.reference, Hold)
    np.testing.assert_allclose(core.reference.q, q_mid)
    core.step(1000)
    s = core.snapshot()
    np.testing.assert_allclose(s.q_ref, q_mid)
    # held where it was (within the PID's sag under load), not carried on down to the squat
    assert np.abs(s.q - q_mid).max() < 0.04
    assert np.abs(s.q - SQUAT).max() > 0.15
    assert core.rejected == 1 and core.accepted == 1


def test_core_uses_new_gains(core: SimCore) -> None:
    """With ki = kd = 0 the motor torque is exactly kp times the error of the step's start state, plus the back-EMF
    of the start velocity less its feed-forward cancellation at the reference velocity."""
    g = load_gains().model_dump()
    g["hip"] = {"kp": 7.0, "ki": 0.0, "kd": 0.0}
    core.set_gains(GainsConfig.model_validate(g))
    q_before, qd_before = core.sim.joint_pos(), core.sim.joint_vel()
    ref, qd_ref = core.reference.sample(core.time)
    core.step(1)
    tau = core.sim.joint_torque()
    b = core.robot.back_emf_damping
    expected = 7.0 * (ref - q_before) + b * (qd_ref - qd_before)
    np.testing.assert_allclose(tau[[0, 3]], expected[[0, 3]], rtol=1e-12, atol=1e-12)


def test_run_paces_and_counts(core: SimCore) -> None:
    wall = [0.0]
    slept: list[float] = []

    def clock() -> float:
        return wall[0]

    def sleep(dt: float) -> None:
        slept.append(dt)
        wall[0] += dt

    states: list[SimState] = []
    t0 = core.time
    n = run(core, states.append, publish_rate_hz=50, realtime_factor=2.0, duration=0.2, clock=clock, sleep=sleep)
    assert n == len(states) == 11  # the start plus one every 20 ms
    np.testing.assert_allclose(np.diff([s.t for s in states]), 0.02)
    assert states[-1].t == pytest.approx(t0 + 0.2)
    assert wall[0] == pytest.approx(0.1)  # twice as fast as real time
    assert steps_per_publish(0.001, 100.0) == 10
    with pytest.raises(ValueError, match="publish rate"):
        steps_per_publish(0.001, 2000.0)


# ----------------------------------------------------------------------------------------------- gains config
def test_gains_config_type_round_trips() -> None:
    gains = load_gains()
    cfg = gains_config_type(gains)
    assert (
        set(cfg.defaults)
        == set(PARAM_NAMES)
        == {f"{k}_{t}" for k in ("hip", "knee", "ankle") for t in ["kp", "ki", "kd"]}
    )
    assert cfg.defaults["hip_kp"] == 60.0 and cfg.defaults["ankle_ki"] == 4.0  # paper Table II
    assert all(cfg.min[n] == 0.0 and cfg.max[n] >= cfg.defaults[n] for n in PARAM_NAMES)
    assert cfg.all_level == 1
    assert params_to_gains({**gains_to_params(gains), "groups": {}}) == gains
    names = [p["name"] for p in cfg.config_description["parameters"]]
    assert names == list(PARAM_NAMES)


def test_gains_config_matches_dynamic_reconfigure_encoding() -> None:
    """The description encodes into dynamic_reconfigure's messages like a catkin-generated one."""
    encoding = pytest.importorskip("dynamic_reconfigure.encoding")
    cfg = gains_config_type(load_gains())
    msg = encoding.encode_description(cfg)
    assert [p.name for p in msg.groups[0].parameters] == list(PARAM_NAMES)
    assert {d.name: d.value for d in msg.dflt.doubles}["knee_kd"] == 10.0
    assert {d.name: d.value for d in msg.max.doubles}["hip_kp"] == 600.0


# ----------------------------------------------------------------------------------------------- gait stream
def _wave(t: ArrayLike, nu: int = 0) -> np.ndarray:
    """A smooth stand-in for the gait: a 1 Hz squat-and-rise around the crouch."""
    ta = np.asarray(t, dtype=float)[..., None]
    amp, w = np.array([-0.1, 0.2, -0.1] * 2), 2 * np.pi
    if nu == 0:
        return CROUCH + amp * np.sin(w * ta)
    return amp * w * np.cos(w * ta)


def test_gait_window_timing() -> None:
    cfg = StreamConfig(horizon=0.5, point_interval=0.05, period=0.2, lead=0.1, transition=1.0)
    first = gait_window(_wave, gait_t0=11.0, now=10.0, cfg=cfg)
    assert first.stamp == 11.0  # nothing before gait time 0
    assert [p.time_from_start for p in first.points] == pytest.approx(np.arange(11) * 0.05)
    np.testing.assert_allclose(first.points[3].positions, _wave(0.15))
    np.testing.assert_allclose(first.points[3].velocities, _wave(0.15, 1))
    later = gait_window(_wave, gait_t0=11.0, now=12.0, cfg=cfg, t_end=1.3)
    assert later.stamp == pytest.approx(12.1)
    assert later.stamp + later.points[-1].time_from_start == pytest.approx(12.3)  # clipped at gait time 1.3
    validate_command(first)
    validate_command(later)
    with pytest.raises(ValueError, match="horizon"):
        StreamConfig(horizon=0.2, period=0.2, lead=0.1)


def test_streamed_windows_reproduce_the_gait(core: SimCore) -> None:
    """Overlapping windows sent every period: the reference the PID tracks is the gait, seamlessly."""
    cfg = StreamConfig()
    gait_t0 = core.time + cfg.transition
    worst = 0.0
    next_send = core.time
    while core.time < gait_t0 + 2.0:
        if core.time >= next_send - 1e-9:
            core.command(gait_window(_wave, gait_t0, core.time, cfg))
            next_send = core.time + cfg.period
        core.step(round(0.01 / core.sim.dt))  # 10 ms between checks
        s = core.snapshot()
        if s.t > gait_t0:
            worst = max(worst, float(np.abs(s.q_ref - _wave(s.t - gait_t0)).max()))
    assert worst < 1e-4  # Hermite through 50 Hz samples of position and velocity
    assert core.accepted == 15 and core.rejected == 0  # one every 0.25 s over 3.5 s, and the first


def test_gain_changes_from_the_command_line() -> None:
    from biped.cli.ros import parse_gain_changes
    from biped.errors import BipedError

    assert parse_gain_changes(["hip_kp=45", "ankle_kd=6.5"]) == {"hip_kp": 45.0, "ankle_kd": 6.5}
    for bad, message in [
        ("hip_kq=3", "NAME one of hip_kp"),
        ("hip_kp", "NAME=VALUE"),
        ("hip_kp=-1", r"\[0, 600\]"),
        ("knee_ki=abc", "knee_ki must be a number"),
        ("kd_kp=nan", "NAME one of"),
    ]:
        with pytest.raises(BipedError, match=message):
            parse_gain_changes([bad])


def test_cli_without_a_master_is_a_one_line_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rosgraph")
    import socket

    from biped.cli.main import main

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setenv("ROS_MASTER_URI", f"http://127.0.0.1:{port}")
    for argv in (["ros", "sim", "--duration", "1"], ["ros", "gains", "hip_kp=50"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "no ROS master at" in err
    with pytest.raises(SystemExit) as exc:
        main(["ros", "sim", "stray"])
    assert exc.value.code == 2
    assert "only ROS remappings NAME:=VALUE" in capsys.readouterr().err
