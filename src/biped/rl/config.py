"""Training configuration: one typed object per run, loaded from YAML (``configs/ddpg_paper.yaml`` ...).

The full resolved config is written into the run folder as ``config.yaml``, so a run is reproducible (and
resumable) from its folder alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import Field, model_validator

from biped.configio import StrictModel, load_yaml, validate
from biped.envs.walk_config import WalkTaskConfig
from biped.errors import ConfigError
from biped.gait.params import GaitParams, load_gait
from biped.io import atomic_write_text
from biped.paths import CONFIG_DIR, MODELS_DIR
from biped.robot.config import RobotConfig, load_robot

Algo = Literal["ddpg", "td3", "sac", "ppo"]
ALGOS: tuple[Algo, ...] = ("ddpg", "td3", "sac", "ppo")
#: Algorithms without a replay buffer (their checkpoints are the model alone).
ON_POLICY: tuple[Algo, ...] = ("ppo",)
#: ``sb3``: Stable-Baselines3 (PyTorch); ``sbx``: SBX, the same algorithms in JAX (faster on CPU).
Backend = Literal["sb3", "sbx"]
#: How n_envs envs are stepped (``biped.rl.algos.make_vec_env``).
VecEnvKind = Literal["dummy", "subproc", "shm", "batch"]
BACKENDS: tuple[Backend, ...] = ("sb3", "sbx")
#: Most environments one run may step in parallel.
MAX_ENVS = 256
#: The config each algorithm trains with when no ``--config`` is given.
DEFAULT_CONFIGS: dict[Algo, Path] = {
    "ddpg": CONFIG_DIR / "ddpg_paper.yaml",
    "td3": CONFIG_DIR / "td3.yaml",
    "sac": CONFIG_DIR / "sac.yaml",
    "ppo": CONFIG_DIR / "walk.yaml",
}

#: Fields whose value is a free mapping (any sub-key may be set by ``--set``).
FREE_MAPPINGS = ("hyper.extra",)

PosFloat = Annotated[float, Field(gt=0.0)]
NonNegFloat = Annotated[float, Field(ge=0.0)]
PosInt = Annotated[int, Field(ge=1)]


class RewardConfig(StrictModel):
    """Weights of eq. (4), paper Table III (b1..b9), plus the optional alive bonus (not in the paper)."""

    forward: NonNegFloat = 100.0  # b1
    lateral: NonNegFloat = 10.0  # b2
    vertical: NonNegFloat = 50.0  # b3
    orientation: NonNegFloat = 20.0  # b4
    pitch: NonNegFloat = 1.0  # b5
    roll: NonNegFloat = 1.0  # b6
    yaw: NonNegFloat = 1.0  # b7
    vertical_accel: NonNegFloat = 5.0  # b8
    control: NonNegFloat = 0.005  # b9
    healthy: NonNegFloat = 0.0  # alive bonus per step; 0 = the paper's reward

    def env_kwargs(self) -> dict[str, float]:
        return {
            "forward_weight": self.forward,
            "lateral_weight": self.lateral,
            "vertical_weight": self.vertical,
            "orientation_weight": self.orientation,
            "pitch_weight": self.pitch,
            "roll_weight": self.roll,
            "yaw_weight": self.yaw,
            "vertical_accel_weight": self.vertical_accel,
            "control_weight": self.control,
            "healthy_reward": self.healthy,
        }


class EnvConfig(StrictModel):
    """The environment the policy trains in: the paper's ``biped/BipedWalk-v0`` (``action_mode``, ``reward``), or,
    when ``task`` is given, the walking task ``biped/BipedCommandWalk-v0`` (whose own ``task`` block holds its
    action, observation, reward and randomization)."""

    mount: Literal["planar", "free"] = "planar"
    action_mode: Literal["position", "torque"] = "position"
    friction_low: PosFloat = 0.5  # floor friction drawn per episode from U(low, high) (paper: 0.5 to 1.0)
    friction_high: PosFloat = 1.0
    episode_duration: PosFloat = 20.0  # s (paper Table III)
    reward: RewardConfig = RewardConfig()
    # The whole robot description (dimensions, masses, servos, physics step). None: the packaged configs/robot.yaml,
    # written in full into the run's config.yaml when training starts, so a run and its policies keep the physics
    # they were trained on.
    robot: RobotConfig | None = None
    # The walking task (biped.envs.walk_config); None: the paper's task.
    task: WalkTaskConfig | None = None
    # The walking task's reference gait at its nominal speed (biped.gait.params). None: the packaged
    # configs/gait.yaml, written in full into the run's config.yaml when training starts, as the robot is.
    gait: GaitParams | None = None
    # The ground, KIND:PARAMS (biped.terrain: slope:5, stairs:0.03:0.25, rough:0.01:0.2, patches:0.3:0.5); None: flat.
    terrain: str | None = None

    @model_validator(mode="after")
    def _ordered(self) -> EnvConfig:
        if self.terrain is not None:
            from biped.terrain import parse_terrain

            try:
                parse_terrain(self.terrain, "env.terrain")
            except ConfigError as err:
                raise ValueError(str(err).removeprefix("env.terrain: ")) from None
        if self.friction_low > self.friction_high:
            raise ValueError(f"friction_low ({self.friction_low}) must be <= friction_high ({self.friction_high})")
        if self.task is not None:
            for name, default in (("action_mode", "position"), ("reward", RewardConfig())):
                if getattr(self, name) != default:
                    raise ValueError(f"env.{name} belongs to the paper's task; the walking task's is in env.task")
            self._bound_fits_joints(self.task)
        elif self.gait is not None:
            raise ValueError("env.gait is the walking task's reference gait; the paper's task has none (set env.task)")
        return self

    def _bound_fits_joints(self, task: WalkTaskConfig) -> None:
        from biped.robot.config import load_robot

        robot = self.robot if self.robot is not None else load_robot()
        span = robot.joint_upper - robot.joint_lower
        for i, b in enumerate(task.action.bound):
            if b > span[i]:
                kind = ("hip", "knee", "ankle")[i]
                raise ValueError(
                    f"task.action.bound of the {kind} = {b} rad must be <= its joint range {span[i]:.3f} rad"
                )

    def env_kwargs(self) -> dict[str, Any]:
        if self.task is not None:
            return {
                "mount": self.mount,
                "task": self.task,
                "friction_range": (self.friction_low, self.friction_high),
                "episode_duration": self.episode_duration,
                **({} if self.robot is None else {"robot": self.robot}),
                **({} if self.gait is None else {"gait": self.gait}),
                **({} if self.terrain is None else {"terrain": self.terrain}),
            }
        return {
            "mount": self.mount,
            "action_mode": self.action_mode,
            "friction_range": (self.friction_low, self.friction_high),
            "episode_duration": self.episode_duration,
            **self.reward.env_kwargs(),
            **({} if self.robot is None else {"robot": self.robot}),
            **({} if self.terrain is None else {"terrain": self.terrain}),
        }


class NoiseConfig(StrictModel):
    """Exploration noise added to the actor's action (DDPG, TD3); SAC explores through its own entropy."""

    kind: Literal["ornstein_uhlenbeck", "normal", "none"] = "ornstein_uhlenbeck"
    sigma: NonNegFloat = 0.2  # volatility (OU) or standard deviation (normal), in normalized action units
    theta: PosFloat = 0.15  # OU mean-reversion rate, 1/s
    dt: PosFloat = 0.01  # OU time step


