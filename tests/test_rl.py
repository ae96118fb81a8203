"""Training, checkpoints, resume, signals, evaluation and the learning curve, on tiny budgets."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

from biped.envs.rewards import TERM_KEYS
from biped.errors import BipedError, ConfigError
from biped.rl.algos import ModelFileError, load_policy, read_model_meta
from biped.rl.callbacks import EPISODE_COLUMNS, list_checkpoints
from biped.rl.config import ALGOS, DEFAULT_CONFIGS, TrainConfig, config_for, load_train_config
from biped.rl.curves import learning_curve, plot_learning_curve, read_curve_csv, write_curve_csv
from biped.rl.evaluate import evaluate
from biped.rl.train import RunDirError, best_model_in, resume, train
from biped.robot.config import load_robot

TINY = {
    "n_envs": 1,  # the step counts below are one env's (ddpg_paper.yaml trains on eight)
    "timesteps": 300,
    "hyper": {"learning_starts": 100, "buffer_size": 2000, "net_arch": [32, 32]},
    "checkpoint_freq": 100,
    "eval_freq": 150,
    "eval_episodes": 1,
    "env": {"episode_duration": 1.0},
}


def tiny(algo: str = "ddpg", **over: object) -> TrainConfig:
    cfg = config_for(algo, None)
    data = cfg.model_dump()
    for k, v in {**TINY, **over}.items():
        if isinstance(v, dict):
            data[k].update(v)
        else:
            data[k] = v
    return TrainConfig.model_validate(data)


def read_csv_steps(run: Path) -> list[int]:
    lines = (run / "episodes.csv").read_text().splitlines()
    assert lines[0].split(",") == list(EPISODE_COLUMNS)
    return [int(line.split(",")[0]) for line in lines[1:]]


def test_default_configs_are_the_papers() -> None:
    cfg = load_train_config(DEFAULT_CONFIGS["ddpg"])
    h = cfg.hyper
    assert cfg.algo == "ddpg" and cfg.timesteps == 1_000_000
    assert h.net_arch == [256, 128] and h.activation == "relu"
    assert (h.learning_rate, h.gamma, h.buffer_size, h.batch_size, h.tau) == (1e-3, 0.99, 100_000, 64, 0.001)
    assert h.noise.kind == "ornstein_uhlenbeck"
    assert (cfg.env.friction_low, cfg.env.friction_high, cfg.env.episode_duration) == (0.5, 1.0, 20.0)
    r = cfg.env.reward
    assert (r.forward, r.lateral, r.vertical, r.orientation, r.pitch, r.roll, r.yaw, r.vertical_accel, r.control) == (
        100.0,
        10.0,
        50.0,
        20.0,
        1.0,
        1.0,
        1.0,
        5.0,
        0.005,
    )
    assert r.healthy == 0.0
    for algo in ALGOS:
        assert load_train_config(DEFAULT_CONFIGS[algo]).algo == algo


def test_ddpg_smoke_train_save_reload_resume_evaluate(tmp_path: Path) -> None:
    run = tmp_path / "run"
    last = train(tiny(), run, progress=False)
    assert last == run / "checkpoints" / "step_300.zip"
    assert list_checkpoints(run / "checkpoints") == [200, 300]  # keep_buffers=2: older buffers pruned
    assert (run / "checkpoints" / "step_100.zip").is_file()  # every model zip is kept
    assert (run / "final_model.zip").is_file() and (run / "eval" / "best_model.zip").is_file()
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "finished" and info["timesteps"] == 300
    saved = load_train_config(run / "config.yaml")
    assert saved.env.robot == load_robot()  # the run pins the robot (and its physics) it trained on
    assert saved.model_copy(update={"env": saved.env.model_copy(update={"robot": None})}) == tiny()
    assert list((run / "tb").glob("DDPG_0/events.out.tfevents.*"))
    steps_before = read_csv_steps(run)
    assert steps_before and max(steps_before) <= 300

    # reload: same algorithm, same env keywords, same actions
    model, env_kwargs = load_policy(run / "final_model.zip")
    assert type(model).__name__ == "DDPG" and env_kwargs["friction_range"] == (0.5, 1.0)
    assert model.num_timesteps == 300
    obs = np.zeros(26, np.float32)
    model2, _ = load_policy(last)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], model2.predict(obs, deterministic=True)[0])

    # resume: the step count continues from 300, the replay buffer comes back, the logs are appended to
    last = resume(run, timesteps=500, progress=False)
    assert last == run / "checkpoints" / "step_500.zip"
    resumed, _ = load_policy(last)
    assert resumed.num_timesteps == 500
    steps_after = read_csv_steps(run)
    assert steps_after[: len(steps_before)] == steps_before and max(steps_after) > 300
    with np.load(run / "eval" / "evaluations.npz") as z:
        assert list(z["timesteps"]) == [150, 300, 450]  # evaluations before the resume are kept
    info = json.loads((run / "run.json").read_text())
    assert info["timesteps"] == 500 and len(info["sessions"]) == 2
    # the cores each session kept busy: training keeps one busy, give or take JAX's dispatch thread and the VM
    assert all(0.3 < session["cores_busy"] <= 2.5 for session in info["sessions"])

    # evaluate
    summary, episodes, _ = evaluate(best_model_in(run), episodes=2, film_first=True)
    assert summary["episodes"] == 2 and len(episodes) == 2
    for key in ("mean_episode_return", "mean_reward_per_step", "fall_rate", "gait"):
        assert key in summary
    assert summary["gait"]["distance_m"] == pytest.approx(np.mean([e.metrics["distance_m"] for e in episodes]))
    ep = episodes[0]
    timestep = load_robot().simulation.timestep
    assert ep.traj.dt == pytest.approx(timestep)  # recorded at the physics rate
    assert len(ep.traj) == ep.length * round(0.02 / timestep) + 1
    assert ep.qpos_frames.shape[0] > 0 and episodes[1].qpos_frames.shape[0] == 0
    assert summary["mean_reward_per_step"] == pytest.approx(
        sum(e.ret for e in episodes) / sum(e.length for e in episodes)
    )


def test_resume_of_a_finished_run_without_more_steps_changes_nothing(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(tiny(timesteps=150), run, progress=False)
    resume(run, progress=False)
    assert json.loads((run / "run.json").read_text())["timesteps"] == 150


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_other_algorithms_train(tmp_path: Path, algo: str) -> None:
    train(tiny(algo, timesteps=200, eval_freq=1000), tmp_path / algo, progress=False)
    got, _ = read_model_meta(tmp_path / algo / "final_model.zip")
    assert got == algo


def test_sigterm_saves_a_checkpoint_and_resume_continues(tmp_path: Path) -> None:
    run = tmp_path / "run"
    cfg = tiny(timesteps=200_000, checkpoint_freq=100_000, eval_freq=100_000)
    timer = threading.Timer(2.0, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        last = train(cfg, run, progress=False)
    finally:
        timer.cancel()
    steps = list_checkpoints(run / "checkpoints")
    assert len(steps) == 1 and 0 < steps[0] < 200_000
    assert last.name == f"step_{steps[0]}.zip"
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "interrupted" and info["timesteps"] == steps[0]
    assert not (run / "final_model.zip").exists()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored
    resume(run, timesteps=steps[0] + 50, progress=False)
    assert load_policy(run / "final_model.zip")[0].num_timesteps == steps[0] + 50


def test_new_run_refuses_an_existing_run_folder(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(tiny(timesteps=120, eval_freq=1000), run, progress=False)
    with pytest.raises(RunDirError, match="already holds a run"):
        train(tiny(), run, progress=False)
    with pytest.raises(RunDirError, match="not a run folder"):
        resume(tmp_path / "nothing")


def test_learning_curve_from_a_run(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(tiny(), run, progress=False)
    curve = learning_curve(run, bin_steps=100)
    assert curve.timesteps.tolist() == [100.0, 200.0, 300.0][: curve.timesteps.size]
    assert curve.eval_timesteps.tolist() == [150.0, 300.0]
    assert ((curve.fall_rate >= 0) & (curve.fall_rate <= 1)).all()
    back = read_curve_csv(write_curve_csv(curve, tmp_path / "curve.csv"))
    np.testing.assert_allclose(back.mean_episode_return, curve.mean_episode_return, rtol=1e-5)
    np.testing.assert_allclose(back.eval_mean_return, curve.eval_mean_return, rtol=1e-5)
    png = plot_learning_curve(back, tmp_path / "fig6.png")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    rows = (run / "episodes.csv").read_text().splitlines()
    header = rows[0].split(",")
    for line in rows[1:]:  # the episode return equals the sum of its reward terms
        vals = dict(zip(header, map(float, line.split(",")), strict=True))
        assert vals["episode_return"] == pytest.approx(sum(vals[k] for k in TERM_KEYS), rel=1e-5, abs=1e-3)


def test_config_errors_are_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    cases = {
        "algo: a2c\n": "algo",
        "timesteps: -5\n": "timesteps",
        "hyper: {tau: 2.0}\n": "hyper.tau",
        "env: {friction_low: 1.0, friction_high: 0.5}\n": "friction_low",
        "nonsense: 1\n": "nonsense: unknown field",
        "hyper: [1, 2\n": "not valid YAML",
        "- 1\n- 2\n": "mapping",
    }
    for text, needle in cases.items():
        bad.write_text(text)
        with pytest.raises(ConfigError, match=needle) as err:
            load_train_config(bad)
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="--algo"):
        config_for("a2c", None)
    bad.write_text(yaml.safe_dump({"hyper": {"extra": {"no_such_keyword": 1}}, **{"timesteps": 10}}))
    with pytest.raises(BipedError, match="no_such_keyword"):
        train(config_for(None, bad), tmp_path / "x", progress=False)


def test_a_file_that_is_not_a_model(tmp_path: Path) -> None:
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(ModelFileError, match="not a Stable-Baselines3 model zip"):
        read_model_meta(junk)
    with pytest.raises(ModelFileError, match="no such model file"):
        load_policy(tmp_path / "missing.zip")


def test_eq4_return_of_a_trajectory_matches_the_env(tmp_path: Path) -> None:
    from biped.rl.compare import env_eq4_return
    from biped.rl.evaluate import run_episode

    run = tmp_path / "run"
    train(tiny(timesteps=150, eval_freq=1000), run, progress=False)
    model, env_kwargs = load_policy(run / "final_model.zip")
    import gymnasium as gym

    env = gym.make("biped/BipedWalk-v0", **env_kwargs).unwrapped
    ep = run_episode(env, model, seed=4)  # type: ignore[arg-type]
    ret, steps = env_eq4_return(ep.traj, env)  # type: ignore[arg-type]
    assert steps == ep.length
    assert ret == pytest.approx(ep.ret, rel=1e-6, abs=1e-6)


def test_weights_that_cannot_be_read_are_an_error_not_a_fresh_policy(tmp_path: Path) -> None:
    """SB3 only warns when a pickled entry of a zip cannot be read, and SBX then builds an untrained policy: loading
    must refuse instead (an SBX zip of another JAX release reads so: a pickle whose objects no longer construct)."""
    import base64
    import pickle
    import zipfile

    class Stale:
        def __reduce__(self) -> tuple[type, tuple[int, int, int]]:
            return (int, (1, 2, 3))  # int() takes at most 2 arguments: a TypeError when unpickled

    from biped.paths import MODELS_DIR

    bad = tmp_path / "unreadable.zip"
    with zipfile.ZipFile(MODELS_DIR / "walk.zip") as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            raw = zin.read(item)
            if item.filename == "data":
                data = json.loads(raw)
                data["policy"][":serialized:"] = base64.b64encode(pickle.dumps(Stale())).decode()
                raw = json.dumps(data).encode()
            zout.writestr(item, raw)
    with pytest.raises(ModelFileError, match=r"unreadable\.zip: cannot read its policy"):
        load_policy(bad)
    load_policy(MODELS_DIR / "walk.zip")  # the shipped file reads


def test_the_shipped_policy_loads_and_stands_up_to_its_first_seconds() -> None:
    from biped.cli.evaluate import DEFAULT_MODEL

    algo, env_kwargs = read_model_meta(DEFAULT_MODEL)
    assert algo == "ddpg" and env_kwargs["action_mode"] == "position" and env_kwargs["mount"] == "planar"
    assert env_kwargs["forward_weight"] == 100.0 and env_kwargs["healthy_reward"] == 0.0  # the paper's reward
    summary, _, _ = evaluate(DEFAULT_MODEL, episodes=1, film_first=False, env_overrides={"episode_duration": 2.0})
    assert summary["fall_rate"] == 0.0 and summary["gait"]["distance_m"] > 0.5


def test_resume_refuses_a_run_that_is_still_training(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(tiny(timesteps=120, eval_freq=1000), run, progress=False)
    info = json.loads((run / "run.json").read_text())
    info["status"] = "running"
    info["sessions"][-1]["pid"] = os.getppid()  # a live process that is not this one
    (run / "run.json").write_text(json.dumps(info))
    with pytest.raises(RunDirError, match="is being trained by process"):
        resume(run, progress=False)
