"""``biped sweep`` on a local Ray and ``biped sweep-report``: trials, reruns, a killed worker, bad keys."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from biped.errors import ConfigError
from biped.rl.callbacks import list_checkpoints
from biped.sweep.report import final_score, mean_curve
from biped.sweep.spec import make_spec, parse_grid, parse_seeds
from test_cli_rl import TINY_YAML, assert_one_line_error, run_cli

TINY = TINY_YAML.replace("[32, 32]", "[16, 16]")


def biped(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """The installed ``biped`` command in its own process (Ray starts and stops with it)."""
    exe = Path(sys.executable).with_name("biped")
    return subprocess.run([str(exe), *argv], capture_output=True, text=True, timeout=timeout)


def sessions(run: Path) -> int:
    return len(json.loads((run / "run.json").read_text())["sessions"])


def test_seed_lists_and_grids_parse() -> None:
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("7,2-3") == (7, 2, 3)
    for bad in ("4-2", "a", "-1", "1,1"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)
    grid = parse_grid(["hyper.net_arch=[64,64],[256,128]", "hyper.learning_rate=1e-3,3e-4"])
    assert grid == {"hyper.net_arch": [[64, 64], [256, 128]], "hyper.learning_rate": [1e-3, 3e-4]}


def test_trials_are_the_grid_times_the_seeds(tmp_path: Path) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    spec, trials = make_spec(cfg, "0-2", ["hyper.tau=0.01"], ["hyper.learning_rate=0.001,0.0003"])
    assert [t.name for t in trials] == [f"learning_rate={lr}_seed={s}" for lr in ("0.001", "0.0003") for s in range(3)]
    assert all(t.config.hyper.tau == 0.01 for t in trials)
    assert [t.config.hyper.learning_rate for t in trials] == [0.001] * 3 + [0.0003] * 3
    assert [t.config.seed for t in trials] == [0, 1, 2] * 2
    assert spec.identity["grid"] == {"hyper.learning_rate": [0.001, 0.0003]}


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--set", "hyper.learning_rat=0.1"], "--set hyper.learning_rat: unknown config key (keys of hyper:"),
        (["--grid", "env.nope=1,2"], "--grid env.nope: unknown config key"),
        (["--set", "seed=3"], "use --seeds"),
        (["--set", "hyper.learning_rate=-1"], "hyper.learning_rate = -1: Input should be greater than 0"),
        (["--grid", "hyper.gamma=0.9,0.9"], "a value is given twice"),
        (["--seeds", "3-1"], "--seeds"),
        (["--set", "env.task.alive=1"], "env.task is not set in this config"),
    ],
)
def test_bad_sweeps_are_one_line_and_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    out = tmp_path / "sweep"
    code, _, err = run_cli(["sweep", str(cfg), *argv, "--out", str(out)], capsys)
    assert_one_line_error(code, err, needle)
    assert not out.exists()


def test_interval_estimates_cover_the_runs() -> None:
    x = [np.array([0.0, 10.0]), np.array([0.0, 5.0, 12.0])]
    c = mean_curve(x, [np.array([0.0, 10.0]), np.array([2.0, 2.0, 2.0])], reps=200)
    assert c.x[0] == 0.0 and c.x[-1] == 10.0  # up to where every run has data
    np.testing.assert_allclose(c.mean, (c.x + 2.0) / 2)
    assert np.all(c.low <= c.mean + 1e-9) and np.all(c.high >= c.mean - 1e-9)
    f = final_score("g", np.array([1.0, 2.0, 3.0, 4.0, 100.0]), np.array([0.0, 0.0, 1.0, 0.0, 0.0]), reps=500)
    assert f.iqm == pytest.approx(3.0)  # the interquartile mean ignores the outlier (the mean is 22)
    assert f.mean == pytest.approx(22.0) and f.median == 3.0
    assert f.iqm_low <= f.iqm <= f.iqm_high and f.fall_mean == pytest.approx(0.2)


@contextmanager
def _sweep_process(args: list[str]) -> Iterator[subprocess.Popen[str]]:
    """``biped sweep ARGS`` in the background; stopped on the way out if a failed assertion left it running (SIGTERM,
    the way a background sweep is stopped, so that its Ray workers go with it; then SIGKILL)."""
    exe = Path(sys.executable).with_name("biped")
    proc = subprocess.Popen([str(exe), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()


def _wait_for(cond: Callable[[], bool], timeout: float, what: str) -> None:
    t0 = time.time()
    while not cond():
        if time.time() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.2)


def test_a_sweep_survives_a_killed_worker_and_runs_each_trial_once(tmp_path: Path) -> None:
    """1 seed x 2 grid points on a local Ray, a trial per core; one worker is killed with SIGKILL mid-trial: that
    trial is reported failed and the other finishes; the rerun resumes it from its checkpoint and trains nothing
    else; a third run does nothing; the report has both grid points."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        TINY.replace("timesteps: 200", "timesteps: 600").replace("checkpoint_freq: 100", "checkpoint_freq: 200")
    )
    out = tmp_path / "sweep"
    argv = ["sweep", str(cfg), "--seeds", "0", "--grid", "hyper.learning_rate=0.001,0.0003", "--out", str(out)]
    victim = out / "learning_rate=0.001_seed=0"

    def checkpointed() -> bool:  # the last thing a checkpoint writes: run.json's record of it
        run = victim / "run.json"
        return run.is_file() and json.loads(run.read_text())["sessions"][-1].get("end_timesteps", 0) >= 200

    with _sweep_process([*argv, "--retries", "0", "--no-progress"]) as proc:
        _wait_for(checkpointed, 240, "the first checkpoint")
        os.kill(json.loads((victim / "run.json").read_text())["sessions"][-1]["pid"], signal.SIGKILL)  # its worker
        text, _ = proc.communicate(timeout=300)
    assert proc.returncode == 1, text
    assert f"failed: {victim.name}:" in text and "1 of 2 trials finished (0 before), 1 failed" in text
    assert json.loads((out / "sweep.json").read_text())["trials"][victim.name]["state"] == "failed"
    others = sorted(p for p in out.iterdir() if p.is_dir() and p != victim)
    assert [p.name for p in others] == ["learning_rate=0.0003_seed=0"]
    for run in others:
        info = json.loads((run / "run.json").read_text())
        assert info["status"] == "finished" and info["timesteps"] == 600 and sessions(run) == 1
        assert (run / "final_model.zip").is_file()

    r = biped(*argv, "--no-progress")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 of 2 trials finished already" in r.stdout
    info = json.loads((victim / "run.json").read_text())
    assert info["status"] == "finished" and info["timesteps"] == 600
    assert len(info["sessions"]) == 2 and info["sessions"][0]["end_timesteps"] >= 200  # resumed, not restarted
    assert info["sessions"][1]["argv"][1:3] == ["sweep", str(cfg)]  # the command that trained it
    assert all(sessions(run) == 1 for run in others)  # no finished trial was run again
    again = biped(*argv)
    assert again.returncode == 0 and "nothing to do" in again.stdout

    rep = biped("sweep-report", str(out), "--reps", "200")
    assert rep.returncode == 0, rep.stderr
    md = (out / "report" / "report.md").read_text()
    assert "| hyper.learning_rate=0.001 | 1 |" in md and "| hyper.learning_rate=0.0003 | 1 |" in md
    assert (out / "report" / "sweep.png").stat().st_size > 10_000
    assert len((out / "report" / "trials.csv").read_text().splitlines()) == 3


