"""Train, checkpoint and resume a run; the run folder is the unit of reproducibility.

Run folder layout (``--out DIR``)::

    DIR/config.yaml              the full resolved TrainConfig (what --resume reads)
    DIR/run.json                 status, step count, wall time, command, machine, library versions
    DIR/episodes.csv             one row per training episode: return, length, distance, fall, friction, terms
    DIR/tb/<ALGO>_0/             TensorBoard events (episode/, reward_terms/, eval/, train/, rollout/, time/)
    DIR/checkpoints/step_N.zip   the model every checkpoint_freq steps, on Ctrl-C/SIGTERM and at the end
    DIR/checkpoints/replay_buffer_N.pkl   the replay buffer beside it (only the newest keep_buffers are kept)
    DIR/eval/evaluations.npz     fixed-seed evaluations (SB3 EvalCallback format)
    DIR/eval/best_model.zip      the model with the best mean evaluation return so far
    DIR/final_model.zip          the model when the run reached its step budget

No observation or reward normalization is used (the paper has none), so there are no statistics to checkpoint.

With ``n_envs`` > 1 every vector step collects ``n_envs`` transitions; step counts (``timesteps``, checkpoint and
evaluation cadence, ``learning_starts``, the buffer size) count transitions, and ``gradient_steps``/``train_freq``
keep their update-to-data ratio (see :func:`biped.rl.algos.vec_train_freq`).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from biped.errors import BipedError
from biped.io import write_json
from biped.rl.algos import (
    ALGO_CLASSES,
    copy_weights,
    load_policy,
    make_env,
    make_model,
    make_vec_env,
    save_model,
    seed_everything,
    tag_model,
    vec_train_freq,
)
from biped.rl.callbacks import (
    CheckpointCallback,
    EpisodeStatsCallback,
    FixedSeedEvalCallback,
    ProgressBarCallback,
    StopFlagCallback,
    checkpoint_paths,
    list_checkpoints,
    save_checkpoint,
)
from biped.rl.config import ON_POLICY, TrainConfig, init_model_path, load_train_config, save_config
from biped.rl.provenance import PROVENANCE_ATTR, command_line, provenance
from biped.rl.signals import graceful_stop

CONFIG_FILE = "config.yaml"
RUN_FILE = "run.json"
WARM_START_FILE = "warm_start.json"  # the imitation warm start's data and fit (biped.rl.imitation)
FINAL_MODEL = "final_model.zip"
BEST_MODEL = "eval/best_model.zip"


class RunDirError(BipedError):
    """The run folder cannot be created or resumed."""


def _versions(backend: str = "sb3") -> dict[str, str]:
    import gymnasium
    import mujoco
    import stable_baselines3
    import torch

    out = {
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }
    if backend == "sbx":
        import jax
        import sbx

        out |= {"sbx": sbx.__version__, "jax": jax.__version__}
    return out


class _RunLog:
    """``run.json``: updated at start, at every checkpoint and at the end."""

    def __init__(self, out: Path, cfg: TrainConfig, started: float | None = None) -> None:
        self.path = out / RUN_FILE
        old: dict[str, Any] = json.loads(self.path.read_text()) if self.path.is_file() else {}
        self.data: dict[str, Any] = {
            "algo": cfg.algo,
            "backend": cfg.backend,
            "n_envs": cfg.n_envs,
            "target_timesteps": cfg.timesteps,
            "timesteps": old.get("timesteps", 0),
            "status": "running",
            "sessions": old.get("sessions", []),
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "processor": platform.machine()},
            "versions": _versions(cfg.backend),
        }
        self.t0 = time.time() if started is None else started  # the session's wall time counts from here
        self._cpu0 = (time.time(), time.process_time())  # for the cores it keeps busy from here on
        self.data["sessions"].append(
            {"started": datetime.now(UTC).isoformat(timespec="seconds"), "argv": sys.argv, "pid": os.getpid()}
        )
        self.write()

    def update(self, timesteps: int, status: str | None = None) -> None:
        s = self.data["sessions"][-1]
        s["wall_s"] = round(time.time() - self.t0, 1)
        # the cores this session kept busy since its run log opened: CPU time of all the process's threads / wall
        s["cores_busy"] = round((time.process_time() - self._cpu0[1]) / max(time.time() - self._cpu0[0], 1e-3), 2)
        s["end_timesteps"] = timesteps
        self.data["timesteps"] = timesteps
        self.data["wall_s_total"] = round(sum(x.get("wall_s", 0.0) for x in self.data["sessions"]), 1)
        if status is not None:
            self.data["status"] = status
        self.write()

    def write(self) -> None:
        write_json(self.path, self.data)


def _term_keys(cfg: TrainConfig) -> tuple[str, ...]:
    """The reward terms of the run's task (the columns of episodes.csv after the common ones)."""
    if cfg.env.task is None:
        from biped.envs.rewards import TERM_KEYS

        return TERM_KEYS
    from biped.envs.walk_rewards import WALK_TERM_KEYS

    return WALK_TERM_KEYS


