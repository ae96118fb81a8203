"""The spline walk in simulation (a few seconds), its reproducibility, the CLI and the video."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from biped.control.pid import load_gains
from biped.eval.walk import WalkResult, run_walk
from biped.gait.params import load_gait
from biped.robot.config import RobotConfig
from biped.robot.mjcf import build_model
from biped.sim.render import render_video

SHORT = 4.0  # s: stand, half step, one step, half step back, stand


@pytest.fixture(scope="module")
def walk(robot: RobotConfig) -> WalkResult:
    return run_walk(robot, load_gait(), load_gains(), duration=SHORT)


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


def test_same_config_gives_identical_metrics(robot: RobotConfig, walk: WalkResult) -> None:
    again = run_walk(robot, load_gait(), load_gains(), duration=SHORT, record_video=False)
    assert json.dumps(again.metrics) == json.dumps(walk.metrics)


def test_feedforward_tightens_tracking(robot: RobotConfig, walk: WalkResult) -> None:
    ff = run_walk(robot, load_gait(), load_gains(), duration=SHORT, feedforward=True, record_video=False)
    assert not ff.metrics["fell"]
    assert max(ff.metrics["rmse_rad"].values()) < 0.5 * max(walk.metrics["rmse_rad"].values())


def test_free_mount_runs_and_ends_cleanly(robot: RobotConfig) -> None:
    res = run_walk(robot, load_gait(), load_gains(), duration=SHORT, mount="free", record_video=False)
    assert res.mount == "free"
    assert np.all(np.isfinite(res.trajectory.q))
    assert res.metrics["fell"] == (res.fall_reason is not None)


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
    assert metrics["fell"] is False and metrics["setup"]["pid_rate_hz"] == 1000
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
