"""The walking task's command curriculum (:mod:`biped.rl.curriculum`): the levels walked worst are drawn more often,
in the training envs only, and a resumed run carries on from its scores."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from biped.configio import merge, read_config
from biped.envs.walk_batch import BatchedCommandWalk
from biped.errors import ConfigError
from biped.paths import CONFIG_DIR
from biped.rl.config import CommandCurriculumConfig
from biped.rl.curriculum import CommandCurriculum, CommandCurriculumCallback, episode_score
from test_cli_rl import assert_one_line_error, run_cli
from test_walk_task import SHORT, make, nominal_task

SPEEDS = (0.0, 0.25, 0.5)
THREE = {"low": 0.0, "high": 0.5, "levels": 3}


def test_a_failing_level_is_drawn_up_to_one_plus_floor_over_floor_times_as_often() -> None:
    c = CommandCurriculum(SPEEDS, CommandCurriculumConfig(floor=0.25, smoothing=0.5))
    np.testing.assert_allclose(c.weights(), [1 / 3] * 3)  # scores start at 1: every level alike
    c.update(0.49, 0.0)  # the nearest level, smoothed: 1 + 0.5 (0 - 1)
    assert c.score.tolist() == [1.0, 1.0, 0.5]
    for _ in range(60):
        c.update(0.5, -3.0)  # clipped to 0
    assert c.score[2] == pytest.approx(0.0, abs=1e-12)
    w = c.weights()
    assert w[2] / w[0] == pytest.approx((1 + 0.25) / 0.25)
    assert w.sum() == pytest.approx(1.0)


def test_an_episode_scores_its_tracking_share_of_the_steps_it_walked() -> None:
    info: dict[str, Any] = {"episode": {"l": 50}, "episode_terms": {"reward_tracking": 40.0}, "fell": False}
    assert episode_score(info, step_max=2.0) == pytest.approx(0.4)
    assert episode_score({**info, "fell": True}, step_max=2.0) == pytest.approx(0.4)


def test_the_single_env_draws_its_commands_with_the_weights_and_uniformly_without() -> None:
    env = make(nominal_task(command=THREE))
    before = [env.draw_episode(np.random.default_rng(s)).command for s in range(40)]
    assert set(before) == set(env.speeds)
    env.set_command_weights([0.0, 0.0, 3.0])
    assert {env.draw_episode(np.random.default_rng(s)).command for s in range(40)} == {env.speeds[2]}
    assert env.draw_episode(np.random.default_rng(0), speed=0.0).command == 0.0  # a fixed speed wins
    env.set_command_weights(None)  # uniform again, the same draws as before
    assert [env.draw_episode(np.random.default_rng(s)).command for s in range(40)] == before
    for bad in ([1.0, 1.0], [1.0, -1.0, 1.0], [0.0, 0.0, 0.0], [np.nan, 1.0, 1.0]):
        with pytest.raises(ValueError, match="command weights: 3 non-negative numbers"):
            env.set_command_weights(bad)
    env.close()


def test_a_batch_takes_the_weights_for_all_its_envs_and_no_other_method() -> None:
    batch = BatchedCommandWalk({"task": nominal_task(command=THREE), "episode_duration": SHORT}, 4, nthread=1)
    assert batch.env_method("set_command_weights", [1.0, 0.0, 0.0]) == [None] * 4
    batch.seed(0)
    batch.reset()
    assert batch.command.tolist() == [0.0] * 4
    with pytest.raises(ConfigError, match="no per-env method"):
        batch.env_method("reset")
    batch.close()


class _Recorder:
    """A model whose training env records the command weights it is given, and whose logger the scalars."""

    def __init__(self) -> None:
        self.weights: list[list[float]] = []
        self.logged: dict[str, float] = {}
        self.logger = self

    def get_env(self) -> _Recorder:
        return self

    def get_attr(self, name: str) -> list[float]:
        assert name == "control_dt"
        return [0.5]

    def record(self, key: str, value: float) -> None:
        self.logged[key] = value

    def env_method(self, name: str, w: Any) -> None:
        assert name == "set_command_weights"
        self.weights.append(list(w))


def _callback(tmp_path: Path) -> tuple[CommandCurriculumCallback, _Recorder]:
    c = CommandCurriculum(SPEEDS, CommandCurriculumConfig(floor=0.25, smoothing=0.5))
    cb = CommandCurriculumCallback(c, tracking_weight=2.0, csv_path=tmp_path / "curriculum.csv")
    env = _Recorder()
    cb.model = env  # type: ignore[assignment]
    return cb, env


def test_the_callback_scores_ended_episodes_and_a_resumed_run_reads_its_scores_back(tmp_path: Path) -> None:
    cb, env = _callback(tmp_path)
    cb.num_timesteps = 0
    cb._on_training_start()
    assert env.weights == [pytest.approx([1 / 3] * 3)]
    walked = {"command_mps": 0.0, "episode": {"l": 10}, "episode_terms": {"reward_tracking": 10.0}}
    fell = {"command_mps": 0.5, "episode": {"l": 10}, "episode_terms": {"reward_tracking": 9.0}, "fell": True}
    # scores 9 / (10 steps x 2 weight x 0.5 s): 0.9; smoothed, 1 + 0.5 (0.9 - 1)
    cb.locals = {"dones": np.array([False, False]), "infos": [{}, {}]}
    cb._on_step()
    assert len(env.weights) == 1  # no episode ended: nothing set
    cb.locals = {"dones": np.array([True, True]), "infos": [walked, fell]}
    cb._on_step()
    assert cb.curriculum.score.tolist() == [1.0, 1.0, 0.95]
    assert env.weights[-1] == pytest.approx(list(cb.curriculum.weights()))
    assert env.weights[-1][2] > env.weights[-1][0]
    cb.num_timesteps = 100
    cb._on_rollout_end()
    assert env.logged["curriculum/p_0.5"] == pytest.approx(env.weights[-1][2])
    cb.curriculum.update(0.5, 0.0)
    cb.num_timesteps = 200
    cb._on_rollout_end()
    resumed, env2 = _callback(tmp_path)
    resumed.num_timesteps = 150  # the checkpoint lies between the two rows: the first one's scores
    resumed._on_training_start()
    assert resumed.curriculum.score.tolist() == [1.0, 1.0, 0.95]
    assert env2.weights == [pytest.approx(list(resumed.curriculum.weights()))]


@pytest.mark.parametrize(
    ("update", "field"),
    [
        ({"command_curriculum": {"floor": 0.0}}, "command_curriculum.floor"),
        ({"command_curriculum": {"smoothing": 1.5}}, "command_curriculum.smoothing"),
        ({"env": {"task": {"command": {"levels": 1}}}}, "command_curriculum: needs the walking task"),
    ],
)
def test_a_bad_curriculum_is_one_line_and_writes_nothing(
    tmp_path: Path, update: dict[str, Any], field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = merge(read_config(CONFIG_DIR / "walk_pure.yaml"), update)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(path), "--out", str(out)], capsys)
    assert_one_line_error(code, err, field)
    assert not out.exists()
