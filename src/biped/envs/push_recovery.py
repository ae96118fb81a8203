"""Push-recovery training over the walking task (``biped/BipedPushRecovery-v0``): many more pushes per hour.

In the walking task a push is rare: two per 20-s episode, most of them weak, so that a million training steps hold
a few hundred pushes of the strength the evaluation asks a policy to survive. Here each walk has one push
(``randomization.push`` with ``per_episode: 1``). The state just before it is kept (a copy of the env), and the push
is tried ``recovery.trials`` times from that state, each trial with an impulse and sign drawn anew from
``randomization.push`` (forward or backward with equal chance) and with fresh sensor noise. A trial ends
``recovery.after_s`` s after its push starts (truncated, so that a learner bootstraps the value of where it stands)
or at a fall; then the next trial starts from the kept state, and after the last one a new walk starts with every
randomization drawn anew. The walk up to the push is trained on as in the walking task, so the policy keeps
walking.

Everything else (observation, action, reward, randomization, the fall test) is the walking task's:
:class:`~biped.envs.command_walk.BipedCommandWalkEnv`, whose object this wrapper restores in place (its attributes
are replaced by a copy of the kept state's), so that ``env.unwrapped`` stays the env that runs. A policy trained
here is evaluated on the walking task itself (:func:`~biped.envs.walk_config.evaluation_task` drops ``recovery``).
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.perturbations import Push
from biped.envs.walk_config import WalkTaskConfig, as_task
from biped.errors import ConfigError


class PushRecoveryEnv(gym.Wrapper[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]):
    """The walking task (keywords as :class:`BipedCommandWalkEnv`'s) with each walk's push tried
    ``task.recovery.trials`` times from the state before it. ``info["recovery"]``: the trial (1 is the walk's own
    push), the number of trials, and the trial's push ``(t0, impulse)``."""

    metadata = BipedCommandWalkEnv.metadata  # read from the class by gym.make

    def __init__(self, task: WalkTaskConfig | dict[str, Any] | None = None, **kwargs: Any) -> None:
        task = as_task(task)
        if task.recovery is None:
            raise ConfigError("biped/BipedPushRecovery-v0 needs a task.recovery block (trials, after_s)")
        env = BipedCommandWalkEnv(task=task, **kwargs)
        super().__init__(env)
        self.base = env
        self.recovery = task.recovery
        self._rng = np.random.default_rng()
        self._kept: tuple[BipedCommandWalkEnv, NDArray[np.float32]] | None = None  # the env before the push, its obs
        self._trial = 0
        self._push: Push | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        base = self.base
        # a walk that ended before its push kept nothing: a new walk
        if self._kept is not None and self._trial < self.recovery.trials and seed is None:
            env, obs = self._kept
            base.__dict__.update(copy.deepcopy(env).__dict__)
            base.np_random = np.random.default_rng(int(self._rng.integers(2**63)))  # fresh sensor noise
            assert self._push is not None
            p = base.task.randomization.push
            sign = float(self._rng.choice([-1.0, 1.0]))
            impulse = float(self._rng.uniform(p.impulse.low, p.impulse.high)) * sign
            self._push = Push(self._push.t0, p.duration, impulse)
            self._apply(self._push)
            self._trial += 1
            info = base._info(fell=False, nonfinite=False, healthy=True)
            return obs.copy(), self._with_trial(info)
        obs, info = base.reset(seed=seed, options=options)
        self._kept, self._trial = None, 1
        self._push = base.pusher.pushes[0] if base.pusher.pushes else None
        return obs, self._with_trial(info)

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        base, push = self.base, self._push
        if push is not None and self._kept is None and base.sim.time + base.control_dt > push.t0 + 1e-9:
            self._kept = (copy.deepcopy(base), base._last_obs.copy())  # the push starts in this control step
        obs, reward, terminated, truncated, info = base.step(action)
        if push is not None and not terminated and base.sim.time >= push.t0 + self.recovery.after_s - 1e-9:
            truncated = True
        return obs, reward, terminated, truncated, self._with_trial(info)

    def _apply(self, push: Push | None) -> None:
        """Make ``push`` (or none) the one the walk's pusher applies and its ``info["randomization"]`` reports."""
        pushes = () if push is None else (push,)
        self.base.pusher.reset(pushes)
        self.base._randomization["pushes"] = [(q.t0, q.impulse) for q in pushes]

    def _with_trial(self, info: dict[str, Any]) -> dict[str, Any]:
        push = None if self._push is None else (self._push.t0, self._push.impulse)
        info["recovery"] = {"trial": self._trial, "trials": self.recovery.trials, "push": push}
        return info
