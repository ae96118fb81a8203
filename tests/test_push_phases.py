"""Where pushes land in the gait cycle: ``biped eval`` records the clock's phase at each push, and
``benchmarks/push_phases.py`` counts falls per direction and part of the cycle."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_config import NO_RANDOMIZATION
from biped.gait.params import load_gait
from biped.rl.evaluate import run_episode
from conftest import run_benchmark, write_metrics
from test_walk_task import SHORT, nominal_task


class Pace:
    """A policy that leaves the gait alone and runs its clock at 1.2 times its pace."""

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.array([0.0] * 6 + [0.4], np.float32), None


def test_eval_records_the_paced_clocks_phase_at_the_push() -> None:
    push = {"per_episode": 1, "impulse": {"low": 0.5, "high": 0.5}}
    task = nominal_task(
        action={"mode": "residual", "bound": [0.3, 0.3, 0.3], "timing": 0.5},
        randomization={**NO_RANDOMIZATION.model_dump(), "push": push},
    )
    env = BipedCommandWalkEnv(task=task, episode_duration=SHORT)
    ep = run_episode(env, Pace(), seed=0)
    ((t0, _),) = ep.metrics["pushes"]
    k = math.floor(t0 / env.control_dt + 1e-9)  # the control step the push begins in
    expected = env.gait.phase(1.2 * k * env.control_dt)  # the clock ran 1.2 times as fast from the first step
    assert ep.metrics["push_phases"] == pytest.approx([expected], abs=1e-6)
    assert abs(expected - env.gait.phase(t0)) > 0.02  # not the unpaced clock's


def run(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    return run_benchmark(monkeypatch, "push_phases", *argv)


def test_falls_are_counted_per_direction_and_part_of_the_cycle(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def ep(seed: int, phase: float, impulse: float, fell: bool) -> dict[str, Any]:
        return {"seed": seed, "fell": fell, "pushes": [[5.0, impulse]], "push_phases": [phase]}

    a = write_metrics(tmp_path / "a.json", [ep(0, 0.1, 2.0, False), ep(1, 0.3, -2.0, True), ep(2, 0.35, -2.0, False)])
    b = write_metrics(tmp_path / "b.json", [ep(3, 0.99, -2.0, True), ep(4, 0.6, 2.0, True)])
    out = tmp_path / "phases.json"
    assert run(monkeypatch, f"{a},{b}", "--bins", "4", "--out", str(out)) == 0
    (row,) = json.loads(out.read_text())
    assert row["clock"] == "recorded" and (row["falls"], row["pushes"]) == (3, 5)
    g = load_gait()
    unpaced = ((5.0 - g.start_duration) / g.period) % 1.0  # every push above starts at 5 s
    gaps = [abs((p - unpaced + 0.5) % 1.0 - 0.5) for p in (0.1, 0.3, 0.35, 0.99, 0.6)]
    assert row["clock_drift_max"] == pytest.approx(max(gaps))
    assert [(c["falls"], c["pushes"]) for c in row["forward"]] == [(0, 1), (0, 0), (1, 1), (0, 0)]
    assert [(c["falls"], c["pushes"]) for c in row["backward"]] == [(0, 0), (1, 2), (0, 0), (1, 1)]
    assert "backward 0/0 1/2 0/0 1/1" in capsys.readouterr().out
    # a file without recorded phases: the unpaced clock of configs/gait.yaml
    old = write_metrics(
        tmp_path / "old.json",
        [{"seed": 0, "fell": True, "command_mps": g.speed, "pushes": [[g.start_duration + 0.3 * g.period, -2.0]]}],
    )
    assert run(monkeypatch, old) == 0
    printed = capsys.readouterr().out
    assert "(unpaced clock)" in printed and "backward 0/0 1/1 0/0 0/0" in printed


def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run(monkeypatch, str(tmp_path / "missing.json")) == 2
    assert "missing.json: no such metrics file" in capsys.readouterr().err.strip().splitlines()[-1]
    two = write_metrics(tmp_path / "two.json", [{"seed": 0, "fell": False, "pushes": [[4.0, 2.0], [6.0, 2.0]]}])
    assert run(monkeypatch, two) == 2
    assert "has 2 pushes" in capsys.readouterr().err
    other = write_metrics(tmp_path / "o.json", [{"seed": 0, "fell": False, "command_mps": 0.5, "pushes": [[4.0, 2.0]]}])
    assert run(monkeypatch, other) == 2
    assert "no recorded push phase" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        run(monkeypatch, two, "--bins", "0")
    assert exc.value.code == 2
