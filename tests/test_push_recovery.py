"""Push-recovery training (``biped/BipedPushRecovery-v0``): every trial starts from the state just before the walk's
push, with a new push from the configured range, ends the configured time after it, and a policy trained there is
evaluated on the walking task itself."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from biped.envs import RECOVERY_ENV_ID, WALK_ENV_ID, env_id_for, make_task_env
from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.push_recovery import PushRecoveryEnv
from biped.envs.walk_config import NO_RANDOMIZATION, WalkTaskConfig, evaluation_task
from biped.errors import ConfigError
from test_cli_rl import assert_one_line_error, run_cli
from test_walk_task import nominal_task, walk_config

#: Long enough for a push mid-walk and a trial after it, s.
DURATION = 7.0


def recovery_env(
    impulse: tuple[float, float],
    trials: int = 3,
    after_s: float = 0.5,
) -> PushRecoveryEnv:
    push = {"per_episode": 1, "impulse": {"low": impulse[0], "high": impulse[1]}}
    recovery = {"trials": trials, "after_s": after_s}
    task = nominal_task(randomization={**NO_RANDOMIZATION.model_dump(), "push": push}, recovery=recovery)
    return PushRecoveryEnv(task=task, episode_duration=DURATION)


def run_trial(env: PushRecoveryEnv) -> tuple[list[np.ndarray], bool, dict[str, Any]]:
    """Zero residual until the trial ends: the observations, whether it fell, the last info."""
    seen, action = [], np.zeros(env.base.n_actions, np.float32)
    while True:
        obs, _, terminated, truncated, info = env.step(action)
        seen.append(obs)
        if terminated or truncated:
            return seen, terminated, info


def test_each_trial_starts_from_the_state_before_the_push() -> None:
    """With a push of no impulse and exact sensors, every trial retraces the first one bit for bit from the kept
    state (physics, servos, reference clock and all), ends ``after_s`` after the push, and after the last trial a
    new walk starts from the beginning."""
    env = recovery_env((0.0, 0.0), trials=3, after_s=0.5)
    _, info = env.reset(seed=5)
    t0 = info["recovery"]["push"][0]
    first, fell, info = run_trial(env)
    assert not fell and info["recovery"]["trial"] == 1
    assert env.base.sim.time == pytest.approx(t0 + 0.5, abs=env.base.control_dt)
    kept_time = None
    for trial in (2, 3):
        obs, info = env.reset()
        kept_time = env.base.sim.time if kept_time is None else kept_time
        assert info["recovery"]["trial"] == trial and env.base.sim.time == kept_time
        assert kept_time <= t0 < kept_time + env.base.control_dt  # kept at the control step the push starts in
        np.testing.assert_array_equal(obs, first[-round((t0 + 0.5 - kept_time) / env.base.control_dt) - 1])
        again, fell, _ = run_trial(env)
        assert not fell
        np.testing.assert_array_equal(np.array(again), np.array(first[-len(again) :]))
    _, info = env.reset()
    assert info["recovery"]["trial"] == 1 and env.base.sim.time == 0.0


def test_trials_draw_new_pushes_from_the_push_range() -> None:
    env = recovery_env((1.0, 2.0), trials=6, after_s=0.3)
    _, info = env.reset(seed=2)
    pushes = [info["recovery"]["push"]]
    run_trial(env)
    for _ in range(5):
        _, info = env.reset()
        pushes.append(info["recovery"]["push"])
        assert env.base.pusher.pushes[0].impulse == info["recovery"]["push"][1]  # the push that acts is reported
        assert info["randomization"]["pushes"] == [info["recovery"]["push"]]
        run_trial(env)
    t0s, impulses = np.array([p[0] for p in pushes]), np.array([p[1] for p in pushes])
    assert np.all(t0s == t0s[0])  # one push time per walk
    assert np.all((np.abs(impulses) >= 1.0) & (np.abs(impulses) <= 2.0))
    assert len(set(impulses.tolist())) == 6 and {-1.0, 1.0} <= set(np.sign(impulses).tolist())


def test_a_walk_that_falls_before_its_push_starts_afresh() -> None:
    env = recovery_env((1.0, 1.0), trials=3)
    _, info = env.reset(seed=0)
    t0 = info["recovery"]["push"][0]
    lean = np.ones(env.base.n_actions, np.float32)  # every joint at its bound, the clock at its fastest: it falls
    while True:
        _, _, terminated, truncated, _ = env.step(lean)
        if terminated or truncated:
            break
    assert terminated and env.base.sim.time < t0
    _, info = env.reset()
    assert info["recovery"]["trial"] == 1 and env.base.sim.time == 0.0


def test_passes_gymnasium_and_sb3_checkers() -> None:
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = recovery_env((1.0, 2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)  # any checker complaint fails the test
        warnings.filterwarnings("ignore", message=".*render_mode.*")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")  # it is a wrapper
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is.*infinity.*")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


def test_the_recovery_block_selects_the_env_and_evaluation_drops_it() -> None:
    task = WalkTaskConfig.model_validate(
        {**WalkTaskConfig().model_dump(), "randomization": {"push": {"per_episode": 1}}, "recovery": {"trials": 2}}
    )
    assert env_id_for({"task": task}) == env_id_for({"task": task.model_dump()}) == RECOVERY_ENV_ID
    ev = evaluation_task(task, push=2.0)
    assert ev.recovery is None and env_id_for({"task": ev}) == WALK_ENV_ID
    with pytest.raises(ValueError, match="per_episode = 1"):
        WalkTaskConfig.model_validate({**task.model_dump(), "randomization": {"push": {"per_episode": 2}}})
    with pytest.raises(ConfigError, match=r"task\.recovery"):
        PushRecoveryEnv(task=WalkTaskConfig())
    small = {**nominal_task().model_dump(), "randomization": {"push": {"per_episode": 1}}, "recovery": {"trials": 2}}
    env: Any = make_task_env({"task": small, "episode_duration": DURATION})
    assert isinstance(env.unwrapped, BipedCommandWalkEnv) and isinstance(env.env.env, PushRecoveryEnv)


@pytest.mark.parametrize(
    ("task", "field"),
    [
        ({"recovery": {"trials": 0}}, "recovery.trials"),
        ({"recovery": {"after_s": -1.0}}, "recovery.after_s"),
        ({"recovery": {"trials": 2}, "randomization": {"push": {"per_episode": 2}}}, "per_episode = 1"),
    ],
)
def test_bad_recovery_config_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], task: dict[str, Any], field: str
) -> None:
    run = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(walk_config(tmp_path, **task)), "--out", str(run)], capsys)
    assert_one_line_error(code, err, field)
    assert not run.exists()


def test_recovery_training_runs_and_its_policy_is_evaluated_on_the_walking_task(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = walk_config(tmp_path, recovery={"trials": 2, "after_s": 0.5})
    data = yaml.safe_load(path.read_text())
    data["env"]["episode_duration"] = DURATION
    data["env"]["task"]["randomization"]["push"] = {"per_episode": 1, "impulse": {"low": 1.5, "high": 2.5}}
    data.update({"timesteps": 1024, "checkpoint_freq": 1024, "eval_freq": 1024})
    path.write_text(yaml.safe_dump(data))
    run = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(path), "--out", str(run), "--no-progress"], capsys)
    assert code == 0, err
    lengths = [int(row.split(",")[2]) for row in (run / "episodes.csv").read_text().splitlines()[1:]]
    assert len(lengths) >= 3 and min(lengths) <= round(0.5 / 0.02) + 1  # trials end within 0.5 s of a push
    ev = tmp_path / "ev"
    argv = ["eval", str(run / "checkpoints" / "step_1024.zip"), "--episodes", "1", "--no-video", "--out", str(ev)]
    code, _, err = run_cli(argv, capsys)
    assert code == 0, err
    ep = json.loads((ev / "metrics.json").read_text())["per_episode"][0]
    assert ep["pushes"] == [] and (ep["fell"] or ep["length_steps"] == round(DURATION / 0.02))  # one whole walk
    code, _, err = run_cli([*argv, "--duration", "5"], capsys)  # episodes of another length than training's
    assert code == 0, err
    ep = json.loads((ev / "metrics.json").read_text())["per_episode"][0]
    assert ep["fell"] or ep["length_steps"] == round(5 / 0.02)
    code, _, err = run_cli([*argv, "--duration", "3"], capsys)
    assert_one_line_error(code, err, "--duration must be in [4.5, 120.0]")
