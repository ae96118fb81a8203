"""Which of a run's validated models is its best: the validation return, or the walking task's targets first.

``selection.rule: specs`` (:class:`~biped.rl.config.SelectionConfig`): at every validation the model also walks
nominal walks, ``selection.episodes`` at each of three commands (the command range's ends and the reference gait's
speed), on the robot the run trains, with no push and no randomization but the floor's friction
(:func:`~biped.envs.walk_config.evaluation_task`), from the run's validation seeds (``eval_seed`` on), all in one
batch (:class:`~biped.envs.walk_batch.BatchedCommandWalk`). A model meets the targets if no walk falls and each
command's mean walking speed is within ``speed_tolerance`` of it (``stand_tolerance`` m/s of the stand): the
targets' form of docs/RESULTS.md, on seeds that no reported figure uses. Of the models that meet them the best has the
highest validation return (the training task's own episodes, pushes included); until one meets them, the best is the
one with the fewest falls, then the smallest worst speed error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from biped.envs.walk_batch import BatchedCommandWalk
from biped.envs.walk_config import WalkTaskConfig, evaluation_task
from biped.rl.config import SelectionConfig, TrainConfig

#: How a validated model ranks: ``(1, return)`` if it meets the targets, else ``(0, -falls, -worst error)``.
Rank = tuple[float, ...]


@dataclass(frozen=True)
class NominalWalks:
    """A model's nominal validation walks: the commands, each one's mean walking speed over its walks (NaN where
    none reached its walking phase) and the falls among all of them."""

    commands: tuple[float, ...]
    speeds: tuple[float, ...]
    falls: int

    def errors(self, cfg: SelectionConfig) -> list[float]:
        """Each command's speed error in tolerances (1 = at the tolerance; inf without a speed)."""
        out = []
        for command, speed in zip(self.commands, self.speeds, strict=True):
            tolerance = cfg.speed_tolerance * abs(command) if command != 0 else cfg.stand_tolerance
            out.append(abs(speed - command) / tolerance if np.isfinite(speed) else np.inf)
        return out

    def meets(self, cfg: SelectionConfig) -> bool:
        return self.falls == 0 and max(self.errors(cfg)) <= 1.0

    def rank(self, mean_return: float, cfg: SelectionConfig) -> Rank:
        if self.meets(cfg):
            return (1.0, mean_return)
        return (0.0, -float(self.falls), -max(self.errors(cfg)))


class NominalValidation:
    """The nominal validation walks of a ``selection.rule: specs`` run, one batch of ``3 x selection.episodes``
    envs (env ``i`` seeded ``eval_seed + i``)."""

    def __init__(self, cfg: TrainConfig) -> None:
        kwargs = cfg.pinned().env.env_kwargs()
        task: WalkTaskConfig = kwargs["task"]
        kwargs["task"] = evaluation_task(task)
        self.cfg, self.seed = cfg.selection, cfg.eval_seed
        n = cfg.selection.episodes
        probe = BatchedCommandWalk(kwargs, 1, nthread=1)  # the command levels, as the template plans them
        speeds, gait_speed = probe.template.speeds, probe.template.gait_base.speed
        probe.close()
        ends = (min(speeds), min(speeds, key=lambda v: abs(v - gait_speed)), max(speeds))
        self.commands = tuple(dict.fromkeys(ends))  # fewer where the range ends at the gait's speed
        self.env = BatchedCommandWalk(kwargs, n * len(self.commands))
        self._options = [{"speed": c} for c in self.commands for _ in range(n)]

    def run(self, model: Any) -> NominalWalks:
        """Each env's first walk under ``model``'s deterministic actions."""
        env = self.env
        env.seed(self.seed)
        env.set_options(self._options)
        obs = env.reset()
        n = env.num_envs
        speeds, fell, ended = np.full(n, np.nan), np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        while not ended.all():
            actions, _ = model.predict(obs, deterministic=True)
            obs, _, dones, infos = env.step(actions)
            for i in np.flatnonzero(dones & ~ended):
                info = infos[i]
                fell[i] = bool(info["fell"]) or bool(info["nonfinite"])
                if info["walking_speed_mps"] is not None and not fell[i]:
                    speeds[i] = info["walking_speed_mps"]
            ended |= dones
        per = speeds.reshape(len(self.commands), -1)
        means = [float(np.mean(row)) if np.isfinite(row).all() else float("nan") for row in per]
        return NominalWalks(self.commands, tuple(means), int(fell.sum()))

    def close(self) -> None:
        self.env.close()
