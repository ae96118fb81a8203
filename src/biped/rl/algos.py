"""Environments, exploration noise and Stable-Baselines3 models built from a :class:`TrainConfig`."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from biped.envs import ENV_ID
from biped.errors import BipedError
from biped.rl.config import ALGOS, Algo, NoiseConfig, TrainConfig

ALGO_CLASSES: dict[Algo, type[OffPolicyAlgorithm]] = {"ddpg": DDPG, "td3": TD3, "sac": SAC}
#: Name of the extra attribute saved in every zip: the env keywords the policy was trained with.
ENV_KWARGS_ATTR = "biped_env_kwargs"
ALGO_ATTR = "biped_algo"


class ModelFileError(BipedError):
    """A file that should hold a trained policy does not."""


def seed_everything(seed: int, torch_threads: int = 1) -> None:
    """One seeding function for Python, NumPy and PyTorch (SB3's), and the PyTorch thread count."""
    torch.set_num_threads(torch_threads)
    set_random_seed(seed)


def make_env(env_kwargs: dict[str, Any], render_mode: str | None = None) -> gym.Env[Any, Any]:
    """One ``biped/BipedWalk-v0`` wrapped in SB3's :class:`Monitor` (episode return and length)."""
    return Monitor(gym.make(ENV_ID, render_mode=render_mode, **env_kwargs))


def make_vec_env(env_kwargs: dict[str, Any]) -> VecEnv:
    return DummyVecEnv([lambda: make_env(env_kwargs)])


def make_noise(noise: NoiseConfig, n_actions: int) -> ActionNoise | None:
    mean, sigma = np.zeros(n_actions), noise.sigma * np.ones(n_actions)
    if noise.kind == "ornstein_uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(mean, sigma, theta=noise.theta, dt=noise.dt)
    if noise.kind == "normal":
        return NormalActionNoise(mean, sigma)
    return None


def make_model(cfg: TrainConfig, env: VecEnv, tensorboard_log: str | None) -> OffPolicyAlgorithm:
    """A fresh SB3 model for ``cfg.algo`` with the config's hyperparameters."""
    h = cfg.hyper
    activation = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[h.activation]
    arch = list(h.net_arch)
    net_arch: dict[str, list[int]] = {"pi": arch, "qf": arch}
    kwargs: dict[str, Any] = {
        "learning_rate": h.learning_rate,
        "buffer_size": h.buffer_size,
        "learning_starts": h.learning_starts,
        "batch_size": h.batch_size,
        "tau": h.tau,
        "gamma": h.gamma,
        "train_freq": h.train_freq,
        "gradient_steps": h.gradient_steps,
        "policy_kwargs": {"net_arch": net_arch, "activation_fn": activation},
        "tensorboard_log": tensorboard_log,
        "seed": cfg.seed,
        "device": "cpu",
        "verbose": 0,
    }
    n_actions = int(np.prod(env.action_space.shape or (1,)))
    noise = make_noise(h.noise, n_actions)
    if noise is not None:
        kwargs["action_noise"] = noise
    kwargs.update(h.extra)
    try:
        model = ALGO_CLASSES[cfg.algo]("MlpPolicy", env, **kwargs)
    except TypeError as err:
        raise BipedError(f"hyper.extra: {err}") from None
    tag_model(model, cfg.algo, cfg.env.env_kwargs())
    return model


def tag_model(model: BaseAlgorithm, algo: str, env_kwargs: dict[str, Any]) -> None:
    """Attach what :func:`load_policy` needs to rebuild the env: saved in the zip by :func:`save_model`."""
    setattr(model, ALGO_ATTR, algo)
    setattr(model, ENV_KWARGS_ATTR, _jsonable(env_kwargs))


def save_model(model: BaseAlgorithm, path: str | Path) -> Path:
    """Save the SB3 zip (without the replay buffer), with the algorithm name and env keywords inside."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.tmp.zip")
    model.save(tmp, include=[ALGO_ATTR, ENV_KWARGS_ATTR])
    tmp.replace(p)
    return p


def _jsonable(kwargs: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs.items()}


def read_model_meta(path: str | Path) -> tuple[Algo, dict[str, Any]]:
    """The algorithm and env keywords stored in a policy zip; :class:`ModelFileError` if it is not one."""
    p = Path(path)
    if not p.is_file():
        raise ModelFileError(f"{p}: no such model file")
    try:
        with zipfile.ZipFile(p) as zf:
            data = json.loads(zf.read("data"))
            zf.getinfo("policy.pth")
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError):
        raise ModelFileError(f"{p}: not a Stable-Baselines3 model zip") from None
    algo = data.get(ALGO_ATTR)
    if algo not in ALGOS:
        module = str(data.get("policy_class", {}).get("__module__", ""))
        algo = "sac" if ".sac." in module else "td3" if ".td3." in module else None
    if algo is None:
        raise ModelFileError(f"{p}: not a DDPG, TD3 or SAC model")
    env_kwargs = data.get(ENV_KWARGS_ATTR) or {}
    if "friction_range" in env_kwargs:
        env_kwargs["friction_range"] = tuple(env_kwargs["friction_range"])
    return algo, dict(env_kwargs)


def load_policy(path: str | Path, env: VecEnv | None = None) -> tuple[OffPolicyAlgorithm, dict[str, Any]]:
    """Load a trained model (any of the three algorithms) and the env keywords it was trained with."""
    algo, env_kwargs = read_model_meta(path)
    try:
        model = ALGO_CLASSES[algo].load(path, env=env, device="cpu")
    except (ValueError, KeyError, RuntimeError) as err:
        raise ModelFileError(f"{path}: cannot load the model ({err})") from None
    return model, env_kwargs
