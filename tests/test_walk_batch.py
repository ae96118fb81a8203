"""The batched walking task: env ``i`` of a batch seeded ``s`` lives the episodes of the single env seeded
``s + i``, step for step (physics to the last bit; observation and reward to float rounding), through falls,
resets, pushes, latency, the paced clock and every randomization of the walking config; what it does not run is one
line."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_batch import BatchedCommandWalk
from biped.envs.walk_config import WalkTaskConfig
from biped.envs.walk_rewards import WALK_TERM_KEYS
from biped.errors import ConfigError
from biped.rl.config import load_train_config
from conftest import mj
from test_cli_rl import assert_one_line_error, run_cli

SHORT = 4.5  # s: the shortest planned walk, so that the episodes end (truncated) inside the test


def _kwargs(**task_update: Any) -> dict[str, Any]:
    """The shipped walking config's env (randomization, noise and pushes on) as the walking task itself (its
    push-recovery trials off, as the single env has none), three command levels, 4.5-s walks, pushes in every
    episode."""
    env = load_train_config("configs/walk.yaml").env
    assert env.task is not None
    task = env.task.model_dump()
    task["command"] = {"low": 0.0, "high": 0.5, "levels": 3}
    task["randomization"]["push"] = {"per_episode": 2, "impulse": {"low": 1.0, "high": 2.5}, "duration": 0.1}
    task["recovery"] = None
    task.update(task_update)
    return {**env.env_kwargs(), "task": WalkTaskConfig.model_validate(task), "episode_duration": SHORT}


@pytest.mark.slow
@pytest.mark.parametrize(
    "update",
    [
        {},  # the shipped config: the residual on the spline, the paced clock
        {
            "action": {"mode": "pure", "bound": [0.8, 1.2, 0.8], "timing": 0.0},
            "reward": {"power": 0.02, "imitation": 2.0},
        },  # targets alone, the clock running, imitating the reference
        {"action": {"mode": "pure", "bound": [0.8, 1.2, 0.8], "timing": 0.0, "ramp": True, "feed_forward": 0.2}},
    ],
    ids=["residual", "pure_power_imitation", "pure_ramp"],
)
def test_each_env_of_the_batch_is_the_single_env_with_its_seed(update: dict[str, Any]) -> None:
    base = _kwargs()["task"].model_dump()
    task = {k: {**base[k], **v} for k, v in update.items()}
    kwargs, n, seed = _kwargs(**task), 3, 11
    batch = BatchedCommandWalk(kwargs, n, nthread=2)
    singles = [BipedCommandWalkEnv(**kwargs) for _ in range(n)]
    batch.seed(seed)
    obs_b = np.asarray(batch.reset())
    obs_s = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_allclose(obs_b, obs_s, atol=1e-6)
    rng = np.random.default_rng(0)
    done_seen = truncated_seen = pushed = 0
    sums: list[dict[str, float]] = [{} for _ in range(n)]  # each single env's episode sums so far
    for step in range(400):
        # gentle actions walk (and truncate: residuals) or stand (and get pushed: targets), full ones fall
        scale = (0.2 if not update else 0.05) if step < 250 else 1.0
        actions = rng.uniform(-scale, scale, (n, batch.n_act)).astype(np.float32)
        out = batch.step(actions)
        obs_b, rew_b, done_b, infos = np.asarray(out[0]), out[1], out[2], list(out[3])
        for i, env in enumerate(singles):
            obs, reward, terminated, truncated, info = env.step(actions[i])
            pushed += info["push_force_n"] != 0.0
            assert done_b[i] == (terminated or truncated), (step, i)
            np.testing.assert_allclose(rew_b[i], reward, rtol=1e-6, atol=1e-9)
            column = {k: v[i] for k, v in batch.step_info.items()}
            for key in ("fell", "nonfinite"):
                assert column[key] == info[key]
            for key in (*WALK_TERM_KEYS, "speed_mps"):
                np.testing.assert_allclose(column[key], info[key], rtol=1e-6, atol=1e-9, err_msg=key)
            for key in WALK_TERM_KEYS:
                sums[i][key] = sums[i].get(key, 0.0) + info[key]
            np.testing.assert_allclose(column["distance"], info["distance"], atol=1e-12)
            if not (terminated or truncated):
                assert infos[i] == {}  # the batch's info is an episode's end
            else:
                done_seen += 1
                for key in ("fell", "nonfinite", "friction", "command_mps"):
                    assert infos[i][key] == info[key]
                for key in (*WALK_TERM_KEYS, "speed_mps", "distance"):
                    np.testing.assert_allclose(infos[i][key], info[key], rtol=1e-6, atol=1e-9, err_msg=key)
                for key in WALK_TERM_KEYS:  # the episode's sum of each term
                    np.testing.assert_allclose(infos[i]["episode_terms"][key], sums[i].pop(key), atol=1e-9)
                truncated_seen += truncated
                np.testing.assert_allclose(infos[i]["terminal_observation"], obs, atol=1e-6)
                assert infos[i]["TimeLimit.truncated"] == truncated
                obs, _ = env.reset()
            np.testing.assert_allclose(obs_b[i], obs, atol=1e-6)
            np.testing.assert_array_equal(batch.sim.qpos[i], mj(env).data.qpos)
            np.testing.assert_array_equal(batch.sim.qvel[i], mj(env).data.qvel)
    assert done_seen > truncated_seen  # episodes fell and were reset
    if not update:
        assert truncated_seen >= 1  # and the spline walk under small residuals walked to the end
    assert pushed > 0, (done_seen, truncated_seen)


@pytest.mark.parametrize(
    ("update", "message"),
    [
        ({"randomization": {"payload": {"low": 0.0, "high": 1.0}}}, "no payload or incline"),
    ],
)
def test_what_the_batch_does_not_run_is_one_line(update: dict[str, Any], message: str) -> None:
    kwargs = _kwargs()
    task = kwargs["task"].model_dump()
    for key, value in update.items():
        task[key] = {**(task[key] or {}), **value} if isinstance(value, dict) else value
    with pytest.raises(ConfigError, match=message):
        BatchedCommandWalk({**kwargs, "task": WalkTaskConfig.model_validate(task)}, 2)


def test_an_env_that_blows_up_ends_its_own_episode() -> None:
    """A non-finite state in env 1 and a non-finite action in env 2: those two episodes end (``nonfinite``, zero
    reward, the last observation as the terminal one) and start again; env 0 walks on."""
    batch = BatchedCommandWalk(_kwargs(), 3, nthread=2)
    batch.seed(0)
    obs0 = np.asarray(batch.reset())
    batch.step(np.zeros((3, batch.n_act), np.float32))
    batch.sim.qvel[1, 0] = np.inf
    actions = np.zeros((3, batch.n_act), np.float32)
    actions[2, 0] = np.nan
    before = np.asarray(batch.last_obs).copy()
    obs, reward, done, infos = batch.step(actions)
    np.testing.assert_array_equal(done, [False, True, True])
    assert batch.step_info["nonfinite"].tolist() == [False, True, True]
    assert infos[0] == {} and infos[1]["nonfinite"] and infos[2]["nonfinite"]  # only an episode's end has an info
    assert reward[1] == 0.0 and reward[2] == 0.0 and reward[0] != 0.0
    np.testing.assert_array_equal(infos[1]["terminal_observation"], before[1])
    assert np.isfinite(np.asarray(obs)).all() and batch.sim.is_finite().all()  # both started again
    assert int(batch.steps[0]) == 2 and int(batch.steps[1]) == 0 and obs0.shape == np.asarray(obs).shape


def test_push_recovery_trials_start_again_from_the_state_before_the_push() -> None:
    """``task.recovery`` on the batch: each walk's push is tried ``trials`` times from the state kept just before
    it (the physics rows, the clock, the observation), each trial with a new impulse, ended ``after_s`` after the
    push or at a fall; then a new walk."""
    push = {"per_episode": 1, "impulse": {"low": 1.0, "high": 2.5}, "duration": 0.1}
    base = _kwargs()["task"].model_dump()
    kwargs = _kwargs(randomization={**base["randomization"], "push": push}, recovery={"trials": 3, "after_s": 0.6})
    venv = BatchedCommandWalk(kwargs, 2, nthread=1)
    venv.seed(5)
    venv.reset()
    starts: dict[int, list[tuple[int, float, float, float, np.ndarray, np.ndarray]]] = {0: [], 1: []}
    zero = np.zeros((2, venv.n_act))
    for _ in range(600):
        obs, _, done, infos = venv.step(zero)
        for i in map(int, np.flatnonzero(done)):
            if infos[i]["trial"] < 3 and venv.trial[i] > 1:  # a retry began: where it starts from
                starts[i].append(
                    (
                        int(venv.trial[i]),
                        float(venv.sim.time[i]),
                        float(venv.push_force[i, 0]),
                        float(venv.push_t0[i, 0]),
                        venv.sim.qpos[i].copy(),
                        np.asarray(obs)[i].copy(),
                    )
                )
            ended_by_time = infos[i]["TimeLimit.truncated"] and infos[i]["trial"] > 0
            assert ended_by_time or infos[i]["fell"] or venv.steps[i] >= venv.max_steps
    for i, seen in starts.items():
        assert len(seen) >= 2, f"env {i} retried its push fewer than twice"
        for trial, at, _, t0, _, _ in seen:  # kept in the control step the push starts in
            assert 2 <= trial <= 3 and at < t0 + 1e-9 < at + venv.control_dt
        for (ta, time_a, fa, t0a, qa, oa), (tb, time_b, fb, t0b, qb, ob) in itertools.pairwise(seen):
            if tb == ta + 1:  # two trials of the same walk: the same start, another push
                assert time_a == time_b and t0a == t0b and fa != fb
                np.testing.assert_array_equal(qa, qb)
                np.testing.assert_array_equal(oa, ob)


def test_a_batched_run_validates_on_one_batch_of_the_single_envs_episodes() -> None:
    """``eval_episodes`` validation episodes are one batch, episode ``i`` the single env's seeded ``eval_seed + i``;
    every validation replays them (the batch seeded again after its auto-resets)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from biped.rl.evaluate import ZeroResidual
    from biped.rl.train import validation_env

    cfg = load_train_config("configs/walk.yaml")
    env_cfg = cfg.env.model_copy(update={"episode_duration": SHORT})
    cfg = cfg.model_copy(update={"eval_episodes": 3, "eval_seed": 77, "env": env_cfg})
    env = validation_env(cfg)
    assert isinstance(env, BatchedCommandWalk) and env.num_envs == 3
    policy = ZeroResidual(env.n_act)  # the spline walk under the residual
    runs: list[list[float]] = []
    for _ in range(2):
        env.seed(cfg.eval_seed)
        # SB3's protocol lists state before deterministic; evaluate_policy passes them all by keyword
        returns, _ = evaluate_policy(policy, env, n_eval_episodes=3, return_episode_rewards=True)  # type: ignore[arg-type]
        assert isinstance(returns, list)
        runs.append(returns)
    single = BipedCommandWalkEnv(**cfg.env.env_kwargs())
    expected = []
    for i in range(3):
        single.reset(seed=cfg.eval_seed + i)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = single.step(np.zeros(env.n_act, dtype=np.float32))
            total += float(reward)
            done = terminated or truncated
        expected.append(total)
    for returns in runs:  # in the order the episodes ended
        np.testing.assert_allclose(sorted(returns), sorted(expected), rtol=1e-5)
    assert len(set(np.round(expected, 6))) == 3  # three different episodes


def test_more_validation_episodes_than_a_batch_holds_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code, _, err = run_cli(
        ["train", "--config", "configs/walk.yaml", "--set", "eval_episodes=257", "--out", str(out)], capsys
    )
    assert_one_line_error(code, err, "eval_episodes = 257: a batched run validates on one batch, 1 to 256")
    assert not out.exists()