def validation_env(cfg: TrainConfig) -> VecEnv:
    """The env of the run's fixed validation episodes (``eval_episodes`` of them, the first seeded ``eval_seed``).
    A batched run's are one batch of ``eval_episodes`` envs, stepped together (env ``i`` lives the episode that the
    single env seeded ``eval_seed + i`` lives); any other run's are one env, its episodes one after the other."""
    if cfg.vec_env == "batch":
        return make_vec_env(cfg.env.env_kwargs(), cfg.eval_episodes, kind="batch")
    return DummyVecEnv([lambda: make_env(cfg.env.env_kwargs())])


def _callbacks(
    cfg: TrainConfig, out: Path, log: _RunLog, stop: Any, progress: bool, extra: list[BaseCallback]
) -> list[BaseCallback]:
    cbs: list[BaseCallback] = [
        EpisodeStatsCallback(out / "episodes.csv", term_keys=_term_keys(cfg)),
        CheckpointCallback(out / "checkpoints", cfg.checkpoint_freq, cfg.keep_buffers, log.update),
        FixedSeedEvalCallback(
            validation_env(cfg),
            eval_seed=cfg.eval_seed,
            n_eval_episodes=cfg.eval_episodes,
            eval_freq=-(-cfg.eval_freq // cfg.n_envs),  # SB3 counts callback calls: one per vector step
            log_path=str(out / "eval"),
            best_model_save_path=str(out / "eval"),
            deterministic=True,
            verbose=0,
        ),
        StopFlagCallback(stop),
    ]
    if progress:
        cbs.append(ProgressBarCallback(cfg.timesteps))
    return cbs + extra


def _learn(
    model: BaseAlgorithm, cfg: TrainConfig, out: Path, log: _RunLog, progress: bool, extra: list[BaseCallback]
) -> Path:
    """Train up to ``cfg.timesteps`` in total; on a stop request or at the end, checkpoint and return it."""
    remaining = cfg.timesteps - model.num_timesteps
    with graceful_stop() as stop:
        try:
            if remaining > 0:
                model.learn(
                    remaining,
                    callback=CallbackList(_callbacks(cfg, out, log, stop, progress, extra)),
                    reset_num_timesteps=False,
                    tb_log_name=cfg.algo.upper(),
                    log_interval=1,  # dump TensorBoard scalars after every episode
                )
        finally:
            if model.env is not None:
                model.env.close()  # ends the subprocesses of a SubprocVecEnv
        steps = save_checkpoint(model, out / "checkpoints", cfg.keep_buffers)
        done = steps >= cfg.timesteps
        if done:
            save_model(model, out / FINAL_MODEL)
        log.update(steps, "finished" if done else "interrupted")
        if stop.signal is not None:
            print(f"stopped by signal {stop.signal} at step {steps}; resume with: biped train --resume {out}")
    return checkpoint_paths(out / "checkpoints", steps)[0]


def train(
    cfg: TrainConfig,
    out: str | Path,
    progress: bool = True,
    started: float | None = None,
    callbacks: list[BaseCallback] | None = None,
    argv: list[str] | None = None,
) -> Path:
    """Start a new run in ``out`` (which must not hold a run already). Returns the last checkpoint's model zip.
    ``started``: when the command began (``time.time()``; default now): the run's reported wall time counts from
    there, start-up (imports, gait planning, JIT) included. ``callbacks``: more SB3
    callbacks for the run (a sweep's progress report). ``argv``: the command that started the run, for its models'
    provenance (default ``sys.argv``)."""
    started = time.time() if started is None else started
    out = Path(out)
    if (out / CONFIG_FILE).exists():
        raise RunDirError(f"{out} already holds a run; resume it with --resume {out} or choose another --out")
    if cfg.algo not in ON_POLICY:
        vec_train_freq(cfg.hyper.train_freq, cfg.hyper.gradient_steps, cfg.n_envs)  # refuse before writing anything
    cfg = cfg.pinned()  # config.yaml and every model zip's env keywords name the robot and gait trained on
    init = None if cfg.init_from is None else init_model_path(cfg.init_from)
    seed_everything(cfg.seed, cfg.torch_threads)
    env = make_vec_env(cfg.env.env_kwargs(), cfg.n_envs, seed=cfg.seed, kind=cfg.vec_env)
    model = make_model(cfg, env, tensorboard_log=str(out / "tb"))
    setattr(model, PROVENANCE_ATTR, provenance(cfg.model_dump(mode="json"), _versions(cfg.backend), argv))
    if init is not None:
        try:
            copy_weights(model, init)
        except BipedError:
            env.close()
            raise
    out.mkdir(parents=True, exist_ok=True)  # only now: a refused config leaves no half-made run folder
    save_config(cfg, out / CONFIG_FILE)
    if cfg.warm_start is not None:
        from biped.envs.walk_batch import BatchedCommandWalk
        from biped.rl.imitation import warm_start

        assert isinstance(env, BatchedCommandWalk)  # the config refuses a warm start on any other env
        write_json(out / WARM_START_FILE, warm_start(model, env, cfg.warm_start, cfg.hyper.gamma, cfg.seed))
    log = _RunLog(out, cfg, started)
    return _learn(model, cfg, out, log, progress, callbacks or [])


def resume(
    out: str | Path,
    timesteps: int | None = None,
    progress: bool = True,
    started: float | None = None,
    callbacks: list[BaseCallback] | None = None,
    argv: list[str] | None = None,
) -> Path:
    """Continue the run in ``out`` from its newest checkpoint (model + replay buffer); the step count continues.
    ``timesteps`` raises (or lowers) the run's total step budget; ``started`` and ``callbacks`` as in
    :func:`train`."""
    started = time.time() if started is None else started
    out = Path(out)
    if not (out / CONFIG_FILE).is_file():
        raise RunDirError(f"{out}: not a run folder (no {CONFIG_FILE})")
    _refuse_if_running(out)
    cfg = load_train_config(out / CONFIG_FILE)
    if timesteps is not None:
        cfg = cfg.model_copy(update={"timesteps": timesteps})
        save_config(cfg, out / CONFIG_FILE)
    on_policy = cfg.algo in ON_POLICY
    ckpts = list_checkpoints(out / "checkpoints", with_buffer=not on_policy)
    if not ckpts:
        raise RunDirError(f"{out}: no checkpoint{'' if on_policy else ' with a replay buffer'} to resume from")
    zip_path, buf_path = checkpoint_paths(out / "checkpoints", ckpts[-1])
    seed_everything(cfg.seed + ckpts[-1], cfg.torch_threads)
    env = make_vec_env(cfg.env.env_kwargs(), cfg.n_envs, seed=cfg.seed + ckpts[-1], kind=cfg.vec_env)
    model, _ = load_policy(zip_path, env=env)
    model.tensorboard_log = str(out / "tb")
    if not on_policy:
        model.load_replay_buffer(buf_path)  # type: ignore[attr-defined]
    tag_model(model, cfg.algo, cfg.env.env_kwargs(), cfg.backend)
    prov = dict(getattr(model, PROVENANCE_ATTR, None) or {})
    prov["resumed"] = [*prov.get("resumed", []), command_line(argv)]  # the same run, continued by these commands
    setattr(model, PROVENANCE_ATTR, prov)
    log = _RunLog(out, cfg, started)
    return _learn(model, cfg, out, log, progress, callbacks or [])


def _refuse_if_running(out: Path) -> None:
    """Two processes must never train into the same folder: refuse while run.json names a live process."""
    path = out / RUN_FILE
    if not path.is_file():
        return
    info = json.loads(path.read_text())
    pid = info.get("sessions", [{}])[-1].get("pid")
    if info.get("status") != "running" or not isinstance(pid, int) or pid == os.getpid():
        return
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return  # the process died without updating run.json (killed, crashed): resuming is right
    except PermissionError:
        pass
    raise RunDirError(f"{out} is being trained by process {pid}; stop it first (kill -TERM {pid} saves a checkpoint)")


def best_model_in(out: str | Path) -> Path:
    """The policy to evaluate in a run folder: the best evaluated model, else the final one, else the newest
    checkpoint."""
    out = Path(out)
    for p in (out / BEST_MODEL, out / FINAL_MODEL):
        if p.is_file():
            return p
    ckpts = sorted(
        (int(p.stem.removeprefix("step_")), p) for p in (out / "checkpoints").glob("step_*.zip") if p.is_file()
    )
    if not ckpts:
        raise RunDirError(f"{out}: no model in this run folder")
    return ckpts[-1][1]


__all__ = ["ALGO_CLASSES", "best_model_in", "resume", "train"]
