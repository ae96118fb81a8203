"""The learning curve of a run (paper Fig. 6, "average reward during training") from its ``episodes.csv`` and
``eval/evaluations.npz``, as a small CSV and a PNG."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from biped.errors import BipedError
from biped.io import atomic_write_text
from biped.plots import save_figure

CURVE_COLUMNS = (
    "timesteps",
    "episodes",
    "mean_episode_return",
    "mean_reward_per_step",
    "mean_episode_length",
    "fall_rate",
    "mean_distance_m",
)


@dataclass(frozen=True)
class LearningCurve:
    """Training episodes binned by the step count at which they ended (bin end in ``timesteps``), plus the
    fixed-seed evaluations."""

    timesteps: NDArray[np.float64]
    episodes: NDArray[np.float64]
    mean_episode_return: NDArray[np.float64]
    mean_reward_per_step: NDArray[np.float64]
    mean_episode_length: NDArray[np.float64]
    fall_rate: NDArray[np.float64]
    mean_distance_m: NDArray[np.float64]
    eval_timesteps: NDArray[np.float64]
    eval_mean_return: NDArray[np.float64]


def _read_episodes(path: Path) -> dict[str, NDArray[np.float64]]:
    if not path.is_file():
        raise BipedError(f"{path}: no episodes.csv (is this a training run folder?)")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise BipedError(f"{path}: no finished training episode yet")
    cols = ("timesteps", "episode_return", "episode_length", "fell", "distance")
    return {c: np.array([float(r[c]) for r in rows]) for c in cols}


def learning_curve(run_dir: str | Path, bin_steps: int = 10_000) -> LearningCurve:
    """Bin the run's training episodes into windows of ``bin_steps`` environment steps."""
    run = Path(run_dir)
    ep = _read_episodes(run / "episodes.csv")
    bins = np.ceil(ep["timesteps"] / bin_steps).astype(int)
    keys = np.unique(bins)
    out: dict[str, list[float]] = {c: [] for c in CURVE_COLUMNS}
    for b in keys:
        m = bins == b
        out["timesteps"].append(float(b * bin_steps))
        out["episodes"].append(float(m.sum()))
        out["mean_episode_return"].append(float(ep["episode_return"][m].mean()))
        out["mean_reward_per_step"].append(float(ep["episode_return"][m].sum() / ep["episode_length"][m].sum()))
        out["mean_episode_length"].append(float(ep["episode_length"][m].mean()))
        out["fall_rate"].append(float(ep["fell"][m].mean()))
        out["mean_distance_m"].append(float(ep["distance"][m].mean()))
    ev_t, ev_r = np.zeros(0), np.zeros(0)
    npz = run / "eval" / "evaluations.npz"
    if npz.is_file():
        with np.load(npz) as z:
            ev_t, ev_r = z["timesteps"].astype(float), z["results"].mean(axis=1)
    arrays = {k: np.array(v) for k, v in out.items()}
    return LearningCurve(**arrays, eval_timesteps=ev_t, eval_mean_return=ev_r)


def write_curve_csv(curve: LearningCurve, path: str | Path) -> Path:
    """The binned curve as CSV (then the evaluations as rows with an ``eval`` marker), enough to redraw the plot."""
    lines = [",".join(("kind", *CURVE_COLUMNS))]
    for i in range(curve.timesteps.size):
        lines.append(",".join(["train", *(f"{getattr(curve, c)[i]:.6g}" for c in CURVE_COLUMNS)]))
    for t, r in zip(curve.eval_timesteps, curve.eval_mean_return, strict=True):
        lines.append(",".join(["eval", f"{t:.6g}", "", f"{r:.6g}", "", "", "", ""]))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_curve_csv(path: str | Path) -> LearningCurve:
    """Inverse of :func:`write_curve_csv` (so docs figures can be redrawn from ``docs/data``)."""
    with Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    train = [r for r in rows if r["kind"] == "train"]
    ev = [r for r in rows if r["kind"] == "eval"]
    arrays = {c: np.array([float(r[c]) for r in train]) for c in CURVE_COLUMNS}
    return LearningCurve(
        **arrays,
        eval_timesteps=np.array([float(r["timesteps"]) for r in ev]),
        eval_mean_return=np.array([float(r["mean_episode_return"]) for r in ev]),
    )


