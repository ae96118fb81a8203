"""The controllers side by side: the cubic-spline + PID walk and trained policies (the paper's DDPG, the walking
task's hybrid controller), measured with the same gait metrics and the same eq. (4) reward on the same floor and the
same robot.

All are scored by one rule each: the eq. (4) return uses Table III's weights on each run's recorded trajectory at
the paper's 0.02 s control step (:func:`paper_eq4_return`; whatever reward a policy was trained on), and the stride
length pools every pair of consecutive touchdowns of the same foot over the whole run (:data:`STRIDE_RULE`; the
spline walk's start and stop half steps count too, unlike in ``biped walk``'s metrics.json). Walking-task policies
walk at the spline walk's speed unless told otherwise."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.envs import rewards
from biped.envs.biped_walk import BipedWalkEnv
from biped.envs.randomization import FrictionRange
from biped.plots import save_figure
from biped.robot.config import RobotConfig
from biped.sim.trajectory import Trajectory

#: How both controllers' stride length is measured (gait_metrics without a window).
STRIDE_RULE = "every pair of consecutive touchdowns of the same foot over the whole run, both feet pooled"

#: (label, path into the metrics dict, unit) of every row of the comparison table.
ROWS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("fell", ("fell",), "0/1 (fall rate)"),
    ("time before the fall or the end", ("duration_s",), "s"),
    ("distance", ("distance_m",), "m"),
    ("mean speed", ("mean_speed_mps",), "m/s"),
    ("stride length (mean)", ("stride_length_m", "mean"), "m"),
    ("stride length (std)", ("stride_length_m", "std"), "m"),
    ("touchdowns, left", ("touchdowns", "left"), "-"),
    ("touchdowns, right", ("touchdowns", "right"), "-"),
    ("cadence", ("cadence_steps_per_min",), "steps/min"),
    ("foot clearance", ("foot_clearance_m",), "m"),
    ("hip range, left", ("joint_range_rad", "left_hip"), "rad"),
    ("knee range, left", ("joint_range_rad", "left_knee"), "rad"),
    ("ankle range, left", ("joint_range_rad", "left_ankle"), "rad"),
    ("CoM height (mean)", ("com_height_m", "mean"), "m"),
    ("CoM height (std)", ("com_height_m", "std"), "m"),
    ("waist pitch (std)", ("waist_pitch_rad_std",), "rad"),
    ("energy", ("energy_j",), "J"),
    ("cost of transport", ("cost_of_transport",), "-"),
    ("eq. (4) return", ("eq4_return",), "-"),
    ("eq. (4) reward per step", ("eq4_reward_per_step",), "-"),
)


def _rpy(quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Roll, pitch, yaw (ZYX) of ``(w, x, y, z)`` rows, as :meth:`Simulator.waist_rpy`."""
    w, x, y, z = quat.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def env_eq4_return(traj: Trajectory, env: BipedWalkEnv) -> tuple[float, int]:
    """The eq. (4) return a recorded run would have earned in ``env`` (a policy's env: its reward weights, control
    step and standing pose), sampled every control step; the action term uses the normalized action that commands
    the run's joint reference. Returns (return, steps)."""
    return _eq4_return(traj, env.robot, env.weights, env.frame_skip, env.q_stand)


def _eq4_return(
    traj: Trajectory, robot: RobotConfig, weights: rewards.RewardWeights, frame_skip: int, q0: NDArray[np.float64]
) -> tuple[float, int]:
    idx = np.arange(0, len(traj), frame_skip)
    if idx.size < 2:
        return 0.0, 0
    dt = float(traj.t[idx[1]] - traj.t[idx[0]])
    lo, hi = robot.joint_lower, robot.joint_upper
    rpy = _rpy(traj.waist_quat[idx])
    total = 0.0
    for k in range(1, idx.size):
        i = idx[k]
        dq = traj.q_ref[i] - q0
        a = np.where(dq >= 0, dq / (hi - q0), dq / (q0 - lo))
        terms = rewards.reward_terms(
            weights, traj.com_vel[i], float(traj.com_vel[idx[k - 1], 2]), rpy[k], a, dt, healthy=True
        )
        total += rewards.total(terms)
    return total, idx.size - 1


