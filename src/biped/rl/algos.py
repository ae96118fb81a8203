"""Environments, exploration noise and Stable-Baselines3 models built from a :class:`TrainConfig`.

Two backends build the same three algorithms with the same hyperparameters: ``sb3`` (Stable-Baselines3, PyTorch)
and ``sbx`` (SBX, the SB3 team's JAX port: same ``learn``/``predict``/``save``/``load`` API, same replay buffer).
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from pydantic import BaseModel
from stable_baselines3 import DDPG, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from biped.configio import validate
from biped.envs import make_task_env
from biped.errors import BipedError, ConfigError
from biped.gait.params import GaitParams, load_gait
from biped.rl.config import ALGOS, BACKENDS, Algo, Backend, NoiseConfig, TrainConfig, VecEnvKind
from biped.rl.provenance import PROVENANCE_ATTR
from biped.robot.config import RobotConfig, load_robot

ALGO_CLASSES: dict[Algo, type[BaseAlgorithm]] = {"ddpg": DDPG, "td3": TD3, "sac": SAC, "ppo": PPO}
#: Name of the extra attribute saved in every zip: the env keywords the policy was trained with.
ENV_KWARGS_ATTR = "biped_env_kwargs"
ALGO_ATTR = "biped_algo"
BACKEND_ATTR = "biped_backend"
#: XLA flags for one CPU thread per JAX computation (measured faster for these small nets, benchmarks/bench_train.py).
XLA_ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


class ModelFileError(BipedError):
    """A file that should hold a trained policy does not."""


def seed_everything(seed: int, torch_threads: int = 1) -> None:
    """One seeding function for Python, NumPy and PyTorch (SB3's), and the thread count of PyTorch and of JAX
    (JAX's only takes effect if it is set before JAX starts, i.e. before the first SBX model is built)."""
    torch.set_num_threads(torch_threads)
    if torch_threads == 1 and "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = XLA_ONE_THREAD
    set_random_seed(seed)


class EpisodeTerms(gym.Wrapper[Any, Any, Any, Any]):
    """The info of an episode's last step also holds ``episode_terms``: the episode's sum of every reward term (the
    info's ``reward_*`` values), as the batched walking task gives it (:mod:`biped.envs.walk_batch`)."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self._sums: dict[str, float] = {}

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._sums = {}
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        sums = self._sums
        for key, value in info.items():
            if key.startswith("reward_"):
                sums[key] = sums.get(key, 0.0) + float(value)
        if terminated or truncated:
            info["episode_terms"] = dict(sums)
        return obs, reward, terminated, truncated, info


def make_env(env_kwargs: dict[str, Any], render_mode: str | None = None) -> gym.Env[Any, Any]:
    """The task's env (``biped/BipedWalk-v0``, or the walking task's when the keywords carry a ``task``) with the
    episode's reward-term sums in its last info (:class:`EpisodeTerms`), wrapped in SB3's :class:`Monitor` (episode
    return and length)."""
    return Monitor(EpisodeTerms(make_task_env(env_kwargs, render_mode)))


def _worker_env(env_kwargs: dict[str, Any]) -> gym.Env[Any, Any]:
    """The env of a subprocess, which leaves Ctrl-C to the main process (it checkpoints, then closes the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return make_env(env_kwargs)


def make_vec_env(
    env_kwargs: dict[str, Any], n_envs: int = 1, seed: int | None = None, kind: VecEnvKind = "dummy"
) -> VecEnv:
    """``n_envs`` copies of the env; env ``i`` is seeded ``seed + i`` at its first reset. ``kind``: ``dummy``, all
    stepped in this process one after the other (SB3's ``DummyVecEnv``); ``subproc``, each in its own subprocess
    over pipes (SB3's ``SubprocVecEnv``); ``shm``, split over the cores and stepped in parallel through shared
    memory (:class:`biped.rl.vec_env.SharedMemoryVecEnv`); ``batch``, the walking task's envs as one MuJoCo batch
    (:class:`biped.envs.walk_batch.BatchedCommandWalk`). ``benchmarks/bench_env.py`` measures them."""
    vec: VecEnv
    if kind == "batch":
        if "task" not in env_kwargs:
            raise ConfigError("vec_env: batch runs the walking task (a config with env.task; use vec_env: dummy)")
        from biped.envs.walk_batch import BatchedCommandWalk

        vec = BatchedCommandWalk(env_kwargs, n_envs)
        if seed is not None:
            vec.seed(seed)
        return vec
    factory = make_env if kind == "dummy" else _worker_env
    fns: list[Callable[[], gym.Env[Any, Any]]] = [partial(factory, env_kwargs) for _ in range(n_envs)]
    if kind == "shm":
        from biped.rl.vec_env import SharedMemoryVecEnv

        vec = SharedMemoryVecEnv(fns)
    else:
        vec = SubprocVecEnv(fns) if kind == "subproc" else DummyVecEnv(fns)
    if seed is not None:
        vec.seed(seed)
    return vec


def make_noise(noise: NoiseConfig, n_actions: int) -> ActionNoise | None:
    mean, sigma = np.zeros(n_actions), noise.sigma * np.ones(n_actions)
    if noise.kind == "ornstein_uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(mean, sigma, theta=noise.theta, dt=noise.dt)
    if noise.kind == "normal":
        return NormalActionNoise(mean, sigma)
    return None


def algo_classes(backend: Backend) -> dict[Algo, type[BaseAlgorithm]]:
    """DDPG, TD3, SAC and PPO of a backend (SBX is imported only when asked for: JAX takes seconds to import)."""
    if backend == "sb3":
        return ALGO_CLASSES
    import sbx

    return {"ddpg": sbx.DDPG, "td3": sbx.TD3, "sac": sbx.SAC, "ppo": sbx.PPO}


def _activation(backend: Backend, name: str) -> Any:
    if backend == "sb3":
        return {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[name]
    import flax.linen

    return {"relu": flax.linen.relu, "tanh": flax.linen.tanh}[name]


def vec_train_freq(train_freq: int, gradient_steps: int, n_envs: int) -> tuple[int, int]:
    """The config counts transitions: ``gradient_steps`` updates per ``train_freq`` transitions (summed over the
    envs). SB3 counts vector steps (``n_envs`` transitions each): this gives SB3's ``(train_freq, gradient_steps)``
    with the same update-to-data ratio, e.g. 1 update per transition with 4 envs is 4 updates per vector step."""
    vec_freq = max(1, train_freq // n_envs)
    updates, rest = divmod(gradient_steps * vec_freq * n_envs, train_freq)
    if rest:
        raise ConfigError(
            f"hyper.gradient_steps/hyper.train_freq ({gradient_steps}/{train_freq}) cannot be kept with n_envs="
            f"{n_envs}: choose train_freq a multiple or divisor of n_envs"
        )
    return vec_freq, updates


def _ppo_policy(backend: Backend) -> Any:
    """SB3's MLP policy, or for SBX its policy with the rollout step compiled (:mod:`biped.rl.sbx_policy`)."""
    if backend == "sb3":
        return "MlpPolicy"
    from biped.rl.sbx_policy import PPOPolicy

    return PPOPolicy


def _make_ppo(cfg: TrainConfig, env: VecEnv, tensorboard_log: str | None) -> BaseAlgorithm:
    """PPO with ``hyper``'s shared values and ``hyper.ppo``'s own; ``batch_size`` is the minibatch."""
    h, p = cfg.hyper, cfg.hyper.ppo
    arch = list(h.net_arch)
    kwargs: dict[str, Any] = {
        "learning_rate": h.learning_rate,
        "n_steps": p.n_steps,
        "batch_size": h.batch_size,
        "n_epochs": p.n_epochs,
        "gamma": h.gamma,
        "gae_lambda": p.gae_lambda,
        "clip_range": p.clip_range,
        "ent_coef": p.ent_coef,
        "vf_coef": p.vf_coef,
        "max_grad_norm": p.max_grad_norm,
        "target_kl": p.target_kl,
        "policy_kwargs": {
            "net_arch": {"pi": arch, "vf": arch},
            "activation_fn": _activation(cfg.backend, h.activation),
            "log_std_init": p.log_std_init,
            "ortho_init": True,  # SB3's default (the action mean starts near 0: the residual near the spline walk)
        },
        "tensorboard_log": tensorboard_log,
        "seed": cfg.seed,
        "device": "cpu",
        "verbose": 0,
    }
    kwargs.update(h.extra)
    try:
        model = algo_classes(cfg.backend)["ppo"](_ppo_policy(cfg.backend), env, **kwargs)
    except TypeError as err:
        raise BipedError(f"hyper.extra: {err}") from None
    tag_model(model, cfg.algo, cfg.env.env_kwargs(), cfg.backend)
    return model


def make_model(cfg: TrainConfig, env: VecEnv, tensorboard_log: str | None) -> BaseAlgorithm:
    """A fresh model for ``cfg.algo`` of ``cfg.backend`` with the config's hyperparameters (the same for both
    backends: SBX's DDPG would otherwise train its critic at 1e-3 whatever the actor's rate)."""
    if cfg.algo == "ppo":
        return _make_ppo(cfg, env, tensorboard_log)
    h = cfg.hyper
    arch = list(h.net_arch)
    net_arch: dict[str, list[int]] = {"pi": arch, "qf": arch}
    train_freq, gradient_steps = vec_train_freq(h.train_freq, h.gradient_steps, env.num_envs)
    kwargs: dict[str, Any] = {
        "learning_rate": h.learning_rate,
        "buffer_size": h.buffer_size,
        "learning_starts": h.learning_starts,
        "batch_size": h.batch_size,
        "tau": h.tau,
        "gamma": h.gamma,
        "train_freq": train_freq,
        "gradient_steps": gradient_steps,
        "policy_kwargs": {"net_arch": net_arch, "activation_fn": _activation(cfg.backend, h.activation)},
        "tensorboard_log": tensorboard_log,
        "seed": cfg.seed,
        "device": "cpu",
        "verbose": 0,
    }
    n_actions = int(np.prod(env.action_space.shape or (1,)))
    noise = make_noise(h.noise, n_actions)
    if noise is not None:
        kwargs["action_noise"] = noise
    if cfg.backend == "sbx":
        kwargs["qf_learning_rate"] = h.learning_rate
    kwargs.update(h.extra)
    try:
        model = algo_classes(cfg.backend)[cfg.algo]("MlpPolicy", env, **kwargs)
    except TypeError as err:
        raise BipedError(f"hyper.extra: {err}") from None
    tag_model(model, cfg.algo, cfg.env.env_kwargs(), cfg.backend)
    return model


def copy_weights(model: BaseAlgorithm, source: str | Path) -> None:
    """Put the network weights of the policy zip ``source`` into ``model`` (fine-tuning: the optimizer, step count
    and hyperparameters stay ``model``'s). The two must share algorithm, backend, observation and action spaces."""
    info = read_model_info(source)
    algo, backend = getattr(model, ALGO_ATTR, None), getattr(model, BACKEND_ATTR, None)
    if (info.algo, info.backend) != (algo, backend):
        raise ModelFileError(f"{source}: a {info.backend} {info.algo} model cannot start a {backend} {algo} run")
    ours = env_kwargs_from_json(getattr(model, ENV_KWARGS_ATTR, {}), "this run")
    pairs: list[tuple[str, Any, Any]] = [
        ("robot", ours.get("robot") or load_robot(), info.env_kwargs.get("robot") or load_robot())
    ]
    if "task" in info.env_kwargs:  # the walking task's reference gait (the paper's task has none)
        pairs.append(("gait", ours.get("gait") or load_gait(), info.env_kwargs.get("gait") or load_gait()))
    for key, mine, theirs in pairs:
        if mine != theirs:
            raise ModelFileError(
                f"{source}: it was trained on another {key} than this run's (init_from and --resume need the same "
                f"{key}; train this one from scratch)"
            )
    src = algo_classes(info.backend)[info.algo].load(source, device="cpu")
    for name in ("observation_space", "action_space"):
        a, b = getattr(src, name), getattr(model, name)
        if a.shape != b.shape:
            raise ModelFileError(f"{source}: its {name} has shape {a.shape}, this run's has {b.shape}")
    if backend == "sb3":
        model.policy.load_state_dict(src.policy.state_dict())
        return
    policy, src_policy = model.policy, src.policy
    for state in ("actor_state", "vf_state", "qf_state"):
        if hasattr(policy, state):
            ours, theirs = getattr(policy, state), getattr(src_policy, state)
            setattr(policy, state, ours.replace(params=theirs.params))
            if hasattr(ours, "target_params"):
                setattr(policy, state, getattr(policy, state).replace(target_params=theirs.target_params))


def tag_model(model: BaseAlgorithm, algo: str, env_kwargs: dict[str, Any], backend: Backend = "sb3") -> None:
    """Attach what :func:`load_policy` needs to rebuild the env: saved in the zip by :func:`save_model`."""
    setattr(model, ALGO_ATTR, algo)
    setattr(model, BACKEND_ATTR, backend)
    setattr(model, ENV_KWARGS_ATTR, env_kwargs_to_json(env_kwargs))


def save_model(model: BaseAlgorithm, path: str | Path) -> Path:
    """Save the model zip (without the replay buffer), with the algorithm, backend and env keywords inside."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.tmp.zip")
    model.save(tmp, include=[ALGO_ATTR, BACKEND_ATTR, ENV_KWARGS_ATTR, PROVENANCE_ATTR])
    tmp.replace(p)
    return p


def env_kwargs_to_json(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Env keywords as JSON (tuples as lists, the robot description as its dict)."""
    out: dict[str, Any] = {}
    for k, v in kwargs.items():
        out[k] = list(v) if isinstance(v, tuple) else v.model_dump(mode="json") if isinstance(v, BaseModel) else v
    return out


@dataclass(frozen=True)
class ModelInfo:
    """What a policy zip says about itself."""

    algo: Algo
    backend: Backend
    env_kwargs: dict[str, Any]
    provenance: dict[str, Any] | None = None  # biped.rl.provenance: command, version, commit, config


def read_model_info(path: str | Path) -> ModelInfo:
    """The algorithm, backend and env keywords stored in a policy zip; :class:`ModelFileError` if it is not one.
    SB3 zips keep the network weights in ``policy.pth``; SBX zips keep them (JAX arrays) pickled in ``data``."""
    p = Path(path)
    if not p.is_file():
        raise ModelFileError(f"{p}: no such model file")
    try:
        with zipfile.ZipFile(p) as zf:
            data = json.loads(zf.read("data"))
            names = set(zf.namelist())
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError):
        raise ModelFileError(f"{p}: not a Stable-Baselines3 model zip") from None
    policy_class = data.get("policy_class")
    module = str(policy_class.get("__module__", "")) if isinstance(policy_class, dict) else ""
    backend = data.get(BACKEND_ATTR)
    if backend not in BACKENDS:
        backend = "sbx" if module.startswith("sbx.") else "sb3"
    if (backend == "sb3" and "policy.pth" not in names) or (backend == "sbx" and "policy" not in data):
        raise ModelFileError(f"{p}: not a Stable-Baselines3 model zip")
    algo = data.get(ALGO_ATTR)
    if algo not in ALGOS:
        algo = next((a for a in ("sac", "td3", "ppo") if f".{a}." in module), None)
    if algo is None:
        raise ModelFileError(f"{p}: not a DDPG, TD3, SAC or PPO model")
    prov = data.get(PROVENANCE_ATTR)
    env_kwargs = env_kwargs_from_json(data.get(ENV_KWARGS_ATTR) or {}, str(p))
    return ModelInfo(algo, backend, env_kwargs, prov if isinstance(prov, dict) else None)


def training_config(info: ModelInfo, where: str) -> TrainConfig | None:
    """The training config a model's provenance records, as this version reads it (its walking task migrated as
    its env keywords are: :func:`_migrated_task`); None for a model that records none."""
    if info.provenance is None or not isinstance(info.provenance.get("config"), dict):
        return None
    data = dict(info.provenance["config"])
    env = dict(data.get("env") or {})
    if isinstance(env.get("task"), dict):
        env["task"] = _migrated_task(env["task"], info.env_kwargs.get("robot"), where)
    data["env"] = env
    return validate(TrainConfig, data, f"{where}: provenance config")


def env_kwargs_from_json(raw: dict[str, Any], where: str) -> dict[str, Any]:
    """Env keywords stored as JSON (a model zip's, an ONNX sidecar's) back as the envs take them: the friction range
    a tuple, the robot and the walking task validated (errors name ``where``). Inverse of
    :func:`env_kwargs_to_json`."""
    env_kwargs = dict(raw)
    if "friction_range" in env_kwargs:
        env_kwargs["friction_range"] = tuple(env_kwargs["friction_range"])
    if isinstance(env_kwargs.get("robot"), dict):
        env_kwargs["robot"] = validate(RobotConfig, _with_supply_voltage(env_kwargs["robot"]), f"{where}: robot")
    if isinstance(env_kwargs.get("task"), dict):
        from biped.envs.walk_config import WalkTaskConfig

        task = _migrated_task(env_kwargs["task"], env_kwargs.get("robot"), where)
        env_kwargs["task"] = validate(WalkTaskConfig, task, f"{where}: task")
    if isinstance(env_kwargs.get("gait"), dict):
        env_kwargs["gait"] = validate(GaitParams, env_kwargs["gait"], f"{where}: gait")
    return env_kwargs


def _migrated_task(task: dict[str, Any], robot: Any, where: str) -> dict[str, Any]:
    """A stored walking task as this version reads it. Models saved before the gait's heights became shares of the
    legs state the fast gait's hip height in metres and its period in seconds: they become the shares
    ``hip_height_ratio`` and ``stride_ratio`` (speed × period) of the leg length of ``robot`` (the model's robot, a
    :class:`RobotConfig`; anything else: ``configs/robot.yaml``'s), the same gait on that robot.
    Options that no longer exist are dropped where they were off (``action.mirror: none``, the push-recovery
    block's even ``backward_share`` and unaimed ``focus``); a model that used one is refused."""
    task = dict(task)
    fast = task.get("fast_gait")
    if isinstance(fast, dict) and ("hip_height" in fast or "period" in fast):
        leg_length = (robot if isinstance(robot, RobotConfig) else load_robot()).leg_length
        fast = dict(fast)
        if "hip_height" in fast:
            fast["hip_height_ratio"] = float(fast.pop("hip_height")) / leg_length
        if "period" in fast:  # the stride was speed × period, in metres
            fast["stride_ratio"] = float(fast.get("speed", 0.5)) * float(fast.pop("period")) / leg_length
        task["fast_gait"] = fast
    dropped = [("action", "mirror", "none"), ("recovery", "backward_share", 0.5)]
    for block, key, off in dropped:
        part = task.get(block)
        if isinstance(part, dict) and key in part:
            if part[key] != off:
                raise ModelFileError(f"{where}: its task.{block}.{key} = {part[key]} is no longer supported")
            task[block] = {k: v for k, v in part.items() if k != key}
    rec = task.get("recovery")
    if isinstance(rec, dict) and "focus" in rec:
        if float((rec["focus"] or {}).get("share", 0.0)) != 0.0:
            raise ModelFileError(f"{where}: its task.recovery.focus (aimed pushes) is no longer supported")
        task["recovery"] = {k: v for k, v in rec.items() if k != "focus"}
    return task


#: The supply voltage of the servo that robot descriptions saved before the servo became MuJoCo's ``dcmotor`` were
#: simulated at (they name none): the XM540-W150's datasheet voltage.
LEGACY_SUPPLY_VOLTAGE = 14.8


def _with_supply_voltage(robot: dict[str, Any]) -> dict[str, Any]:
    """A stored robot description with every actuator's ``voltage`` (older ones have none: see
    :data:`LEGACY_SUPPLY_VOLTAGE`)."""
    actuators = robot.get("actuators")
    if not isinstance(actuators, dict):
        return robot
    fixed = {k: {"voltage": LEGACY_SUPPLY_VOLTAGE, **v} if isinstance(v, dict) else v for k, v in actuators.items()}
    return {**robot, "actuators": fixed}


def read_model_meta(path: str | Path) -> tuple[Algo, dict[str, Any]]:
    """The algorithm and env keywords stored in a policy zip (see :func:`read_model_info`)."""
    info = read_model_info(path)
    return info.algo, info.env_kwargs


def load_policy(path: str | Path, env: VecEnv | None = None) -> tuple[BaseAlgorithm, dict[str, Any]]:
    """Load a trained model (any of the four algorithms, either backend) and the env keywords it was trained
    with."""
    info = read_model_info(path)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = algo_classes(info.backend)[info.algo].load(path, env=env, device="cpu")
    except (ValueError, KeyError, RuntimeError, pickle.UnpicklingError) as err:
        raise ModelFileError(f"{path}: cannot load the model ({err})") from None
    # SB3 only warns when a pickled entry cannot be read, and SBX then builds a fresh, untrained policy in its place
    # (the network weights of an SBX zip are pickled JAX objects, which another JAX release may not read)
    lost = [m for m in map(str, (w.message for w in caught)) if m.startswith("Could not deserialize object")]
    if lost:
        what = ", ".join(sorted({m.split()[4].rstrip(".") for m in lost}))
        raise ModelFileError(f"{path}: cannot read its {what} (saved with another release of the learner or JAX)")
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return model, info.env_kwargs
