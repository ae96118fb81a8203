"""``biped sweep-report``: a sweep's learning curves over seeds and its final scores with interval estimates.

Statistics as Agarwal et al. (2021) recommend, computed with their ``rliable`` package:

- learning curves: the fixed-seed evaluation return of every trial (``eval/evaluations.npz``), interpolated onto
  a common axis (steps, and training wall time) up to where every trial of a group has data; the mean over seeds
  with a 95 % percentile-bootstrap interval over the seeds at each point;
- final score: each trial's last evaluation (mean return over its episodes, and its fall share); over the seeds of
  a grid point the interquartile mean (IQM) with a 95 % stratified-bootstrap interval, plus median and mean.

With a handful of seeds the intervals are wide; that is the honest answer, not a defect.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.errors import BipedError
from biped.io import atomic_write_text, write_json
from biped.plots import save_figure
from biped.sweep.runner import SWEEP_FILE

#: Points of the interpolated learning curves.
CURVE_POINTS = 40


@dataclass(frozen=True)
class TrialRecord:
    """One trial's evaluations and state."""

    name: str
    group: str  # its grid point as text ("" without a grid)
    seed: int
    state: str
    timesteps: int
    target_timesteps: int
    wall_s: float
    eval_steps: NDArray[np.float64]
    eval_wall_s: NDArray[np.float64]
    eval_return: NDArray[np.float64]  # mean over the evaluation's episodes
    eval_fall: NDArray[np.float64]  # fall share of the evaluation's episodes

    @property
    def has_evals(self) -> bool:
        return self.eval_steps.size > 0


def _group_label(point: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items()) or "all seeds"


def load_trials(sweep_dir: Path) -> list[TrialRecord]:
    path = sweep_dir / SWEEP_FILE
    if not path.is_file():
        raise BipedError(f"{sweep_dir}: not a sweep folder (no {SWEEP_FILE})")
    data = json.loads(path.read_text())
    out = []
    for name, t in data["trials"].items():
        run = sweep_dir / name
        info = json.loads((run / "run.json").read_text()) if (run / "run.json").is_file() else {}
        steps = wall = ret = fell = np.zeros(0)
        npz = run / "eval" / "evaluations.npz"
        if npz.is_file():
            with np.load(npz) as z:
                steps = z["timesteps"].astype(float)
                ret = z["results"].mean(axis=1)
                wall = z["wall_s"].astype(float) if "wall_s" in z else np.full(steps.shape, np.nan)
                fell = z["fell"].mean(axis=1) if "fell" in z and z["fell"].size else np.full(steps.shape, np.nan)
        out.append(
            TrialRecord(
                name=name,
                group=_group_label(t.get("point", {})),
                seed=int(t["seed"]),
                state=str(info.get("status", t.get("state", "new"))),
                timesteps=int(info.get("timesteps", 0)),
                target_timesteps=int(t.get("target_timesteps", 0)),
                wall_s=float(info.get("wall_s_total", 0.0)),
                eval_steps=steps,
                eval_wall_s=wall,
                eval_return=ret,
                eval_fall=fell,
            )
        )
    if not out:
        raise BipedError(f"{sweep_dir}: the sweep has no trials")
    return out


@dataclass(frozen=True)
class Curve:
    """A group's mean curve over seeds with its 95 % bootstrap interval."""

    x: NDArray[np.float64]
    mean: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    n_runs: int


def _interval_estimates(scores: NDArray[np.float64], func: Any, reps: int, seed: int) -> tuple[Any, Any]:
    """rliable's stratified bootstrap of ``func`` over runs (``scores``: runs × tasks [× points])."""
    from rliable import library as rly

    np.random.seed(seed)  # noqa: NPY002 -- rliable draws from NumPy's global generator: fixed, so a report is reproducible
    point, interval = rly.get_interval_estimates({"g": scores}, func, reps=reps, confidence_interval_size=0.95)
    return point["g"], interval["g"]


