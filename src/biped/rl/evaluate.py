"""Evaluate a trained policy: deterministic episodes on fixed seeds, recorded at the physics rate as
:class:`~biped.sim.trajectory.Trajectory` objects and measured with the same gait metrics as the spline walk."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.envs import make_task_env
from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.randomization import FrictionRange
from biped.envs.robot_env import RobotEnv
from biped.errors import ConfigError
from biped.eval.metrics import gait_metrics
from biped.rl.algos import load_policy
from biped.robot.config import RobotConfig
from biped.robot.names import N_JOINTS
from biped.sim.engines import Physics
from biped.sim.render import DEFAULT_FPS, Overlay, QposRecorder
from biped.sim.trajectory import Trajectory, TrajectoryRecorder

#: Seed of the first evaluation episode; episode i uses EVAL_SEED + i.
EVAL_SEED = 2_000_000


@dataclass
class Episode:
    """One evaluated episode."""

    seed: int
    ret: float
    length: int  # control steps
    fell: bool
    nonfinite: bool
    friction: float
    traj: Trajectory
    qpos_frames: NDArray[np.float64]  # video frames (only for the episodes asked to film)
    metrics: dict[str, Any]


#: An action entry beyond this (of ±1) counts as saturated: the policy is commanding a joint limit or full PWM.
SATURATED_ACTION = 0.95


def run_episode(
    env: RobotEnv, policy: Any, seed: int, film: bool = False, fps: int = DEFAULT_FPS, wrenches: bool = True
) -> Episode:
    """One deterministic episode of ``policy`` (anything with SB3's ``predict``) from ``env.reset(seed=seed)``
    (``wrenches``: record the feet's contact wrenches, which a ROS bag of the episode needs)."""
    recorder = TrajectoryRecorder(foot_wrenches=wrenches)
    video = QposRecorder(fps)
    zero_qd = np.zeros(N_JOINTS)

    def hook(sim: Physics, q_ref: NDArray[np.float64]) -> None:
        if sim.is_finite():
            recorder.record(sim, q_ref, zero_qd)
            if film:
                video.maybe_record(sim.time, sim.render_qpos())

    obs, info = env.reset(seed=seed)
    hook(env.sim, env.q_ref)  # the initial state is the first sample
    env.substep_hook = hook
    ret, length, done, saturated = 0.0, 0, False, 0
    push_starts = [p.t0 for p in env.pusher.pushes] if isinstance(env, BipedCommandWalkEnv) else []
    push_phases: list[float] = []  # the gait clock's phase at the start of the control step each push begins in
    try:
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            saturated += int((np.abs(action) > SATURATED_ACTION).sum())
            t, phase = env.sim.time, info.get("phase")
            obs, reward, terminated, truncated, info = env.step(action)
            push_phases += [float(phase) for t0 in push_starts if t <= t0 < env.sim.time and phase is not None]
            ret += float(reward)
            length += 1
            done = terminated or truncated
    finally:
        env.substep_hook = None
    fell, nonfinite = bool(info["fell"]), bool(info["nonfinite"])
    traj = recorder.finish()
    fall_time = float(traj.t[-1]) if (fell or nonfinite) else None
    if isinstance(env, BipedCommandWalkEnv):  # strides of the periodic walk, as biped walk measures them
        t0, t1 = env.walking_window
        metrics = gait_metrics(traj, env.robot, fall_time=fall_time, window=(t0 - 0.1, t1 + 0.1))
        metrics["command_mps"] = env.command
        metrics["walking_speed_mps"] = env.walking_speed()
        metrics["pushes"] = [list(p) for p in info["randomization"]["pushes"]]
        metrics["push_phases"] = push_phases
    else:
        metrics = gait_metrics(traj, env.robot, fall_time=fall_time)
    metrics["saturated_action_share"] = saturated / max(1, length * N_JOINTS)
    return Episode(
        seed=seed,
        ret=ret,
        length=length,
        fell=fell,
        nonfinite=nonfinite,
        friction=float(info["friction"]),
        traj=traj,
        qpos_frames=video.array(len(env.sim.render_qpos())),
        metrics=metrics,
    )


def _mean_of(values: list[Any]) -> Any:
    """Mean over episodes of a metric: numbers averaged, dicts per key, anything else (None, mixed) → None."""
    if all(isinstance(v, bool) for v in values):
        return float(np.mean(values))
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return float(np.mean(values))
    if all(isinstance(v, dict) for v in values):
        return {k: _mean_of([v.get(k) for v in values]) for k in values[0]}
    numbers = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    return float(np.mean(numbers)) if numbers else None


def pushes_survived(episodes: list[Episode]) -> dict[str, list[int]] | None:
    """Walks survived by the direction of their pushes: ``{"forward": [survived, walks], "backward": [...]}`` over
    the episodes whose pushes all go that way (+x forward), None when no episode was pushed."""
    counts = {"forward": [0, 0], "backward": [0, 0]}
    pushed = False
    for e in episodes:
        signs = {impulse > 0 for _, impulse in e.metrics.get("pushes", [])}
        pushed |= bool(signs)
        if len(signs) == 1:
            c = counts["forward" if signs.pop() else "backward"]
            c[0] += not (e.fell or e.nonfinite)
            c[1] += 1
    return counts if pushed else None


def summarize(episodes: list[Episode], control_dt: float) -> dict[str, Any]:
    """metrics.json: RL figures (return, reward per step, fall rate, pushes survived by direction) and the mean gait
    metrics over episodes."""
    rets = np.array([e.ret for e in episodes])
    lengths = np.array([e.length for e in episodes])
    by_direction = pushes_survived(episodes)
    return {
        "episodes": len(episodes),
        "mean_episode_return": float(rets.mean()),
        "std_episode_return": float(rets.std()),
        "mean_reward_per_step": float(rets.sum() / max(lengths.sum(), 1)),
        "mean_episode_length_s": float(lengths.mean() * control_dt),
        "fall_rate": float(np.mean([e.fell or e.nonfinite for e in episodes])),
        "nonfinite_episodes": int(sum(e.nonfinite for e in episodes)),
        **({"pushes_survived": by_direction} if by_direction is not None else {}),
        "gait": _mean_of([e.metrics for e in episodes]),
        "per_episode": [
            {
                "seed": e.seed,
                "return": e.ret,
                "length_steps": e.length,
                "fell": e.fell,
                "nonfinite": e.nonfinite,
                "friction": e.friction,
                "distance_m": e.metrics["distance_m"],
                "mean_speed_mps": e.metrics["mean_speed_mps"],
                **{
                    k: e.metrics[k]
                    for k in ("command_mps", "walking_speed_mps", "pushes", "push_phases")
                    if k in e.metrics
                },
            }
            for e in episodes
        ],
    }


def evaluate(
    model_path: str | Path,
    episodes: int = 5,
    friction: FrictionRange | None = None,
    seed: int = EVAL_SEED,
    film_first: bool = True,
    env_overrides: dict[str, Any] | None = None,
    robot: RobotConfig | None = None,
    speed: float | None = None,
    push: float | None = None,
    randomize: bool = False,
    spline_only: bool = False,
    engine: str = "mujoco",
) -> tuple[dict[str, Any], list[Episode], RobotEnv]:
    """Evaluate the policy in ``model_path`` on ``episodes`` seeded episodes in the env it was trained in (with
    ``friction`` replacing its friction range when given, ``robot`` replacing its robot when given, and any
    ``env_overrides`` keywords). Returns the summary, the episodes and the env.

    A walking-task policy is evaluated on :func:`~biped.envs.walk_config.evaluation_task`: the nominal robot
    (``randomize``: its training randomization), at the command ``speed`` when given, with one push of ``push`` N·s
    when given. ``spline_only`` runs a zero residual instead of the policy (:class:`ZeroResidual`): the spline + PID
    walk alone, under the same conditions. ``engine``: the physics to run it on (:mod:`biped.sim.engines`; the
    policies are trained on MuJoCo)."""
    model, env_kwargs = load_actor(model_path)
    env_kwargs.update(env_overrides or {})
    if "task" in env_kwargs:
        from biped.envs.walk_config import evaluation_task

        env_kwargs["task"] = evaluation_task(env_kwargs["task"], speed, push, randomize)
    elif speed is not None or push is not None or spline_only:
        raise ConfigError(
            f"{model_path}: --speed, --push and --spline-only need a walking-task policy (the paper's has no command)"
        )
    if friction is not None:
        env_kwargs["friction_range"] = friction
    if robot is not None:
        env_kwargs["robot"] = robot
    if engine != "mujoco":
        if randomize:
            raise ConfigError(f"--randomize: the {engine} engine has no mass, motor, payload or incline randomization")
        env_kwargs["engine"] = engine
    env = make_task_env(env_kwargs).unwrapped
    assert isinstance(env, RobotEnv)
    expected = getattr(model, "obs_size", None)  # an ONNX actor: its input size against this env's observation
    given = int(np.prod(env.observation_space.shape or (0,)))
    if expected is not None and expected != given:
        raise ConfigError(f"{model_path}: the policy takes {expected} observation entries, its env gives {given}")
    actor: Any = model
    if spline_only:
        if not (isinstance(env, BipedCommandWalkEnv) and env.task.action.mode == "residual"):
            raise ConfigError(f"{model_path}: --spline-only needs a residual policy (this one is pure)")
        actor = ZeroResidual(env.n_actions)
    # the first episode is the one filmed and written to a bag: only it records the feet's wrenches
    eps = [run_episode(env, actor, seed + i, film=film_first and i == 0, wrenches=i == 0) for i in range(episodes)]
    summary = {"model": str(model_path), "env": _describe(env_kwargs), **summarize(eps, env.control_dt)}
    if spline_only:
        summary["controller"] = "spline + PID alone (zero residual)"
    return summary, eps, env


def load_actor(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """A policy with SB3's ``predict`` and its env keywords: a model zip (SB3/SBX), or an exported ``.onnx`` with
    its sidecar, run by onnxruntime (:class:`biped.deploy.onnx_export.OnnxPolicy`)."""
    if Path(path).suffix == ".onnx":
        from biped.deploy.onnx_export import OnnxPolicy

        policy = OnnxPolicy(path)
        return policy, policy.env_kwargs
    return load_policy(path)


class ZeroResidual:
    """A "policy" that always outputs 0: in the walking task's residual mode, the spline + PID walk alone. Its
    ``predict`` is SB3's: one action for one observation, one per row for a batch of them."""

    def __init__(self, n_actions: int = N_JOINTS) -> None:
        self.n = n_actions

    def predict(
        self, obs: Any, deterministic: bool = True, state: Any = None, episode_start: Any = None
    ) -> tuple[NDArray[np.float32], None]:
        return np.zeros((*np.shape(obs)[:-1], self.n), np.float32), None


def _describe(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(env_kwargs)
    for key in ("task", "gait"):
        if hasattr(out.get(key), "model_dump"):
            out[key] = out[key].model_dump(mode="json")
    if isinstance(out.get("robot"), RobotConfig):
        out["robot"] = out["robot"].name
    elif isinstance(out.get("robot"), dict):
        out["robot"] = out["robot"].get("name")
    fr = out.get("friction_range")
    if isinstance(fr, FrictionRange):
        out["friction_range"] = [fr.low, fr.high]
    elif isinstance(fr, tuple):
        out["friction_range"] = list(fr)
    return out


def video_overlay(env: RobotEnv, episode: Episode, title: str = "") -> Overlay:
    """What the video of ``episode`` shows beside the robot: the walking task's command and pushes (the paper's
    task has neither), the measured speed, and ``title``."""
    if not isinstance(env, BipedCommandWalkEnv):
        return Overlay(title=title)
    from biped.envs.perturbations import Push

    command = float(episode.metrics["command_mps"])
    duration = env.task.randomization.push.duration
    pushes = tuple(Push(float(t0), duration, float(impulse)) for t0, impulse in episode.metrics["pushes"])
    return Overlay(command, pushes, title, speed_window_s=env.gait_for(command).period)


def write_filmstrip(
    model: Any,
    qpos_frames: NDArray[np.float64],
    path: str | Path,
    n: int = 8,
    start_s: float = 2.0,
    step_s: float = 0.1,
) -> Path:
    """``n`` frames of the video, ``step_s`` apart from ``start_s`` (or from the start if the episode is shorter),
    in rows of four in one PNG: a still picture of the gait."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import image as mpimg

    from biped.io import atomic_write_bytes
    from biped.sim.render import render_frames

    fps = DEFAULT_FPS
    stride = max(1, round(step_s * fps))
    first = round(start_s * fps)
    if first + stride * (n - 1) >= len(qpos_frames):
        first = 0
    idx = [i for i in range(first, first + stride * n, stride) if i < len(qpos_frames)]
    h, w = 360, 480
    images = render_frames(model, qpos_frames[idx], size=(h, w))
    # the tracking camera keeps the robot in the middle band: crop the sky and the near floor
    crops = [im[int(0.2 * h) : int(0.85 * h), int(0.2 * w) : int(0.8 * w)] for im in images]
    crops += [np.zeros_like(crops[0])] * (-len(crops) % 4)
    rows = [np.concatenate(crops[i : i + 4], axis=1) for i in range(0, len(crops), 4)]
    strip = np.concatenate(rows, axis=0)
    buf = io.BytesIO()
    mpimg.imsave(buf, strip, format="png")
    return atomic_write_bytes(path, buf.getvalue())
