"""Training callbacks, one hook each (SB3 style): episode statistics, checkpoints, fixed-seed evaluation, progress
bar, and stopping on a signal."""

from __future__ import annotations

import csv
import io
import re
import sys
import time
import warnings
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv
from tqdm import tqdm

from biped.envs.rewards import TERM_KEYS
from biped.io import atomic_write_bytes
from biped.rl.algos import save_model


def episode_columns(term_keys: tuple[str, ...] = TERM_KEYS) -> tuple[str, ...]:
    """Columns of ``episodes.csv`` for a task whose reward terms are ``term_keys``."""
    return (
        "timesteps",
        "episode_return",
        "episode_length",
        "mean_step_reward",
        "distance",
        "fell",
        "nonfinite",
        "friction",
        *term_keys,
        "env",  # index of the training env (0 .. n_envs - 1) the episode ran in
    )


#: The paper task's columns.
EPISODE_COLUMNS: tuple[str, ...] = episode_columns()
_CKPT = re.compile(r"^step_(\d+)\.zip$")


class EpisodeStatsCallback(BaseCallback):
    """Per finished training episode: a row in ``episodes.csv`` and TensorBoard scalars under ``episode/`` and
    ``reward_terms/`` (return, length, distance, fall, friction, the episode sum of every reward term, and the fall
    rate over the last 100 episodes). The term sums are the last info's ``episode_terms`` (the batched walking task
    and :class:`biped.rl.algos.EpisodeTerms` give them), so that only the steps that end an episode are read."""

    def __init__(self, csv_path: Path, window: int = 100, term_keys: tuple[str, ...] = TERM_KEYS) -> None:
        super().__init__()
        self.csv_path = csv_path
        self.term_keys = term_keys
        self.columns = episode_columns(term_keys)
        self._falls: deque[float] = deque(maxlen=window)
        self._ret = np.zeros(0)
        self._len = np.zeros(0, dtype=np.int64)

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        self._ret, self._len = np.zeros(n), np.zeros(n, dtype=np.int64)
        new = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        self._file = self.csv_path.open("a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(self.columns)

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals["infos"]
        rewards = self.locals["rewards"]
        dones = self.locals["dones"]
        self._ret += np.asarray(rewards, dtype=float)
        self._len += 1
        for i in np.flatnonzero(dones):
            self._finish(int(i), infos[i])
        return True

    def _finish(self, i: int, info: dict[str, Any]) -> None:
        fell = bool(info.get("fell", False)) or bool(info.get("nonfinite", False))
        self._falls.append(float(fell))
        ret, length = float(self._ret[i]), int(self._len[i])
        terms = info.get("episode_terms", {})
        sums = {k: float(terms.get(k, 0.0)) for k in self.term_keys}
        row = {
            "timesteps": self.num_timesteps,
            "episode_return": ret,
            "episode_length": length,
            "mean_step_reward": ret / max(length, 1),
            "distance": float(info.get("distance", 0.0)),
            "fell": int(fell),
            "nonfinite": int(bool(info.get("nonfinite", False))),
            "friction": float(info.get("friction", float("nan"))),
            **sums,
            "env": i,
        }
        self._writer.writerow([row[c] for c in self.columns])
        self._file.flush()
        log = self.logger.record
        log("episode/return", ret)
        log("episode/length", length)
        log("episode/mean_step_reward", row["mean_step_reward"])
        log("episode/distance", row["distance"])
        log("episode/fell", float(fell))
        log("episode/fall_rate", float(np.mean(self._falls)))
        log("episode/friction", row["friction"])
        for k, total in sums.items():
            log(f"reward_terms/{k.removeprefix('reward_')}", total)
        self._ret[i], self._len[i] = 0.0, 0

    def _on_training_end(self) -> None:
        self._file.close()


def checkpoint_paths(ckpt_dir: Path, steps: int) -> tuple[Path, Path]:
    """Model zip and replay buffer of the checkpoint at ``steps``."""
    return ckpt_dir / f"step_{steps}.zip", ckpt_dir / f"replay_buffer_{steps}.pkl"


def list_checkpoints(ckpt_dir: Path, with_buffer: bool = True) -> list[int]:
    """Step counts of the checkpoints that have a model and (``with_buffer``, off-policy runs) a replay buffer,
    oldest first."""
    if not ckpt_dir.is_dir():
        return []
    steps = [int(m.group(1)) for p in ckpt_dir.iterdir() if (m := _CKPT.match(p.name))]
    return sorted(s for s in steps if not with_buffer or checkpoint_paths(ckpt_dir, s)[1].is_file())


def save_checkpoint(model: Any, ckpt_dir: Path, keep_buffers: int) -> int:
    """Save model + replay buffer (an on-policy model has none) at the current step; keep every model zip but
    only the newest buffers."""
    steps = int(model.num_timesteps)
    zip_path, buf_path = checkpoint_paths(ckpt_dir, steps)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    if getattr(model, "replay_buffer", None) is None:
        save_model(model, zip_path)
        return steps
    tmp_buf = buf_path.with_name(f".{buf_path.name}.tmp")
    model.save_replay_buffer(tmp_buf)
    tmp_buf.replace(buf_path)
    save_model(model, zip_path)
    for old in list_checkpoints(ckpt_dir)[:-keep_buffers]:
        checkpoint_paths(ckpt_dir, old)[1].unlink(missing_ok=True)
    return steps


class CheckpointCallback(BaseCallback):
    """Every ``freq`` steps: model and replay buffer into ``checkpoints/`` (then ``on_save(steps)``). With N envs
    the step count grows by N per call, so the checkpoint comes at the first call at or past each multiple."""

    def __init__(self, ckpt_dir: Path, freq: int, keep_buffers: int, on_save: Callable[[int], None]) -> None:
        super().__init__()
        self.ckpt_dir, self.freq, self.keep_buffers, self.on_save = ckpt_dir, freq, keep_buffers, on_save
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps // self.freq > self._last // self.freq:
            self.on_save(save_checkpoint(self.model, self.ckpt_dir, self.keep_buffers))
        self._last = self.num_timesteps
        return True


class FixedSeedEvalCallback(EvalCallback):
    """SB3's :class:`EvalCallback`, but every evaluation replays the same episodes (same seeds, so the same initial
    noise and frictions), a resumed run keeps the earlier evaluations in ``evaluations.npz``, and each evaluation
    also records the training wall time at which it was made (``wall_s``, s since the run started, summed over
    sessions) and its fall share (``fell``, per episode).

    ``evaluations.npz`` has one writer, this callback, and is replaced whole (written beside, then renamed): SB3's
    own copy, without the wall times and falls, goes to ``.sb3_evaluations.npz``. A kill between two writes of the
    same file, or in the middle of one, could otherwise leave evaluations without their wall time (and the arrays
    of unequal length once the run resumed) or a file that no longer loads. Evaluations a file holds without a wall
    time or falls (a run from before they were recorded) keep NaN for them."""

    def __init__(self, eval_env: VecEnv, eval_seed: int, **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        self.npz_path: str | None = None if self.log_path is None else self.log_path + ".npz"
        if self.log_path is not None:  # where SB3's base class saves its own record: never read
            self.log_path = str(Path(self.log_path).with_name(".sb3_evaluations"))
        self.eval_seed = eval_seed
        self.evaluations_wall: list[float] = []
        self.evaluations_fell: list[list[float]] = []
        self._wall0 = 0.0
        self._t0 = time.time()

    def _init_callback(self) -> None:
        with warnings.catch_warnings():  # one eval env in this process, N training envs in subprocesses: intended
            warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
            super()._init_callback()
        if self.npz_path is not None and Path(self.npz_path).is_file():
            with np.load(self.npz_path) as old:
                keep = old["timesteps"] <= self.model.num_timesteps
                n = int(keep.sum())
                self.evaluations_timesteps = [int(t) for t in old["timesteps"][keep]]
                self.evaluations_results = [list(r) for r in old["results"][keep]]
                self.evaluations_length = [list(r) for r in old["ep_lengths"][keep]]
                wall = [float(w) for w in old["wall_s"][keep[: len(old["wall_s"])]]] if "wall_s" in old else []
                fell = [list(f) for f in old["fell"][keep[: len(old["fell"])]]] if "fell" in old else []
                self.evaluations_wall = wall + [float("nan")] * (n - len(wall))
                self.evaluations_fell = fell + [[float("nan")] * self.n_eval_episodes] * (n - len(fell))
                self._wall0 = max((w for w in wall if np.isfinite(w)), default=0.0)
            if self.evaluations_results:
                self.best_mean_reward = float(max(np.mean(r) for r in self.evaluations_results))

    def _on_training_start(self) -> None:
        self._t0 = time.time()

    def _on_training_end(self) -> None:
        self.eval_env.close()  # the validation env is this callback's own: made for the run, closed with it

    def _on_step(self) -> bool:
        if not (self.eval_freq > 0 and self.n_calls % self.eval_freq == 0):
            return super()._on_step()  # no validation in this step
        self.eval_env.seed(self.eval_seed)
        self._fell: list[float] = []
        n = len(self.evaluations_timesteps)
        with warnings.catch_warnings():  # a batch's returns are the env's own sums: no Monitor to read them from
            warnings.filterwarnings("ignore", "Evaluation environment is not wrapped with a ``Monitor``")
            keep_going = super()._on_step()
        if len(self.evaluations_timesteps) > n and self.npz_path is not None:
            self.evaluations_wall.append(self._wall0 + time.time() - self._t0)
            self.evaluations_fell.append(self._fell)
            buf = io.BytesIO()
            np.savez(
                buf,
                timesteps=self.evaluations_timesteps,
                results=self.evaluations_results,
                ep_lengths=self.evaluations_length,
                wall_s=self.evaluations_wall,
                fell=self.evaluations_fell,
            )
            atomic_write_bytes(self.npz_path, buf.getvalue())
        return keep_going

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        """Called by SB3's evaluation after every step: note each finished episode's fall."""
        super()._log_success_callback(locals_, globals_)
        if locals_["done"]:
            info = locals_["info"]
            self._fell.append(float(bool(info.get("fell", False)) or bool(info.get("nonfinite", False))))


class ProgressBarCallback(BaseCallback):
    """A tqdm bar over the run's total steps that starts at the resumed step count."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: tqdm[Any] | None = None

    def _on_training_start(self) -> None:
        interactive = sys.stderr.isatty()
        self.bar = tqdm(
            total=self.total,
            initial=self.num_timesteps,
            unit="step",
            dynamic_ncols=True,
            smoothing=0.05,
            mininterval=0.2 if interactive else 30.0,  # a log file gets a line every 30 s, not 5 per second
        )

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class StopFlagCallback(BaseCallback):
    """Returns ``False`` (SB3: stop training) once ``should_stop()`` is true, e.g. after Ctrl-C or SIGTERM."""

    def __init__(self, should_stop: Callable[[], bool]) -> None:
        super().__init__()
        self.should_stop = should_stop

    def _on_step(self) -> bool:
        return not self.should_stop()
