"""Figure of the foot workspace (``biped model check``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from biped.kinematics.ik import planar_fk
from biped.kinematics.workspace import Workspace, joint_space_boundary
from biped.plots import save_figure
from biped.robot.config import RobotConfig


def plot_workspace(robot: RobotConfig, ws: Workspace, path: str | Path) -> Path:
    """Reachable sole region (flat foot) in the hip frame, with the straight leg and the joint-limit outline."""
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.contourf(ws.x, ws.z, ws.reachable.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    ax.contour(ws.x, ws.z, ws.reachable.astype(float), levels=[0.5], colors=["#08519c"], linewidths=1)
    outline = joint_space_boundary(robot, ws.phi)
    ax.plot(outline[:, 0], outline[:, 1], "--", color="gray", lw=0.8, label="hip/knee limits (ankle free)")
    straight = planar_fk(robot, [0.0, 0.0, 0.0])
    ax.plot([0, straight[0]], [0, straight[1]], "k-", lw=2, label="straight leg")
    ax.plot(0, 0, "ko")
    ax.set_xlabel("x forward [m] (hip frame)")
    ax.set_ylabel("z up [m]")
    ax.set_title(f"Sole workspace, foot pitch {ws.phi:.2f} rad, knee {ws.knee}\narea {ws.area:.3f} m²")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return save_figure(fig, path, dpi=120, bbox_inches="tight")