class PPOConfig(StrictModel):
    """PPO's own hyperparameters (``hyper.ppo``; the shared ones, learning rate, gamma, batch size as the
    minibatch, network, come from :class:`AlgoConfig`)."""

    n_steps: PosInt = 256  # rollout length per env between updates
    n_epochs: PosInt = 5
    gae_lambda: Annotated[float, Field(ge=0.0, le=1.0)] = 0.95
    clip_range: PosFloat = 0.2
    ent_coef: NonNegFloat = 0.0
    vf_coef: PosFloat = 0.5
    max_grad_norm: PosFloat = 1.0
    log_std_init: Annotated[float, Field(ge=-5.0, le=2.0)] = -1.0  # initial log std of the Gaussian policy
    # sbx: the learning rate adapts to each minibatch's KL divergence (x1.5 below half of it, /1.5 above twice it,
    # within 1e-5 to 1e-2: rsl_rl's rule), so hyper.learning_rate is only where it starts; sb3: an update's epochs
    # stop once the KL passes 1.5 times it
    target_kl: PosFloat | None = None


class AlgoConfig(StrictModel):
    """Hyperparameters passed to the Stable-Baselines3 algorithm (off-policy ones unused by PPO)."""

    learning_rate: PosFloat = 1e-3  # actor and critic
    gamma: Annotated[float, Field(gt=0.0, le=1.0)] = 0.99
    buffer_size: PosInt = 100_000
    batch_size: PosInt = 64
    tau: Annotated[float, Field(gt=0.0, le=1.0)] = 0.001
    learning_starts: Annotated[int, Field(ge=0)] = 1000
    train_freq: PosInt = 1  # transitions (env steps summed over all n_envs envs) between updates
    gradient_steps: PosInt = 1  # updates per train_freq transitions (so 1/1 = one update per transition, any n_envs)
    net_arch: list[PosInt] = Field(default_factory=lambda: [256, 128])  # hidden units, actor and critic alike
    activation: Literal["relu", "tanh"] = "relu"
    noise: NoiseConfig = NoiseConfig()
    ppo: PPOConfig = PPOConfig()
    extra: dict[str, float | int | str | bool] = Field(default_factory=dict)  # other SB3 keywords (policy_delay ...)