def _get(metrics: dict[str, Any], path: tuple[str, ...]) -> float | None:
    v: Any = metrics
    for p in path:
        if not isinstance(v, dict) or p not in v:
            return None
        v = v[p]
    if isinstance(v, bool):
        return float(v)
    return float(v) if isinstance(v, int | float) else None


def paper_eq4_return(traj: Trajectory, robot: RobotConfig) -> tuple[float, int]:
    """The eq. (4) return of a recorded run with Table III's weights, every 0.02 s (the paper's control step),
    the action term from the run's joint reference about the paper env's standing pose. Returns (return, steps)."""
    from biped.envs.biped_walk import standing_pose
    from biped.envs.robot_env import CONTROL_DT

    frame_skip = max(1, round(CONTROL_DT / robot.simulation.timestep))
    return _eq4_return(traj, robot, rewards.PAPER_WEIGHTS, frame_skip, standing_pose(0.4))


def _scored(traj: Trajectory, robot: RobotConfig, fall_time: float | None) -> dict[str, Any]:
    """A run's row values by the module's rules: gait metrics without a window, eq. (4) with Table III."""
    from biped.eval.metrics import gait_metrics

    m = dict(gait_metrics(traj, robot, fall_time=fall_time))
    ret, n = paper_eq4_return(traj, robot)
    m.update({"fell": fall_time is not None, "eq4_return": ret, "eq4_reward_per_step": ret / max(n, 1)})
    return m


def _policy_label(path: Path, used: set[str]) -> str:
    label, i = path.stem, 2
    while label in used or label == "spline_pid":
        label, i = f"{path.stem}_{i}", i + 1
    return label


def compare(
    model_paths: Sequence[str | Path],
    robot: RobotConfig | None = None,
    friction: float = 0.75,
    duration: float = 20.0,
    episodes: int = 3,
    speed: float | None = None,
    trajectories: dict[str, Trajectory] | None = None,
) -> dict[str, Any]:
    """Run the spline walk and ``episodes`` episodes of each policy on a floor of friction ``friction`` with
    ``robot`` (None: the robot of the first policy's env), each lasting up to ``duration`` s, all scored by the
    rules of the module docstring. Walking-task policies walk at ``speed`` (None: ``configs/gait.yaml``'s speed,
    the spline walk's) on the nominal robot. Returns ``{"columns": [...], "table": [...], <column>: metrics}``;
    ``trajectories``, if given, receives each column's first run (:func:`plot_joint_traces`)."""
    from biped.control.pid import load_gains
    from biped.eval.walk import run_walk
    from biped.gait.params import load_gait
    from biped.rl.evaluate import evaluate

    if not model_paths:
        raise ValueError("compare needs at least one policy")
    gait = load_gait()
    columns: list[str] = ["spline_pid"]
    results: dict[str, dict[str, Any]] = {}
    policies: dict[str, dict[str, Any]] = {}
    used: set[str] = set()
    run_robot = robot
    for path in map(Path, model_paths):
        summary, eps, env = evaluate(
            path,
            episodes=episodes,
            friction=FrictionRange(friction, friction),
            film_first=False,
            env_overrides={"episode_duration": duration},
            robot=robot,
            speed=(gait.speed if speed is None else speed) if env_kwargs_task(path) is not None else None,
        )
        run_robot = env.robot if run_robot is None else run_robot
        label = _policy_label(path, used)
        used.add(label)
        columns.append(label)
        per_ep = [_scored(e.traj, env.robot, float(e.traj.t[-1]) if (e.fell or e.nonfinite) else None) for e in eps]
        results[label] = _mean_metrics(per_ep)
        if trajectories is not None:
            trajectories[label] = eps[0].traj
        policies[label] = {"model": str(path), "env": summary["env"], "fall_rate": summary["fall_rate"]}
    assert run_robot is not None
    walk = run_walk(run_robot, gait, load_gains(), duration=duration, friction=friction, record_video=False)
    results["spline_pid"] = _scored(walk.trajectory, run_robot, walk.fall_time)
    if trajectories is not None:
        trajectories["spline_pid"] = walk.trajectory
    table = [
        {"metric": label, "unit": unit, **{c: _get(results[c], path) for c in columns}} for label, path, unit in ROWS
    ]
    return {
        "friction": friction,
        "duration_s": duration,
        "speed_mps": gait.speed if speed is None else speed,
        "robot": run_robot.name,
        "scoring": (
            f"eq. (4) with Table III's weights {rewards.PAPER_WEIGHTS.as_dict()} on every run's recorded trajectory, "
            f"every 0.02 s; stride length: {STRIDE_RULE}"
        ),
        "stride_rule": STRIDE_RULE,
        "columns": columns,
        "policy_episodes": episodes,
        "policies": policies,
        "table": table,
        **results,
    }


