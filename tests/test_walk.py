"""The spline walk in simulation (a few seconds), its reproducibility, the CLI and the video."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from biped.control.pid import load_gains
from biped.eval.walk import FALL_HEIGHT_FRACTION, FALL_TILT_RAD, WalkResult, run_walk
from biped.gait.params import load_gait
from biped.robot.config import RobotConfig, load_robot
from biped.robot.mjcf import build_model
from biped.sim.render import render_video

SHORT = 4.0  # s: stand, half step, one step, half step back, stand


@pytest.fixture(scope="module")
def walk(robot: RobotConfig) -> WalkResult:
    return run_walk(robot, load_gait(), load_gains(), duration=SHORT)


@pytest.mark.parametrize("scale", [0.85, 1.15])
def test_the_gait_follows_legs_of_another_length(robot: RobotConfig, scale: float) -> None:
    """The gait's hip height is a share of the legs: on thighs and shanks 15 % shorter or longer the same gait
    config walks with the hips at that share of the new legs, and tracks as well."""
    other = robot.with_legs_scaled(scale)
    gait = load_gait()
    res = run_walk(other, gait, load_gains(), duration=SHORT)
    assert not res.metrics["fell"], res.metrics["fall_reason"]
    assert res.metrics["commanded"]["hip_height_m"] == pytest.approx(gait.hip_height_ratio * other.leg_length)
    assert other.leg_length == pytest.approx(scale * 0.6 + 0.04)
    assert max(res.metrics["rmse_rad"].values()) < 0.05


def test_short_walk_stays_up_and_tracks_within_the_paper_bound(walk: WalkResult) -> None:
    m = walk.metrics
    assert not m["fell"], m["fall_reason"]
    assert walk.trajectory.t[-1] == pytest.approx(SHORT)
    assert max(m["rmse_rad"].values()) < 0.05  # paper §V-A: RMSE <= 0.05 rad
    # three steps forward: the feet end side by side one stride ahead of the start
    planned = walk.gait.plan.x_final
    assert planned == pytest.approx(0.3)
    assert m["distance_m"] == pytest.approx(planned, abs=0.03)
    np.testing.assert_allclose(walk.trajectory.sole_pos[-1, :, 0], planned, atol=0.03)
    assert m["touchdowns"] == {"left": 2, "right": 1}
    assert m["foot_placement_error_m"] < 0.03
    assert walk.qpos_frames.shape == (round(SHORT * walk.fps) + 1, 9)


def test_the_first_sample_holds_no_torque_and_the_peak_is_the_walks(robot: RobotConfig, walk: WalkResult) -> None:
    """At t = 0 no step has applied a torque yet: the reset's servo evaluation at ctrl = 0 (stall torque on every
    bent joint) must not reach the trajectory, whose peak torque would then be the stall clamp instead of the
    walk's."""
    tau = walk.trajectory.torque
    np.testing.assert_array_equal(tau[0], 0.0)
    assert np.abs(tau[1:]).max() > 1.0  # the servos do carry the robot
    assert max(walk.metrics["peak_torque_nm"].values()) < 0.8 * robot.effort_limit.min()


def test_same_config_gives_identical_metrics(robot: RobotConfig, walk: WalkResult) -> None:
    again = run_walk(robot, load_gait(), load_gains(), duration=SHORT, record_video=False)
    assert json.dumps(again.metrics) == json.dumps(walk.metrics)


def test_feedforward_tightens_tracking(robot: RobotConfig, walk: WalkResult) -> None:
    ff = run_walk(robot, load_gait(), load_gains(), duration=SHORT, feedforward=True, record_video=False)
    assert not ff.metrics["fell"]
    assert max(ff.metrics["rmse_rad"].values()) < 0.5 * max(walk.metrics["rmse_rad"].values())