class WarmStartConfig(StrictModel):
    """An imitation warm start of a pure walking policy (:mod:`biped.rl.imitation`): before PPO, the batched envs
    replay the reference gait for ``steps`` env steps with Gaussian noise of ``noise`` (action units) on the replayed
    action, and the actor's mean is fitted to the replayed actions and the critic to the discounted returns."""

    steps: Annotated[int, Field(ge=1_000, le=10_000_000)] = 200_000  # env steps, summed over the envs
    noise: Annotated[float, Field(ge=0.0, le=0.5)] = 0.01
    epochs: Annotated[int, Field(ge=1, le=200)] = 10
    learning_rate: Annotated[float, Field(gt=0.0, le=0.1)] = 1e-3
    batch_size: Annotated[int, Field(ge=16, le=65_536)] = 512


class TrainConfig(StrictModel):
    """One training run."""

    algo: Algo = "ddpg"
    backend: Backend = "sb3"  # sb3 (PyTorch) or sbx (JAX): same algorithm, same hyperparameters
    n_envs: Annotated[int, Field(ge=1, le=MAX_ENVS)] = 1  # envs stepped per vector step (batched)
    # dummy: one after the other here; subproc: SB3's, pipes; shm: parallel on the cores; batch: the walking task's
    # envs as one MuJoCo batch, stepped in C on every core (biped.envs.walk_batch)
    vec_env: VecEnvKind = "dummy"
    timesteps: PosInt = 1_000_000  # total environment steps, summed over the envs (paper: 1M)
    seed: Annotated[int, Field(ge=0)] = 0  # env i is seeded seed + i
    env: EnvConfig = EnvConfig()
    hyper: AlgoConfig = AlgoConfig()
    checkpoint_freq: PosInt = 50_000  # steps between checkpoints (model + replay buffer); rounded up to n_envs
    keep_buffers: PosInt = 2  # replay buffers kept on disk (the newest); every model zip is kept
    eval_freq: PosInt = 25_000  # steps between evaluations on fixed seeds; rounded up to a multiple of n_envs
    eval_episodes: PosInt = 5
    eval_seed: Annotated[int, Field(ge=0)] = 1_000_000  # seed of the first evaluation episode, every time
    torch_threads: PosInt = 1  # PyTorch threads; 1 also makes JAX (sbx) compute on one thread
    # Start from this policy's weights instead of a fresh network (fine-tuning): a model zip's path, or the name of
    # a shipped one in biped/models (``walk.zip``). Same algorithm, backend, observation and action spaces.
    init_from: str | None = None
    warm_start: WarmStartConfig | None = None  # PPO on the batched pure walking task: imitate its reference first

    def pinned(self) -> TrainConfig:
        """This config with the physics a run trains on pinned: the robot of ``configs/robot.yaml`` where it names
        none, and for the walking task the reference gait of ``configs/gait.yaml`` (what a run's ``config.yaml``
        and every model zip it writes record)."""
        env = self.env
        if env.robot is None:
            env = env.model_copy(update={"robot": load_robot()})
        if env.task is not None and env.gait is None:
            env = env.model_copy(update={"gait": load_gait()})
        return self if env is self.env else self.model_copy(update={"env": env})

    @model_validator(mode="after")
    def _validation_batch_fits(self) -> TrainConfig:
        if self.vec_env == "batch" and self.eval_episodes > MAX_ENVS:
            raise ValueError(
                f"eval_episodes = {self.eval_episodes}: a batched run validates on one batch, 1 to {MAX_ENVS} episodes"
            )
        return self

    @model_validator(mode="after")
    def _warm_start_needs(self) -> TrainConfig:
        if self.warm_start is None:
            return self
        task = self.env.task
        pure = task is not None and task.action.mode == "pure"
        if self.algo != "ppo" or self.backend != "sbx" or self.vec_env != "batch" or not pure:
            raise ValueError(
                "warm_start needs algo: ppo, backend: sbx, vec_env: batch and env.task.action.mode: pure "
                f"(got {self.algo}, {self.backend}, {self.vec_env}, {task.action.mode if task else 'no task'})"
            )
        if self.init_from is not None:
            raise ValueError("warm_start and init_from both set the first weights: keep one")
        return self


