"""Faster training: several envs per vector step, the SBX (JAX) backend, and their command-line errors."""

from __future__ import annotations

import csv
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from biped.errors import ConfigError
from biped.rl.algos import load_policy, make_vec_env, read_model_info, vec_train_freq
from biped.rl.callbacks import list_checkpoints
from biped.rl.evaluate import evaluate
from biped.rl.train import resume, train
from test_cli_rl import assert_one_line_error, run_cli
from test_rl import tiny


def episode_rows(run: Path) -> list[dict[str, str]]:
    with (run / "episodes.csv").open() as f:
        return list(csv.DictReader(f))


def test_update_to_data_ratio_counts_transitions() -> None:
    assert vec_train_freq(1, 1, 1) == (1, 1)
    assert vec_train_freq(1, 1, 4) == (1, 4)  # 4 transitions per vector step: 4 updates
    assert vec_train_freq(8, 8, 2) == (4, 8)  # every 4 vector steps = 8 transitions: 8 updates
    assert vec_train_freq(8, 8, 3) == (2, 6)
    with pytest.raises(ConfigError, match=r"hyper\.gradient_steps/hyper\.train_freq"):
        vec_train_freq(2, 1, 3)


def test_each_env_gets_its_own_seed() -> None:
    env = make_vec_env(tiny().env.env_kwargs(), 2, seed=5)
    obs = env.reset()
    assert isinstance(obs, np.ndarray)
    assert not np.array_equal(obs[0], obs[1])
    env.seed(5)
    np.testing.assert_array_equal(env.reset(), obs)  # seed + i again: the same two starts
    env.close()


def test_two_envs_train_from_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "algo: td3\ntimesteps: 300\nenv: {episode_duration: 0.5}\n"
        "hyper: {learning_starts: 100, buffer_size: 1000, net_arch: [32, 32]}\n"
        "checkpoint_freq: 150\neval_freq: 150\neval_episodes: 1\n"
    )
    run = tmp_path / "run"
    argv = ["train", "--config", str(cfg), "--backend", "sb3", "--envs", "2", "--out", str(run), "--no-progress"]
    code, out, _ = run_cli(argv, capsys)
    assert code == 0 and "step_300.zip" in out
    rows = episode_rows(run)
    assert {r["env"] for r in rows} == {"0", "1"}  # episodes of both envs are logged
    assert all(0 < int(r["episode_length"]) <= 25 for r in rows)  # 0.5 s at 0.02 s per step
    assert list_checkpoints(run / "checkpoints") == [150, 300]
    with np.load(run / "eval" / "evaluations.npz") as z:
        assert list(z["timesteps"]) == [150, 300]  # evaluated every 150 transitions, not every 150 vector steps
    info = json.loads((run / "run.json").read_text())
    assert info["n_envs"] == 2 and info["status"] == "finished"
    model, _ = load_policy(run / "final_model.zip")
    assert model.gradient_steps == 2  # type: ignore[attr-defined]  # one update per transition: 2 per step of 2 envs


def test_sbx_saves_resumes_and_is_evaluated(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(tiny("ddpg", backend="sbx", timesteps=200, eval_freq=1000), run, progress=False)
    info = read_model_info(run / "final_model.zip")
    assert (info.algo, info.backend) == ("ddpg", "sbx")
    with zipfile.ZipFile(run / "final_model.zip") as zf:  # a zip without our tags is recognised by its classes
        data = json.loads(zf.read("data"))
        assert data["biped_backend"] == "sbx" and "policy.pth" not in zf.namelist()
        untagged = {k: v for k, v in data.items() if k not in ("biped_backend", "biped_algo")}
        with zipfile.ZipFile(tmp_path / "untagged.zip", "w") as out:
            for name in zf.namelist():
                out.writestr(name, json.dumps(untagged) if name == "data" else zf.read(name))
    info = read_model_info(tmp_path / "untagged.zip")
    assert (info.algo, info.backend) == ("td3", "sbx")  # SBX's DDPG is its TD3 class without the tricks
    model, env_kwargs = load_policy(run / "final_model.zip")
    assert type(model).__module__.startswith("sbx.") and env_kwargs["friction_range"] == (0.5, 1.0)
    obs = np.linspace(-1, 1, 26).astype(np.float32)
    a1, a2 = model.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a1, a2)
    assert a1.shape == (6,) and np.all(np.abs(a1) <= 1)

    last = resume(run, timesteps=300, progress=False)
    assert last == run / "checkpoints" / "step_300.zip"
    resumed, _ = load_policy(last)
    assert resumed.num_timesteps == 300
    assert not np.array_equal(resumed.predict(obs, deterministic=True)[0], a1)  # it kept learning
    summary, episodes, _ = evaluate(last, episodes=1, film_first=False, env_overrides={"episode_duration": 0.5})
    assert summary["episodes"] == 1 and len(episodes) == 1


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["train", "--backend", "jax", "--out", "X"], "--backend: invalid choice: 'jax' (choose from 'sb3', 'sbx')"),
        (["train", "--envs", "0", "--out", "X"], "--envs must be in [1, 256] (got 0)"),
        (["train", "--envs", "two", "--out", "X"], "--envs must be an integer in [1, 256]"),
        (["train", "--resume", "X", "--envs", "2"], "--resume DIR takes its config"),
    ],
)
def test_bad_backend_or_envs_is_one_line_and_exit_2(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "X").exists()


