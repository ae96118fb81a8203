"""Figures of the spline walk: the input spline over one cycle (paper Fig. 4), joint tracking (Fig. 5), and the
CoM/ZMP plan against the support feet (the stability argument of ``docs/gait.md``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from biped.gait.generator import Gait
from biped.plots import save_figure
from biped.robot.config import RobotConfig
from biped.robot.names import JOINT_KINDS, JOINT_NAMES, SIDES
from biped.sim.trajectory import Trajectory

_SIDE_STYLE = {"left": "tab:blue", "right": "tab:red"}


def _save(fig: Figure, path: str | Path) -> Path:
    return save_figure(fig, path, dpi=120, bbox_inches="tight")


def plot_spline_cycle(gait: Gait, path: str | Path) -> Path:
    """Fig. 4: reference angle of every joint over one gait cycle, with the IK keyframes the splines pass through."""
    keys, spline = gait.cycle_keys, gait.reference.cycle
    tau = np.linspace(0.0, gait.plan.T, 600)
    q = spline(tau)
    fig, axes = plt.subplots(len(JOINT_KINDS), 1, figsize=(7, 7), sharex=True)
    for row, kind in enumerate(JOINT_KINDS):
        ax = axes[row]
        for i, side in enumerate(SIDES):
            j = 3 * i + row
            ax.plot(tau, q[:, j], color=_SIDE_STYLE[side], lw=1.5, label=f"{side} spline")
            ax.plot(keys.t, keys.q[:, j], "o", ms=3, color=_SIDE_STYLE[side], label=f"{side} keyframes")
        for t_event in (gait.plan.T_ss, gait.plan.T / 2, gait.plan.T / 2 + gait.plan.T_ss):
            ax.axvline(t_event, color="gray", lw=0.6, ls=":")
        ax.set_ylabel(f"{kind} [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=2, fontsize=8, loc="best")
    axes[-1].set_xlabel("gait phase [s] (0: left lift-off; dotted: touchdown / lift-off events)")
    p = gait.params
    fig.suptitle(
        f"Cubic-spline input trajectory, one {p.period} s cycle (stride {p.stride_length} m, {len(keys.t)} keyframes)"
    )
    return _save(fig, path)


def plot_tracking(traj: Trajectory, rmse: dict[str, float], path: str | Path) -> Path:
    """Fig. 5: desired against actual angle of hip, knee and ankle of both legs, with the RMSE in the legend."""
    fig, axes = plt.subplots(len(JOINT_KINDS), len(SIDES), figsize=(12, 7), sharex=True, squeeze=False)
    for c, side in enumerate(SIDES):
        for r, kind in enumerate(JOINT_KINDS):
            j = JOINT_NAMES.index(f"{side}_{kind}")
            ax = axes[r, c]
            ax.plot(traj.t, traj.q_ref[:, j], "k--", lw=1.0, label="desired")
            ax.plot(
                traj.t,
                traj.q[:, j],
                color=_SIDE_STYLE[side],
                lw=1.0,
                label=f"actual (RMSE {rmse[JOINT_NAMES[j]]:.4f} rad)",
            )
            ax.set_ylabel(f"{side} {kind} [rad]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
    for c in range(len(SIDES)):
        axes[-1, c].set_xlabel("time [s]")
    fig.suptitle("Hip, knee and ankle tracking (PID, paper Table II gains)")
    return _save(fig, path)


def plot_com_zmp(gait: Gait, traj: Trajectory | None, robot: RobotConfig, path: str | Path) -> Path:
    """Planned CoM and whole-body ZMP against the heel-to-toe extent of the feet on the ground (and the measured
    CoM when a trajectory is given)."""
    plan = gait.plan
    t = np.arange(0.0, plan.t_end, 0.005)
    st = plan.world_state(t)
    d = robot.dimensions
    fig, ax = plt.subplots(figsize=(12, 4))
    for i, side in enumerate(SIDES):
        down = st.foot_z[:, i] <= 1e-9
        heel = np.where(down, st.foot_x[:, i] - d.heel_length, np.nan)
        toe = np.where(down, st.foot_x[:, i] + d.foot_length - d.heel_length, np.nan)
        ax.fill_between(t, heel, toe, color=_SIDE_STYLE[side], alpha=0.2, lw=0, label=f"{side} sole on the ground")
    ax.plot(t, st.zmp, "k", lw=1.0, label="planned ZMP (whole body)")
    ax.plot(t, st.com_x, color="tab:green", lw=1.2, label="planned CoM")
    if traj is not None:
        ax.plot(traj.t, traj.com[:, 0], color="tab:olive", lw=1.0, ls="--", label="measured CoM")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("x [m]")
    ax.set_title(f"CoM and ZMP plan (LIPM + whole-body correction; largest ZMP error {1000 * gait.zmp_error:.1f} mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)
