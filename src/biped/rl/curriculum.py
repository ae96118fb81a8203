"""The walking task's command curriculum: the commanded speeds a training run walks worst are drawn more often.

A policy trained on six command levels, each a sixth of the episodes, can lose one of them (the fast walk turns
into standing, docs/pure.md) while the others are walked well; a sixth of the samples is then all it gets to find
that walk again. Here each level keeps a score, the smoothed mean of its episodes' tracking reward per step over
the reward's maximum (1: the reference's speed every step walked; about 0: standing at a walking command), and the
next episodes' commands are drawn with probabilities proportional to ``floor + 1 − score``
(:class:`biped.rl.config.CommandCurriculumConfig`). It changes the training envs' draws only
(``set_command_weights`` of :class:`biped.envs.command_walk.BipedCommandWalkEnv`, one
call for a whole batch): validation and evaluation envs keep drawing every level alike.

The scores start at 1 (every level drawn alike) and change only with the run's own episodes, so the same seed
gives the same draws. Each PPO rollout appends the scores and probabilities to the run's ``curriculum.csv``, which
a resumed run reads back.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.callbacks import BaseCallback

from biped.rl.config import CommandCurriculumConfig

CURRICULUM_FILE = "curriculum.csv"


class CommandCurriculum:
    """Per command level a score in [0, 1] and the draw's probabilities that follow from the scores."""

    def __init__(self, speeds: Sequence[float], cfg: CommandCurriculumConfig) -> None:
        self.speeds = np.asarray(speeds, dtype=np.float64)
        self.cfg = cfg
        self.score = np.ones(len(self.speeds))

    def level_of(self, command: float) -> int:
        """The level of a drawn command (the nearest of :attr:`speeds`)."""
        return int(np.argmin(np.abs(self.speeds - command)))

    def update(self, command: float, score: float) -> None:
        """One more episode at ``command`` that scored ``score`` (clipped to [0, 1])."""
        k = self.level_of(command)
        self.score[k] += self.cfg.smoothing * (min(max(score, 0.0), 1.0) - self.score[k])

    def weights(self) -> NDArray[np.float64]:
        """Each level's probability in the next draws: proportional to ``floor + 1 − score``."""
        w = self.cfg.floor + 1.0 - self.score
        return np.asarray(w / w.sum(), dtype=np.float64)


def episode_score(info: dict[str, Any], step_max: float) -> float:
    """An ended training episode's score: its tracking reward per step walked over ``step_max``, the most a step can
    earn (the tracking weight times the control step: the rewards are rates). A fall ends the steps counted, it
    scores nothing itself: most training falls are the pushes', which the curriculum is not for."""
    length = int(info["episode"]["l"])
    tracking = float(info.get("episode_terms", {}).get("reward_tracking", 0.0))
    return tracking / (step_max * max(length, 1))


class CommandCurriculumCallback(BaseCallback):
    """Scores every ended training episode into a :class:`CommandCurriculum` and sets the training envs' command
    probabilities after each step that ended one (``tracking_weight``: the task's, per second); logs the
    probabilities to TensorBoard (``curriculum/``) and, at every rollout's end, a row of ``csv_path``."""

    def __init__(self, curriculum: CommandCurriculum, tracking_weight: float, csv_path: Path) -> None:
        super().__init__()
        self.curriculum = curriculum
        self.tracking_weight = tracking_weight
        self.csv_path = csv_path
        self._step_max = tracking_weight

    def _columns(self) -> list[str]:
        levels = [f"{v:g}" for v in self.curriculum.speeds]
        return ["timesteps", *(f"score_{v}" for v in levels), *(f"p_{v}" for v in levels)]

    def _on_training_start(self) -> None:
        self._step_max = self.tracking_weight * float(self.training_env.get_attr("control_dt")[0])
        if self.csv_path.is_file():  # a resumed run: the scores of its last rollout before the checkpoint
            with self.csv_path.open(newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["timesteps"]) <= self.num_timesteps]
            if rows:
                levels = [f"{v:g}" for v in self.curriculum.speeds]
                self.curriculum.score = np.array([float(rows[-1][f"score_{v}"]) for v in levels])
        self._set()

    def _set(self) -> None:
        self.training_env.env_method("set_command_weights", self.curriculum.weights())

    def _on_step(self) -> bool:
        ended = np.flatnonzero(self.locals["dones"])
        infos: list[dict[str, Any]] = self.locals["infos"]
        for i in ended:
            info = infos[int(i)]
            self.curriculum.update(float(info["command_mps"]), episode_score(info, self._step_max))
        if len(ended):
            self._set()
        return True

    def _on_rollout_end(self) -> None:
        c = self.curriculum
        p = c.weights()
        for v, pk in zip(c.speeds, p, strict=True):
            self.logger.record(f"curriculum/p_{v:g}", float(pk))
        new = not self.csv_path.is_file()
        with self.csv_path.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(self._columns())
            w.writerow([self.num_timesteps, *(round(float(s), 6) for s in c.score), *(round(float(q), 6) for q in p)])