def plot_learning_curve(curve: LearningCurve, path: str | Path, title: str = "DDPG on biped/BipedWalk-v0") -> Path:
    """Fig. 6: mean episode return (training, binned; fixed-seed evaluation) and mean reward per step, with the
    episode length and fall rate below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True)
    t = curve.timesteps / 1e3
    ax = axes[0]
    ax.plot(t, curve.mean_episode_return, label="training episodes (mean per bin)")
    if curve.eval_timesteps.size:
        ax.plot(curve.eval_timesteps / 1e3, curve.eval_mean_return, "o-", ms=3, label="evaluation, fixed seeds")
    ax.set_ylabel("episode return")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    axes[1].plot(t, curve.mean_reward_per_step, color="tab:green")
    axes[1].axhline(0.0, color="0.6", lw=0.8)
    axes[1].set_ylabel("mean reward per step")
    ax3 = axes[2]
    ax3.plot(t, curve.mean_episode_length, color="tab:purple", label="episode length (steps)")
    ax3.set_ylabel("episode length, steps")
    ax3.set_ylim(0, max(1000.0, float(curve.mean_episode_length.max(initial=0.0)) * 1.05))
    ax4 = ax3.twinx()
    ax4.plot(t, curve.fall_rate, color="tab:red", lw=1.0, label="fall rate")
    ax4.set_ylim(-0.02, 1.02)
    ax4.set_ylabel("fall rate", color="tab:red")
    ax3.set_xlabel("training steps (thousands)")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


@dataclass(frozen=True)
class WallTimeCurve:
    """A run's fixed-seed evaluations against the wall time of its training."""

    run: str
    wall_s: NDArray[np.float64]
    timesteps: NDArray[np.float64]
    mean_return: NDArray[np.float64]
    fall_rate: NDArray[np.float64]


def wall_time_curve(run_dir: str | Path) -> WallTimeCurve:
    """The evaluations of a run made since evaluations record their wall time (``eval/evaluations.npz``)."""
    run = Path(run_dir)
    npz = run / "eval" / "evaluations.npz"
    if not npz.is_file():
        raise BipedError(f"{npz}: no evaluations (is this a training run folder?)")
    with np.load(npz) as z:
        if "wall_s" not in z:
            raise BipedError(f"{npz}: its evaluations carry no wall time (a run from before they were recorded)")
        fell = z["fell"].astype(float)
        return WallTimeCurve(
            run=run.name,
            wall_s=z["wall_s"].astype(float),
            timesteps=z["timesteps"].astype(float),
            mean_return=z["results"].mean(axis=1),
            fall_rate=fell.mean(axis=1) if fell.size else np.zeros(0),
        )


def write_wall_time_csv(curves: list[WallTimeCurve], path: str | Path) -> Path:
    lines = ["run,wall_s,timesteps,mean_eval_return,eval_fall_rate"]
    for c in curves:
        for w, t, r, f in zip(c.wall_s, c.timesteps, c.mean_return, c.fall_rate, strict=True):
            lines.append(f"{c.run},{w:.1f},{t:.0f},{r:.6g},{f:.6g}")
    return atomic_write_text(path, "\n".join(lines) + "\n")


def plot_wall_time(curves: list[WallTimeCurve], path: str | Path, title: str) -> Path:
    """Evaluation return (top) and fall rate (bottom) of several runs against wall time, minutes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    for c in curves:
        axes[0].plot(c.wall_s / 60, c.mean_return, "o-", ms=3, label=c.run)
        axes[1].plot(c.wall_s / 60, c.fall_rate, "o-", ms=3, label=c.run)
    axes[0].set_ylabel("evaluation return (mean)")
    axes[0].set_title(title)
    axes[0].legend(fontsize=8)
    axes[1].set_ylabel("evaluation fall rate")
    axes[1].set_ylim(-0.02, 1.02)
    axes[1].set_xlabel("training wall time, min")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