def init_model_path(name: str) -> Path:
    """The model zip ``init_from`` names: a path as given, else a shipped model of ``biped/models``."""
    p = Path(name)
    if p.is_file():
        return p
    shipped = MODELS_DIR / p.name
    if p.parent == Path(".") and shipped.is_file():
        return shipped
    raise ConfigError(
        f"init_from: {name}: no such model file (a path, or a shipped model: "
        f"{', '.join(sorted(x.name for x in MODELS_DIR.glob('*.zip')))})"
    )


def load_train_config(path: str | Path) -> TrainConfig:
    """Load and validate a training config (one-line :class:`ConfigError` on any problem)."""
    return load_yaml(TrainConfig, path)


def config_for(algo: str | None, path: str | Path | None, sets: Sequence[str] = (), **overrides: Any) -> TrainConfig:
    """The config of a run: ``path`` (or ``algo``'s default file), with ``algo``, any non-None overrides and the
    ``--set KEY=VALUE`` items of ``sets`` (dotted keys of the config, YAML values) applied."""
    if algo is not None and algo not in ALGOS:
        raise ConfigError(f"--algo must be one of {', '.join(ALGOS)} (got {algo!r})")
    backend = overrides.get("backend")
    if backend is not None and backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {', '.join(BACKENDS)} (got {backend!r})")
    n_envs = overrides.get("n_envs")
    if n_envs is not None and not 1 <= n_envs <= MAX_ENVS:
        raise ConfigError(f"--envs must be in [1, {MAX_ENVS}] (got {n_envs})")
    if path is None:
        path = DEFAULT_CONFIGS[algo or "ddpg"]
    cfg = load_train_config(path)
    data = cfg.model_dump()
    if algo is not None:
        data["algo"] = algo
    data.update({k: v for k, v in overrides.items() if v is not None})
    for key, value in parse_sets(sets).items():
        set_key(data, key, value, "--set")
    return validate(TrainConfig, data, f"{path} with --set" if sets else str(path))


def save_config(cfg: TrainConfig, path: str | Path) -> Path:
    return atomic_write_text(path, yaml.safe_dump(cfg.model_dump(), sort_keys=False))


# ------------------------------------------------------------------ --set KEY=VALUE (biped train, biped sweep)
def parse_value(text: str, flag: str, key: str) -> Any:
    """The value of ``KEY=VALUE`` read as YAML (a number YAML 1.1 reads as text, ``1e-3``, as a number)."""
    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        raise ConfigError(f"{flag} {key}: {text!r} is not a YAML value") from None
    if isinstance(value, str):  # YAML 1.1 reads 1e-3 as text; a number is meant
        try:
            return float(value)
        except ValueError:
            return value
    return value


def split_assignment(item: str, flag: str) -> tuple[str, str]:
    """``KEY=VALUE`` as (key, value text); one line naming ``flag`` when it is not of that form."""
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"{flag}: {item!r} must be KEY=VALUE (e.g. hyper.learning_rate=0.001)")
    return key, value


def parse_sets(items: Sequence[str]) -> dict[str, Any]:
    """``--set KEY=VALUE`` items, each value read as YAML (``0.001``, ``null``, ``[64, 64]``, ``true``)."""
    out: dict[str, Any] = {}
    for item in items:
        key, value = split_assignment(item, "--set")
        if key in out:
            raise ConfigError(f"--set: {key} is given twice")
        out[key] = parse_value(value, "--set", key)
    return out


def set_key(data: dict[str, Any], key: str, value: Any, flag: str, reserved: dict[str, str] | None = None) -> None:
    """Set the dotted ``key`` in a config dump, refusing keys the config does not have and the ``reserved`` ones
    (key: why)."""
    if reserved and key in reserved:
        raise ConfigError(f"{flag} {key}: {reserved[key]}")
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts):
        here = ".".join(parts[: i + 1])
        free = any(here.startswith(f + ".") for f in FREE_MAPPINGS)
        if not isinstance(node, dict) or (part not in node and not free):
            where = ".".join(parts[:i]) or "the config"
            known = ", ".join(sorted(node)) if isinstance(node, dict) else f"{where} is not a mapping"
            raise ConfigError(f"{flag} {key}: unknown config key (keys of {where}: {known})")
        if i == len(parts) - 1:
            node[part] = value
        else:
            if node[part] is None:
                raise ConfigError(f"{flag} {key}: {here} is not set in this config, so it has no keys to set")
            node = node[part]