def _roll_pitch(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Waist roll and pitch (rad) of ``(w, x, y, z)`` rows, ZYX as ``Simulator.waist_rpy``."""
    w, x, y, z = quat.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return roll, np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))


def test_planar_walk_reports_no_fall(walk: WalkResult) -> None:
    assert walk.fall_time is None and walk.fall_reason is None
    assert walk.metrics["fell"] is False and walk.metrics["fall_reason"] is None
    assert walk.metrics["fall_time_s"] is None
    assert walk.metrics["duration_s"] == pytest.approx(SHORT)


def test_free_mount_walk_falls_and_reports_when_and_why(robot: RobotConfig) -> None:
    """Without the planar constraint the open-loop spline walk tips over within the short run; the fall is reported
    once, at the first sample where the fall test fires, with a reason that the recorded state bears out."""
    gait = load_gait()
    res = run_walk(robot, gait, load_gains(), duration=SHORT, mount="free", record_video=False)
    traj, m = res.trajectory, res.metrics
    assert res.mount == "free"
    assert np.all(np.isfinite(traj.q))
    assert res.fall_time is not None and res.fall_reason is not None
    assert 0.5 < res.fall_time < SHORT
    assert m["fell"] is True and m["fall_time_s"] == res.fall_time and m["fall_reason"] == res.fall_reason
    assert traj.t[-1] == pytest.approx(res.fall_time)  # the run stopped at the fall
    assert m["duration_s"] == pytest.approx(res.fall_time - traj.t[0])
    roll, pitch = _roll_pitch(traj.waist_quat)
    tilt = np.maximum(np.abs(roll), np.abs(pitch))
    low = traj.waist_pos[:, 2] < FALL_HEIGHT_FRACTION * gait.hip_height(robot)
    fallen = (tilt > FALL_TILT_RAD) | low
    if res.fall_reason.startswith("waist tilted"):
        assert tilt[-1] > FALL_TILT_RAD
    elif res.fall_reason.startswith("waist height"):
        assert low[-1]
    else:
        assert res.fall_reason == "a body other than a foot touched the ground", res.fall_reason
    assert not fallen[:-1].any()  # nothing before the reported sample met the fall test


def test_render_video_writes_an_mp4(robot: RobotConfig, tmp_path: Path) -> None:
    model = build_model(robot, "planar")
    frames = np.tile(model.qpos0, (4, 1))
    frames[:, 0] = np.linspace(0.0, 0.1, 4)
    out = render_video(model, frames, tmp_path / "v.mp4", fps=10, size=(120, 160))
    assert out.stat().st_size > 0
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind
    with pytest.raises(ValueError, match="shape"):
        render_video(model, frames[:, :3], tmp_path / "bad.mp4")


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "biped.cli.main", "walk", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_writes_every_output(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _cli("--duration", str(SHORT), "--no-video", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in ("metrics.json", "robot.yaml", "gait.yaml", "gains.yaml", "trajectory.npz", "fig4_spline.png"):
        assert (out / name).is_file(), name
    assert (out / "fig5_tracking.png").is_file() and (out / "com_zmp.png").is_file()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fell"] is False and metrics["setup"]["pid_rate_hz"] == round(1 / load_robot().simulation.timestep)
    assert "left_knee" in proc.stdout and "RMSE" in proc.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--period", "-1.3"], "--period"),
        (["--stride", "0.9"], "stride_length"),
        (["--gains", "NANFILE"], "nan"),
        (["--friction", "nan"], "--friction"),
    ],
)
def test_cli_bad_input_one_line_exit_2_nothing_lost(tmp_path: Path, args: list[str], needle: str) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text('{"keep": true}\n')
    gains = tmp_path / "gains.yaml"
    gains.write_text("hip: {kp: .nan, ki: 10, kd: 20}\nknee: {kp: 60, ki: 5, kd: 10}\nankle: {kp: 20, ki: 4, kd: 8}\n")
    args = [str(gains) if a == "NANFILE" else a for a in args]
    proc = _cli(*args, "--duration", str(SHORT), "--out", str(out))
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and not ln.startswith("planning")]
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0].lower() or needle in lines[0]
    assert (out / "metrics.json").read_text() == '{"keep": true}\n'
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
