"""Choosing a run's best model by the walking task's targets (``selection.rule: specs``, :mod:`biped.rl.selection`):
the rule's ranking, the nominal validation walks of a run, their record, resume, and what the rule refuses."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from biped.rl.algos import load_policy
from biped.rl.config import SelectionConfig, load_train_config
from biped.rl.selection import NominalValidation, NominalWalks
from test_cli_rl import assert_one_line_error, run_cli
from test_walk_task import walk_config

CFG = SelectionConfig(rule="specs")


def walks(speeds: tuple[float, float, float], falls: int = 0) -> NominalWalks:
    return NominalWalks((0.0, 0.2308, 0.5), speeds, falls)


def test_a_model_meets_the_targets_with_no_fall_and_every_speed_within_its_tolerance() -> None:
    assert walks((0.029, 0.2308 * 1.099, 0.451)).meets(CFG)
    assert not walks((0.031, 0.2308, 0.5)).meets(CFG)  # the stand's tolerance is 0.03 m/s
    assert not walks((0.0, 0.2308 * 1.11, 0.5)).meets(CFG)  # 10 % of the command
    assert not walks((0.0, 0.2308, 0.44)).meets(CFG)
    assert not walks((0.0, 0.2308, 0.5), falls=1).meets(CFG)
    assert not walks((0.0, math.nan, 0.5)).meets(CFG)  # no walk reached its walking phase
    np.testing.assert_allclose(walks((0.015, 0.2308, 0.55)).errors(CFG), [0.5, 0.0, 1.0], atol=1e-12)


def test_the_targets_rank_first_then_the_return() -> None:
    meets_low = walks((0.0, 0.23, 0.5)).rank(10.0, CFG)
    meets_high = walks((0.01, 0.24, 0.48)).rank(12.0, CFG)
    close = walks((0.0, 0.26, 0.5)).rank(50.0, CFG)  # just over at 0.23 m/s, a higher return
    far = walks((0.0, 0.30, 0.5)).rank(60.0, CFG)
    fell = walks((0.0, 0.23, 0.5), falls=1).rank(70.0, CFG)
    assert meets_high > meets_low > close > far > fell


def test_a_specs_run_records_its_nominal_walks_saves_its_best_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = walk_config(tmp_path, "walk_pure")
    data = yaml.safe_load(config.read_text())
    data["selection"] = {"rule": "specs", "episodes": 2}
    config.write_text(yaml.safe_dump(data))
    run = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(config), "--out", str(run), "--no-progress"], capsys)
    assert code == 0, err
    with np.load(run / "eval" / "evaluations.npz") as ev:
        assert len(ev["walk_speeds"]) == len(ev["timesteps"]) == len(ev["walk_falls"]) >= 1
        np.testing.assert_allclose(ev["walk_commands"], [0.0, 0.2308], atol=1e-4)  # this config's two levels
        assert ev["walk_speeds"].shape[1] == 2
        assert (ev["walk_falls"] >= 0).all() and (ev["walk_falls"] <= 6).all()
    assert (run / "eval" / "best_model.zip").is_file()
    code, _, err = run_cli(["train", "--resume", str(run), "--timesteps", "192", "--no-progress"], capsys)
    assert code == 0, err
    with np.load(run / "eval" / "evaluations.npz") as ev:
        assert len(ev["walk_speeds"]) == len(ev["timesteps"]) >= 2  # the earlier walks kept, the new appended
        commands = tuple(float(c) for c in ev["walk_commands"])
        ranks = [
            NominalWalks(commands, tuple(map(float, v)), int(f)).rank(float(np.mean(r)), CFG)
            for v, f, r in zip(ev["walk_speeds"], ev["walk_falls"], ev["results"], strict=True)
        ]
        best = max(range(len(ranks)), key=ranks.__getitem__)
        best_speeds = ev["walk_speeds"][best]
    # the rule's best over both sessions: best_model.zip walks the nominal walks of that validation again
    model, _ = load_policy(run / "eval" / "best_model.zip")
    again = NominalValidation(load_train_config(run / "config.yaml")).run(model)
    np.testing.assert_array_equal(again.speeds, best_speeds)


def test_specs_need_the_batched_walking_task(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = walk_config(tmp_path)
    data = yaml.safe_load(config.read_text())
    data.update({"selection": {"rule": "specs"}, "vec_env": "dummy"})
    config.write_text(yaml.safe_dump(data))
    code, _, err = run_cli(["train", "--config", str(config), "--out", str(tmp_path / "run"), "--no-progress"], capsys)
    assert_one_line_error(code, err, "selection.rule: specs validates the walking task on a batch")
    assert not (tmp_path / "run").exists()
    data.update({"vec_env": "batch", "selection": {"rule": "specs", "speed_tolerance": 2.0}})
    config.write_text(yaml.safe_dump(data))
    code, _, err = run_cli(["train", "--config", str(config), "--out", str(tmp_path / "run"), "--no-progress"], capsys)
    assert_one_line_error(code, err, "speed_tolerance")