def env_kwargs_task(path: str | Path) -> Any:
    """The walking-task block stored in a policy zip (None for a paper-task policy)."""
    from biped.rl.algos import read_model_info

    return read_model_info(path).env_kwargs.get("task")


def _mean_metrics(per_episode: list[dict[str, Any]]) -> dict[str, Any]:
    from biped.rl.evaluate import _mean_of

    return {k: _mean_of([m.get(k) for m in per_episode]) for k in per_episode[0]}


def _header(column: str) -> str:
    return "spline + PID" if column == "spline_pid" else column


def markdown_table(result: dict[str, Any]) -> str:
    cols = result["columns"]
    lines = [
        "| metric | unit | " + " | ".join(_header(c) for c in cols) + " |",
        "|---|---|" + "---|" * len(cols),
    ]
    for row in result["table"]:
        cells = ["—" if row[k] is None else f"{row[k]:.4g}" for k in cols]
        lines.append(f"| {row['metric']} | {row['unit']} | " + " | ".join(cells) + " |")
    lines += ["", f"All scored alike: {result['scoring']}."]
    return "\n".join(lines) + "\n"


def plot_comparison(result: dict[str, Any], path: str | Path) -> Path:
    """One small bar chart per metric (two bars: spline + PID, policy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keep = (
        "distance",
        "mean speed",
        "stride length (mean)",
        "CoM height (std)",
        "waist pitch (std)",
        "energy",
        "cost of transport",
        "time before the fall or the end",
        "eq. (4) return",
        "eq. (4) reward per step",
    )
    rows = [r for r in result["table"] if r["metric"] in keep]
    cols = 3
    fig, axes = plt.subplots(int(np.ceil(len(rows) / cols)), cols, figsize=(10, 9.5), layout="constrained")
    cols = result["columns"]
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for ax, row in zip(axes.flat, rows, strict=False):
        vals = [np.nan if row[k] is None else row[k] for k in cols]
        ax.bar([_header(c) for c in cols], np.nan_to_num(vals), color=colors[: len(cols)])
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(f"{row['metric']} [{row['unit']}]", fontsize=9)
        for x, v in enumerate(vals):
            ax.text(
                x, 0 if np.isnan(v) else v, "n/a" if np.isnan(v) else f"{v:.3g}", ha="center", va="bottom", fontsize=8
            )
        ax.grid(axis="y", alpha=0.3)
    for ax in list(axes.flat)[len(rows) :]:
        ax.axis("off")
    fig.suptitle(f"Spline + PID walk vs trained policies (friction {result['friction']}, {result['duration_s']:.0f} s)")
    return save_figure(fig, path, dpi=110)


def plot_joint_traces(trajectories: dict[str, Trajectory], path: str | Path, start_s: float = 6.0) -> Path:
    """The left leg's hip, knee and ankle angles and the left sole's height over two gait cycles (2.6 s from
    ``start_s``, mid-walk), one line per controller: how their gaits differ in shape."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True, layout="constrained")
    for label, traj in trajectories.items():
        keep = (traj.t >= start_s) & (traj.t <= start_s + 2.6)
        t = traj.t[keep] - start_s
        for j, ax in enumerate(axes[:3]):
            ax.plot(t, traj.q[keep, j], label=_header(label))
        axes[3].plot(t, traj.sole_pos[keep, 0, 2] * 100, label=_header(label))
    for ax, name in zip(
        axes, ("left hip [rad]", "left knee [rad]", "left ankle [rad]", "left sole height [cm]"), strict=True
    ):
        ax.set_ylabel(name, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[3].set_xlabel(f"time from {start_s:.0f} s [s]")
    fig.suptitle("Joint angles and foot height over two gait cycles")
    return save_figure(fig, path, dpi=110)
