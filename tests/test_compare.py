"""``biped compare`` and ``biped eval`` on a given robot, and both controllers scored by the same rules."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from stable_baselines3 import DDPG

from biped.cli.main import main
from biped.control.pid import load_gains
from biped.eval.metrics import gait_metrics
from biped.eval.walk import run_walk
from biped.gait.params import load_gait
from biped.rl.algos import make_vec_env, save_model, tag_model
from biped.rl.compare import STRIDE_RULE, compare, markdown_table, paper_eq4_return
from biped.rl.evaluate import evaluate
from biped.robot.config import DEFAULT_ROBOT_FILE, RobotConfig, load_robot

#: Only the alive bonus: eq. (4) with these weights is 1 per control step, whatever the gait.
ALIVE_ONLY: dict[str, Any] = {
    "forward_weight": 0.0,
    "lateral_weight": 0.0,
    "vertical_weight": 0.0,
    "orientation_weight": 0.0,
    "vertical_accel_weight": 0.0,
    "control_weight": 0.0,
    "healthy_reward": 1.0,
}


def _model(path: Path, **env_kwargs: Any) -> Path:
    """An untrained DDPG policy zip that carries ``env_kwargs`` like a trained one."""
    model = DDPG("MlpPolicy", make_vec_env(env_kwargs), policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    tag_model(model, "ddpg", env_kwargs)
    return save_model(model, path)


@pytest.fixture(scope="module")
def heavy_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The default robot with a waist twice as heavy: a higher centre of mass in any pose."""
    data = yaml.safe_load(DEFAULT_ROBOT_FILE.read_text())
    data["masses"]["waist"] *= 2.0
    path = tmp_path_factory.mktemp("robot") / "heavy.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_compare_scores_every_controller_with_table_iii_and_one_stride_rule(robot: RobotConfig, tmp_path: Path) -> None:
    model = _model(tmp_path / "alive.zip", episode_duration=4.0, **ALIVE_ONLY)
    result = compare([model, model], friction=0.75, duration=4.0, episodes=1)
    assert result["columns"] == ["spline_pid", "alive", "alive_2"]
    # eq. (4) with Table III's weights for everyone, whatever reward the policy trained on (here: alive only)
    walk = run_walk(robot, load_gait(), load_gains(), duration=4.0, friction=0.75, record_video=False)
    ret, steps = paper_eq4_return(walk.trajectory, robot)
    spline = result["spline_pid"]
    assert spline["eq4_return"] == pytest.approx(ret) and steps == round(4.0 / 0.02)
    assert spline["eq4_reward_per_step"] != pytest.approx(1.0)  # not the policy's alive-only weights
    ep = result["alive"]
    assert result["alive_2"]["eq4_return"] == pytest.approx(ep["eq4_return"])  # the same policy scores the same
    # the spline walk's strides measured like the policy's: every touchdown of the run, no steady-walking window
    whole = gait_metrics(walk.trajectory, robot, fall_time=walk.fall_time)["stride_length_m"]
    assert whole != walk.metrics["stride_length_m"]  # the two rules differ on this run
    assert spline["stride_length_m"] == whole
    assert result["stride_rule"] == STRIDE_RULE and STRIDE_RULE in result["scoring"]
    assert "| spline + PID | alive | alive_2 |" in markdown_table(result)


def test_evaluate_runs_the_policy_on_the_given_robot(heavy_file: Path, tmp_path: Path) -> None:
    model = _model(tmp_path / "m.zip", episode_duration=0.2)
    heavy = load_robot(heavy_file)
    _, _, env = evaluate(model, episodes=1, film_first=False, robot=heavy)
    assert env.robot is heavy and env.sim.total_mass == pytest.approx(heavy.total_mass)
    _, _, default = evaluate(model, episodes=1, film_first=False)
    assert default.sim.total_mass < heavy.total_mass


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    _, err = capsys.readouterr()
    return int(exc.value.code or 0), err


def test_eval_and_compare_cli_use_the_robot_file(
    heavy_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = str(_model(tmp_path / "m.zip", episode_duration=1.0))
    com: dict[str, float] = {}
    for name, extra in (("default", []), ("heavy", ["--robot", str(heavy_file)])):
        out = tmp_path / f"eval_{name}"
        assert _cli(["eval", model, "--episodes", "1", "--no-video", "--out", str(out), *extra], capsys)[0] == 0
        com[name] = json.loads((out / "metrics.json").read_text())["gait"]["com_height_m"]["mean"]
    assert com["heavy"] > com["default"] + 0.01
    out = tmp_path / "cmp"
    argv = ["compare", model, "--duration", "4", "--episodes", "1", "--robot", str(heavy_file), "--out", str(out)]
    code, err = _cli(argv, capsys)
    assert code == 0, err
    result = json.loads((out / "compare.json").read_text())
    assert result["robot_file"] == str(heavy_file)
    # the policy ran on the heavy robot too (it used to get the default one whatever --robot said)
    assert result["m"]["com_height_m"]["mean"] > com["default"] + 0.01
    assert "All scored alike" in (out / "compare.md").read_text()
    assert (out / "joints.png").stat().st_size > 10_000  # the joint traces of both controllers
    rows = {r["metric"]: r for r in result["table"]}
    assert rows["cadence"]["spline_pid"] == pytest.approx(60 * 2 / load_gait().period, rel=0.25)  # two steps a cycle
    code, err = _cli(["eval", model, "--robot", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "x")], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "none.yaml" in err and "Traceback" not in err
