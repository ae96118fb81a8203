"""``biped train`` and ``biped eval`` from the command line: a happy path and bad input (one line, exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from biped.cli.main import main
from biped.paths import CONFIG_DIR
from biped.rl.config import load_train_config

TINY_YAML = """\
algo: ddpg
timesteps: 200
env: {episode_duration: 1.0}
hyper: {learning_starts: 50, buffer_size: 1000, net_arch: [32, 32]}
checkpoint_freq: 100
eval_freq: 100
eval_episodes: 1
"""


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    code = exc.value.code
    return int(code) if isinstance(code, int) else 1, out, err


def assert_one_line_error(code: int, err: str, needle: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "error" in lines[0] and needle in lines[0]
    assert "Traceback" not in err


def test_train_then_eval(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY_YAML)
    run = tmp_path / "run"
    argv = ["train", "--config", str(cfg), "--seed", "3", "--set", "hyper.net_arch=[24, 24]", "--set", "hyper.tau=1e-2"]
    code, out, _ = run_cli([*argv, "--out", str(run), "--no-progress"], capsys)
    assert code == 0 and "step_200.zip" in out
    saved = yaml.safe_load((run / "config.yaml").read_text())  # the run keeps the config it trained with
    assert saved["hyper"]["net_arch"] == [24, 24] and saved["hyper"]["tau"] == 0.01 and saved["seed"] == 3
    code, out, _ = run_cli(["train", "--resume", str(run), "--timesteps", "300", "--no-progress"], capsys)
    assert code == 0 and "step_300.zip" in out
    ev = tmp_path / "eval"
    code, out, _ = run_cli(["eval", str(run), "--episodes", "2", "--no-video", "--out", str(ev)], capsys)
    assert code == 0 and "fall rate" in out
    metrics = json.loads((ev / "metrics.json").read_text())
    assert metrics["episodes"] == 2 and "cost_of_transport" in metrics["gait"]
    assert (ev / "learning_curve.png").is_file() and (ev / "episode_0.npz").is_file()
    assert not (ev / "episode_0.mp4").exists()
    code, _, _ = run_cli(
        ["eval", str(run / "final_model.zip"), "--episodes", "1", "--friction", "0.6:0.6", "--out", str(ev)], capsys
    )
    assert code == 0
    metrics = json.loads((ev / "metrics.json").read_text())
    assert metrics["per_episode"][0]["friction"] == 0.6
    assert (ev / "episode_0.mp4").stat().st_size > 1000
    assert (ev / "episode_0_strip.png").read_bytes()[:4] == b"\x89PNG"
    # the learning curve redrawn from a run folder and from its CSV
    csv, png = tmp_path / "curve.csv", tmp_path / "curve.png"
    code, _, _ = run_cli(["curve", str(run), "--bin-steps", "100", "--csv", str(csv), "--out", str(png)], capsys)
    assert code == 0 and csv.is_file() and png.is_file()
    png.unlink()
    assert run_cli(["curve", str(csv), "--out", str(png)], capsys)[0] == 0 and png.is_file()
    code, _, err = run_cli(["curve", str(tmp_path / "none"), "--out", str(png)], capsys)
    assert_one_line_error(code, err, "no such run folder or curve CSV")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["train", "--algo", "a2c", "--out", "X"], "--algo"),
        (["train", "--timesteps", "-5", "--out", "X"], "--timesteps must be >= 1"),
        (["train", "--timesteps", "lots", "--out", "X"], "--timesteps must be an integer"),
        (["train", "--seed", "-1", "--out", "X"], "--seed"),
        (["train"], "--out DIR is required"),
        (["train", "--resume", "NOPE"], "not a run folder"),
        (["train", "--resume", "X", "--algo", "td3"], "--resume DIR takes its config"),
        (["train", "--resume", "X", "--set", "seed=1"], "--resume DIR takes its config"),
        (["train", "--set", "hyper.nope=1", "--out", "X"], "--set hyper.nope: unknown config key (keys of hyper:"),
        (["train", "--set", "hyper.batch_size=0", "--out", "X"], "hyper.batch_size"),
        (["train", "--set", "hyper", "--out", "X"], "--set: 'hyper' must be KEY=VALUE"),
        (["eval", "NOPE.zip", "--out", "X"], "no such run folder or model file"),
        (["eval", "JUNK", "--out", "X"], "not a Stable-Baselines3 model zip"),
        (["eval", "JUNK", "--friction", "2:1", "--out", "X"], "--friction"),
        (["eval", "JUNK", "--episodes", "0", "--out", "X"], "--episodes must be >= 1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "JUNK").write_text("this is not a model")
    argv = [str(tmp_path / a) if a in ("X", "NOPE", "NOPE.zip", "JUNK") else a for a in argv]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "X").exists()  # nothing written


def test_malformed_config_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for text, needle in (("hyper: {batch_size: 0}\n", "hyper.batch_size"), ("algo: [\n", "not valid YAML")):
        cfg = tmp_path / "bad.yaml"
        cfg.write_text(text)
        code, _, err = run_cli(["train", "--config", str(cfg), "--out", str(tmp_path / "run")], capsys)
        assert_one_line_error(code, err, needle)
        assert not (tmp_path / "run").exists()
    code, _, err = run_cli(["train", "--config", str(tmp_path / "missing.yaml"), "--out", "x"], capsys)
    assert_one_line_error(code, err, "no such file")


def test_a_config_states_only_what_it_changes_from_its_base(tmp_path: Path) -> None:
    """``base:``: the base file is read first (relative to the config's folder, chains allowed), mappings merge key
    by key, lists and null replace; the shipped variants load to what they state."""
    (tmp_path / "a.yaml").write_text(TINY_YAML)
    (tmp_path / "b.yaml").write_text("base: a.yaml\nhyper: {net_arch: [8], tau: 0.01}\nenv: {friction_low: 0.3}\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "c.yaml").write_text("base: ../b.yaml\ntimesteps: 100\n")
    cfg = load_train_config(sub / "c.yaml")
    assert cfg.timesteps == 100 and cfg.hyper.net_arch == [8] and cfg.hyper.tau == 0.01
    assert cfg.hyper.buffer_size == 1000 and cfg.hyper.learning_starts == 50  # kept from a.yaml
    assert cfg.env.episode_duration == 1.0 and cfg.env.friction_low == 0.3
    pure, ddpg = (load_train_config(CONFIG_DIR / f"{n}.yaml") for n in ("walk_pure", "walk_pure_ddpg"))
    assert ddpg.algo == "ddpg" and ddpg.warm_start is None and ddpg.hyper.net_arch == [256, 128]
    dt, pt = ddpg.env.task, pure.env.task
    assert dt is not None and pt is not None and dt.command.levels == 11 and dt.reward.tracking_sigma == 0.1
    assert dt.reward.tracking == 2.0 != pt.reward.tracking
    assert dt.fast_gait.stride_ratio == 0.9375 and dt.fast_gait.speed == pt.fast_gait.speed
    assert ddpg.env.model_copy(update={"task": pt}) == pure.env  # the same env and task but for these four
    reward = dt.reward.model_copy(update={"tracking": pt.reward.tracking, "tracking_sigma": pt.reward.tracking_sigma})
    assert dt.model_copy(update={"command": pt.command, "reward": reward, "fast_gait": pt.fast_gait}) == pt
    assert ddpg.eval_episodes == pure.eval_episodes


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("base: self.yaml\n", "already in this file's chain of bases"),
        ("base: nope.yaml\n", "base: nope.yaml: no such file"),
        ("base: [a.yaml]\n", "base = ['a.yaml']: must be a config's file name"),
        ("base: list.yaml\n", "expected a mapping at the top level"),
    ],
)
def test_a_bad_base_is_one_line(text: str, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "self.yaml"
    cfg.write_text(text)
    (tmp_path / "list.yaml").write_text("- 1\n")
    code, _, err = run_cli(["train", "--config", str(cfg), "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "run").exists()


def test_existing_run_folder_is_not_overwritten(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY_YAML.replace("timesteps: 200", "timesteps: 60"))
    run = tmp_path / "run"
    assert run_cli(["train", "--config", str(cfg), "--out", str(run), "--no-progress"], capsys)[0] == 0
    before = (run / "config.yaml").read_text()
    code, _, err = run_cli(["train", "--config", str(cfg), "--out", str(run)], capsys)
    assert_one_line_error(code, err, "already holds a run")
    assert (run / "config.yaml").read_text() == before


def test_compare_spline_walk_and_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY_YAML.replace("timesteps: 200", "timesteps: 60"))
    run = tmp_path / "run"
    assert run_cli(["train", "--config", str(cfg), "--out", str(run), "--no-progress"], capsys)[0] == 0
    out = tmp_path / "cmp"
    code, text, _ = run_cli(["compare", str(run), "--duration", "4", "--episodes", "1", "--out", str(out)], capsys)
    assert code == 0 and "| distance | m |" in text
    result = json.loads((out / "compare.json").read_text())
    rows = {r["metric"]: r for r in result["table"]}
    assert rows["fell"]["spline_pid"] == 0.0  # the spline walk does not fall in 4 s
    label = result["columns"][1]  # the policy's column, named after its zip
    assert result["columns"] == ["spline_pid", label] and label in result["policies"]
    assert rows["distance"][label] == pytest.approx(result[label]["distance_m"])
    assert (out / "compare.png").stat().st_size > 10_000 and (out / "compare.md").is_file()
    code, _, err = run_cli(["compare", str(tmp_path / "none.zip"), "--out", str(out)], capsys)
    assert_one_line_error(code, err, "no such run folder or model file")
    code, _, err = run_cli(["compare", str(run), "--friction", "-1", "--out", str(out)], capsys)
    assert_one_line_error(code, err, "--friction")