def test_bad_backend_or_envs_in_a_config_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for text, needle in (("backend: jax\n", "backend"), ("n_envs: 0\n", "n_envs = 0: Input should be greater")):
        cfg = tmp_path / "bad.yaml"
        cfg.write_text(text)
        code, _, err = run_cli(["train", "--config", str(cfg), "--out", str(tmp_path / "run")], capsys)
        assert_one_line_error(code, err, needle)
    cfg.write_text("n_envs: 3\nhyper: {train_freq: 2}\n")
    code, _, err = run_cli(["train", "--config", str(cfg), "--out", str(tmp_path / "run")], capsys)
    assert_one_line_error(code, err, "cannot be kept with n_envs=3")
    assert not (tmp_path / "run").exists()


def test_the_run_and_its_policies_keep_the_robot_they_trained_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``biped train --robot FILE`` trains on that robot; the run's config.yaml and the model zip carry the whole
    description, so evaluation and resume use it without the file; a run without --robot pins the default."""
    import yaml

    from biped.robot.config import load_robot

    heavy = load_robot().model_dump()
    heavy["masses"]["waist"] = 2.5
    robot_file = tmp_path / "heavy.yaml"
    robot_file.write_text(yaml.safe_dump(heavy))
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "timesteps: 100\nbackend: sb3\nenv: {episode_duration: 0.5}\ncheckpoint_freq: 100\neval_freq: 1000\n"
        "hyper: {learning_starts: 50, buffer_size: 500, net_arch: [16, 16]}\n"
    )
    run = tmp_path / "run"
    argv = ["train", "--config", str(cfg), "--robot", str(robot_file), "--out", str(run), "--no-progress"]
    code, _, _ = run_cli(argv, capsys)
    assert code == 0
    robot_file.unlink()  # from here on only the run folder knows the robot
    stored = yaml.safe_load((run / "config.yaml").read_text())["env"]["robot"]
    assert stored["masses"]["waist"] == 2.5
    info = read_model_info(run / "checkpoints" / "step_100.zip")
    assert info.env_kwargs["robot"].masses.waist == 2.5
    _, _, env = evaluate(run / "checkpoints" / "step_100.zip", episodes=1, film_first=False)
    assert env.robot.masses.waist == 2.5 and env.sim.total_mass == pytest.approx(4.9)
    resume(run, timesteps=150, progress=False)
    assert yaml.safe_load((run / "config.yaml").read_text())["env"]["robot"]["masses"]["waist"] == 2.5

    plain = tmp_path / "plain"
    train(tiny(timesteps=60), plain, progress=False)
    pinned = yaml.safe_load((plain / "config.yaml").read_text())["env"]["robot"]
    assert pinned == load_robot().model_dump()  # the default robot, written out in full


def test_a_resumed_run_keeps_its_evaluations_aligned_when_a_kill_cut_one_short(tmp_path: Path) -> None:
    """The evaluations file a run resumes from may hold evaluations without their wall time and falls (a kill
    between SB3's save and ours did that, or a run from before they were recorded): they keep NaN, every array
    keeps one entry per evaluation, and the sweep report draws its curves from the evaluations that have them."""
    from biped.sweep.report import TrialRecord, analyse

    run = tmp_path / "run"
    train(tiny("ddpg", backend="sbx", timesteps=200, eval_freq=100, checkpoint_freq=200), run, progress=False)
    npz = run / "eval" / "evaluations.npz"
    with np.load(npz) as z:
        assert list(z["timesteps"]) == [100, 200] and len(z["wall_s"]) == len(z["fell"]) == 2
        cut = {k: z[k] for k in ("timesteps", "results", "ep_lengths")}
        np.savez(npz, **cut, wall_s=z["wall_s"][:1], fell=z["fell"][:1])  # the second one's wall and falls lost
    assert (run / "eval" / ".sb3_evaluations.npz").is_file()  # SB3's own copy goes beside, never over ours
    resume(run, timesteps=300, progress=False)
    with np.load(npz) as z:
        steps, wall, fell = z["timesteps"], z["wall_s"], z["fell"]
        returns = z["results"].mean(axis=1)
    assert list(steps) == [100, 200, 300] and len(wall) == len(fell) == 3
    assert np.isfinite(wall[[0, 2]]).all() and np.isnan(wall[1]) and np.isnan(fell[1]).all()
    assert wall[2] > wall[0] and np.isfinite(fell[[0, 2]]).all()

    rec = TrialRecord("t", "g", 0, "finished", 300, 300, 1.0, steps.astype(float), wall, returns, fell.mean(axis=1))
    (g,) = analyse([rec, rec], reps=50)
    assert g.by_wall is not None and g.by_wall.x[0] == wall[0] and g.by_wall.x[-1] == wall[2]
    assert g.falls_by_steps is not None and np.isfinite(g.falls_by_steps.mean).all()
    assert g.final.fall_mean == pytest.approx(fell[2].mean())