def test_sigterm_to_a_sweep_checkpoints_every_running_trial(tmp_path: Path) -> None:
    """``kill PID`` of the sweep command (how a background sweep is stopped: it ignores SIGINT) takes the Ctrl-C
    path: each running trial saves a checkpoint where it stopped and is recorded interrupted, for a rerun to resume."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY.replace("timesteps: 200", "timesteps: 1000000"))
    out = tmp_path / "sweep"
    runs = [out / "seed=0", out / "seed=1"]
    with _sweep_process(["sweep", str(cfg), "--seeds", "0-1", "--out", str(out), "--no-progress"]) as proc:
        # each trial has a whole checkpoint (any: the older buffers are deleted as new ones come, so a fixed step's
        # buffer may be gone from one trial before the other reaches it)
        _wait_for(lambda: all(list_checkpoints(r / "checkpoints") for r in runs), 240, "checkpoints")
        proc.send_signal(signal.SIGTERM)
        text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text
    assert "stopping 2 trials (each saves a checkpoint)" in text
    states = json.loads((out / "sweep.json").read_text())["trials"]
    assert {name: t["state"] for name, t in states.items()} == {"seed=0": "interrupted", "seed=1": "interrupted"}
    for run in runs:
        info = json.loads((run / "run.json").read_text())
        assert info["status"] == "interrupted" and 100 <= info["timesteps"] < 1_000_000
        assert (run / "checkpoints" / f"replay_buffer_{info['timesteps']}.pkl").is_file()  # saved at the stop