def mean_curve(xs: list[NDArray[np.float64]], ys: list[NDArray[np.float64]], reps: int, seed: int = 0) -> Curve:
    """Mean of several runs' curves on a common axis, from the largest first x to the smallest last x."""
    lo = max(float(x[0]) for x in xs)
    hi = min(float(x[-1]) for x in xs)
    grid = np.linspace(lo, hi, CURVE_POINTS) if hi > lo else np.array([hi])
    scores = np.stack([np.interp(grid, x, y) for x, y in zip(xs, ys, strict=True)])[:, None, :]  # runs, 1, points
    if len(xs) == 1:
        return Curve(grid, scores[0, 0], scores[0, 0], scores[0, 0], 1)

    def per_point_mean(s: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(s.mean(axis=(0, 1)))

    mean, ci = _interval_estimates(scores, per_point_mean, reps, seed)
    return Curve(grid, mean, ci[0], ci[1], len(xs))


@dataclass(frozen=True)
class FinalScore:
    """A group's final evaluation over seeds."""

    group: str
    n_runs: int
    iqm: float
    iqm_low: float
    iqm_high: float
    median: float
    mean: float
    fall_mean: float
    fall_low: float
    fall_high: float


def final_score(group: str, returns: NDArray[np.float64], falls: NDArray[np.float64], reps: int) -> FinalScore:
    from rliable import metrics

    r = returns[:, None]
    f = falls[:, None]
    if len(returns) == 1:
        v, fv = float(returns[0]), float(falls[0])
        return FinalScore(group, 1, v, v, v, v, v, fv, fv, fv)
    iqm, ci = _interval_estimates(r, lambda s: np.array([metrics.aggregate_iqm(s)]), reps, 0)
    if np.isfinite(falls).all():
        fall, fci = _interval_estimates(f, lambda s: np.array([metrics.aggregate_mean(s)]), reps, 1)
    else:  # a trial whose evaluations carry no falls
        fall, fci = np.array([np.nan]), np.full((2, 1), np.nan)
    return FinalScore(
        group=group,
        n_runs=len(returns),
        iqm=float(iqm[0]),
        iqm_low=float(ci[0, 0]),
        iqm_high=float(ci[1, 0]),
        median=float(np.median(returns)),
        mean=float(np.mean(returns)),
        fall_mean=float(fall[0]),
        fall_low=float(fci[0, 0]),
        fall_high=float(fci[1, 0]),
    )


@dataclass(frozen=True)
class GroupReport:
    group: str
    runs: list[TrialRecord]
    by_steps: Curve
    by_wall: Curve | None  # None when an evaluation carries no wall time
    falls_by_steps: Curve | None  # None when an evaluation carries no falls
    final: FinalScore


def _known_curve(xs: list[NDArray[np.float64]], ys: list[NDArray[np.float64]], reps: int) -> Curve | None:
    """:func:`mean_curve` over the evaluations whose x and y were recorded (wall times and falls are NaN in
    evaluations from before they were recorded); None when a run has none."""
    known = [np.isfinite(x) & np.isfinite(y) for x, y in zip(xs, ys, strict=True)]
    if not all(m.any() for m in known):
        return None
    return mean_curve(
        [x[m] for x, m in zip(xs, known, strict=True)], [y[m] for y, m in zip(ys, known, strict=True)], reps
    )


def analyse(trials: list[TrialRecord], reps: int) -> list[GroupReport]:
    groups: dict[str, list[TrialRecord]] = {}
    for t in trials:
        if t.has_evals:
            groups.setdefault(t.group, []).append(t)
    if not groups:
        raise BipedError("no trial of the sweep has an evaluation yet (each trial evaluates every eval_freq steps)")
    out = []
    for g, runs in groups.items():
        known = [np.isfinite(t.eval_fall) for t in runs]
        out.append(
            GroupReport(
                group=g,
                runs=runs,
                by_steps=mean_curve([t.eval_steps for t in runs], [t.eval_return for t in runs], reps),
                by_wall=_known_curve([t.eval_wall_s for t in runs], [t.eval_return for t in runs], reps),
                falls_by_steps=_known_curve([t.eval_steps for t in runs], [t.eval_fall for t in runs], reps),
                final=final_score(
                    g,
                    np.array([t.eval_return[-1] for t in runs]),
                    np.array([t.eval_fall[m][-1] if m.any() else np.nan for t, m in zip(runs, known, strict=True)]),
                    reps,
                ),
            )
        )
    return out


def _plot(groups: list[GroupReport], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    for i, g in enumerate(groups):
        color = f"C{i}"
        label = f"{g.group} (n={g.final.n_runs})"
        for a, curve, scale in (
            (ax[0, 0], g.by_steps, 1e-3),
            (ax[1, 0], g.falls_by_steps, 1e-3),
            (ax[0, 1], g.by_wall, 1 / 60),
        ):
            if curve is not None:
                a.plot(curve.x * scale, curve.mean, color=color, label=label)
                a.fill_between(curve.x * scale, curve.low, curve.high, color=color, alpha=0.2)
        f = g.final
        ax[1, 1].errorbar(
            [f.iqm], [i], xerr=[[f.iqm - f.iqm_low], [f.iqm_high - f.iqm]], fmt="o", color=color, capsize=4
        )
        finals = [t.eval_return[-1] for t in g.runs]
        ax[1, 1].plot(finals, [i + 0.12] * len(finals), "x", color=color, alpha=0.6, ms=5)
    ax[0, 0].set(xlabel="env steps (thousands)", ylabel="evaluation return", title="return vs steps (mean, 95 % CI)")
    ax[0, 1].set(xlabel="training wall time, min", ylabel="evaluation return", title="return vs wall time")
    ax[1, 0].set(xlabel="env steps (thousands)", ylabel="evaluation fall share", ylim=(-0.02, 1.02))
    ax[1, 1].set(
        xlabel="final evaluation return",
        title="final: IQM, 95 % stratified-bootstrap CI (x: trials)",
        yticks=range(len(groups)),
        yticklabels=[g.group for g in groups],
    )
    ax[1, 1].set_ylim(-0.5, len(groups) - 0.5)
    ax[0, 0].legend(fontsize=8)
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def _markdown(groups: list[GroupReport], trials: list[TrialRecord], title: str, reps: int) -> str:
    lines = [
        f"# Sweep report: {title}",
        "",
        f"Final score: each trial's last fixed-seed evaluation; over the seeds of a grid point the interquartile mean "
        f"(IQM) with its 95 % stratified-bootstrap interval ({reps} resamples, rliable), the median, the mean, and the "
        "mean fall share with its 95 % bootstrap interval.",
        "",
        "| grid point | runs | IQM return [95 % CI] | median | mean | fall share [95 % CI] |",
        "|---|---:|---|---:|---:|---|",
    ]
    for g in groups:
        f = g.final
        fall = f"{f.fall_mean:.2f} [{f.fall_low:.2f}, {f.fall_high:.2f}]" if np.isfinite(f.fall_mean) else "-"
        lines.append(
            f"| {f.group} | {f.n_runs} | {f.iqm:.1f} [{f.iqm_low:.1f}, {f.iqm_high:.1f}] | {f.median:.1f} | "
            f"{f.mean:.1f} | {fall} |"
        )
    lines += [
        "",
        "| trial | seed | state | steps (of target) | wall, min | evaluations | last eval return | best eval return "
        "| last eval fall share |",
        "|---|---:|---|---|---:|---:|---:|---:|---:|",
    ]
    for t in trials:
        last = f"{t.eval_return[-1]:.1f}" if t.has_evals else "-"
        best = f"{t.eval_return.max():.1f}" if t.has_evals else "-"
        fall = f"{t.eval_fall[-1]:.2f}" if t.has_evals and np.isfinite(t.eval_fall[-1]) else "-"
        lines.append(
            f"| {t.name} | {t.seed} | {t.state} | {t.timesteps:,} ({t.target_timesteps:,}) | {t.wall_s / 60:.1f} | "
            f"{t.eval_steps.size} | {last} | {best} | {fall} |"
        )
    return "\n".join(lines) + "\n"


def sweep_report(
    sweep_dir: str | Path, out: str | Path | None = None, reps: int = 2000, title: str | None = None
) -> list[Path]:
    """Write ``report.md``, ``report.json``, ``trials.csv`` and ``sweep.png`` (default into ``DIR/report``)."""
    sweep_dir = Path(sweep_dir)
    trials = load_trials(sweep_dir)
    groups = analyse(trials, reps)
    out_dir = Path(out) if out is not None else sweep_dir / "report"
    if title is None:
        title = Path(json.loads((sweep_dir / SWEEP_FILE).read_text())["config"]).name
    csv_lines = [
        "trial,group,seed,state,timesteps,target_timesteps,wall_s,evaluations,last_eval_return,"
        "best_eval_return,last_eval_fall"
    ]
    for t in trials:
        last = f"{t.eval_return[-1]:.6g}" if t.has_evals else ""
        best = f"{t.eval_return.max():.6g}" if t.has_evals else ""
        fall = f"{t.eval_fall[-1]:.6g}" if t.has_evals else ""
        csv_lines.append(
            f'{t.name},"{t.group}",{t.seed},{t.state},{t.timesteps},{t.target_timesteps},{t.wall_s:.1f},'
            f"{t.eval_steps.size},{last},{best},{fall}"
        )
    summary = {
        "sweep": str(sweep_dir),
        "reps": reps,
        "groups": [
            {
                **g.final.__dict__,
                "trials": [t.name for t in g.runs],
                "curve_steps": {
                    "x": g.by_steps.x.tolist(),
                    "mean": g.by_steps.mean.tolist(),
                    "low": g.by_steps.low.tolist(),
                    "high": g.by_steps.high.tolist(),
                },
            }
            for g in groups
        ],
    }
    return [
        atomic_write_text(out_dir / "report.md", _markdown(groups, trials, title, reps)),
        write_json(out_dir / "report.json", summary),
        atomic_write_text(out_dir / "trials.csv", "\n".join(csv_lines) + "\n"),
        _plot(groups, out_dir / "sweep.png", title),
    ]
