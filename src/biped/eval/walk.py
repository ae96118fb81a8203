"""Run the cubic-spline walk: the gait reference tracked by the servos' PID at the physics rate.

:func:`run_walk` is a pure run (config in, :class:`WalkResult` out, no files); ``biped walk`` writes the files and
``biped compare`` reuses it. A run ends early when the robot falls (:func:`fall_reason`) or the physics blows up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.control.pid import GainsConfig
from biped.errors import GaitError
from biped.eval.metrics import gait_metrics
from biped.gait.generator import Gait, make_gait
from biped.gait.params import GaitParams
from biped.gait.terrain import TerrainGait, terrain_gait
from biped.robot.config import RobotConfig
from biped.robot.mjcf import Mount
from biped.sim.engines import Physics, make_physics
from biped.sim.render import DEFAULT_FPS, QposRecorder
from biped.sim.trajectory import Trajectory, TrajectoryRecorder
from biped.terrain.spec import FLAT, Terrain

#: Fall test: the waist (hip axis) below this share of the commanded hip height, or pitched/rolled more than this.
FALL_HEIGHT_FRACTION = 0.6
FALL_TILT_RAD = 1.0

ProgressCallback = Callable[[int], object]


@dataclass(frozen=True)
class WalkResult:
    """Everything one walk produced; the CLI turns it into files."""

    trajectory: Trajectory
    metrics: dict[str, Any]
    qpos_frames: NDArray[np.float64]  # (n_frames, nq) at ``fps``, for the video
    fps: int
    gait: Gait | TerrainGait
    fall_time: float | None
    fall_reason: str | None
    mount: Mount
    friction: float
    feedforward: bool
    terrain: Terrain


def fall_reason(sim: Physics, hip_height: float) -> str | None:
    """Why the robot counts as fallen now (None while it stands): :meth:`Simulator.fall_reason` with the waist
    allowed down to :data:`FALL_HEIGHT_FRACTION` of the commanded hip height."""
    return sim.fall_reason(FALL_HEIGHT_FRACTION * hip_height, max_tilt=FALL_TILT_RAD)


def run_walk(
    robot: RobotConfig,
    gait: GaitParams,
    gains: GainsConfig,
    *,
    duration: float = 20.0,
    friction: float | None = None,
    mount: Mount = "planar",
    feedforward: bool = False,
    seed: int = 0,
    fps: int = DEFAULT_FPS,
    record_video: bool = True,
    progress: ProgressCallback | None = None,
    terrain: Terrain | None = None,
    blind: bool = False,
    engine: str = "mujoco",
) -> WalkResult:
    """Start from standing, walk the gait for ``duration`` seconds of simulated time and measure it.

    ``friction`` overrides the floor's (None: the robot config's); ``feedforward`` adds the inverse-dynamics torque
    of the reference (``biped.control.feedforward``) to the PID output. ``seed`` is recorded for reproducibility:
    the run itself is deterministic (no noise is injected). ``progress`` is called with the number of physics steps
    done since its last call. ``terrain`` (None: flat): the ground; on slopes and stairs the gait is planned for it
    (:mod:`biped.gait.terrain`) unless ``blind``, which walks the flat gait over whatever lies ahead. ``engine``:
    the physics (:mod:`biped.sim.engines`; ``pybullet`` has the planar mount and flat floor only). Raises
    :class:`biped.errors.GaitError` before simulating if the gait is unreachable.
    """
    ground = FLAT if terrain is None else terrain
    sim, servos = make_physics(engine, robot, gains.arrays(), mount, ground)  # first: it refuses what it lacks
    planned: Gait | TerrainGait
    if ground.plannable and not ground.is_flat and not blind:
        if feedforward:
            raise GaitError("--feedforward is computed for flat walks only (use --blind, or leave it out)")
        planned = terrain_gait(robot, gait, duration, ground)
    else:
        planned = make_gait(robot, gait, duration)
    if friction is not None:
        sim.set_friction(friction)
    sim.reset(planned.initial_pose(), x=planned.start_x(), pitch=gait.waist_pitch)
    dt = sim.dt
    n_steps = round(duration / dt)
    t_grid: NDArray[np.float64] = np.arange(n_steps + 1, dtype=float) * dt
    q_ref_all = planned.reference(t_grid)
    qd_ref_all = planned.reference(t_grid, 1)
    tau_ff_all = None
    if feedforward and isinstance(planned, Gait):
        from biped.control.feedforward import reference_torques

        tau_ff_all = reference_torques(robot, planned, t_grid)  # (the servos cancel the back-EMF themselves)
    rec = TrajectoryRecorder()
    frames = QposRecorder(fps)
    rec.record(sim, q_ref_all[0], qd_ref_all[0])
    if record_video:
        frames.maybe_record(sim.time, sim.render_qpos())
    fall_time, reason = None, None
    chunk = max(1, n_steps // 200)
    for k in range(n_steps):
        ff = None if tau_ff_all is None else tau_ff_all[k]
        servos.track(q_ref_all[k], qd_ref_all[k], 1, ff)
        reason = fall_reason(sim, planned.params.hip_height(robot))
        if reason is not None and not sim.is_finite():
            fall_time = (k + 1) * dt
            break  # nothing after a blow-up is worth recording
        rec.record(sim, q_ref_all[k + 1], qd_ref_all[k + 1])
        if record_video:
            frames.maybe_record(sim.time, sim.render_qpos())
        if progress is not None and (k + 1) % chunk == 0:
            progress(chunk)
        if reason is not None:
            fall_time = sim.time
            break
    traj = rec.finish()
    metrics = gait_metrics(
        traj,
        robot,
        fall_time=fall_time,
        planned_footholds=planned.footholds[planned.footholds[:, 0] <= traj.t[-1]],
        window=(planned.walking_window[0] - 0.1, planned.walking_window[1] + 0.1),
    )
    metrics["fall_reason"] = reason
    metrics["commanded"] = {
        "stride_length_m": planned.params.stride_length,
        "period_s": planned.params.period,
        "speed_mps": planned.params.speed,
        "hip_height_m": planned.params.hip_height(robot),
        "duration_s": duration,
    }
    metrics["setup"] = {
        "engine": engine,
        "mount": mount,
        "friction": sim.friction,
        "feedforward": feedforward,
        "seed": seed,
        "physics_rate_hz": round(1.0 / dt),
        "pid_rate_hz": round(1.0 / dt),
        "cycles": planned.plan.n_cycles + 1,
        "terrain": str(ground),
        "gait": "planned for the terrain"
        if isinstance(planned, TerrainGait)
        else "flat (blind)"
        if not ground.is_flat
        else "flat",
        "start_x_m": planned.start_x(),
    }
    return WalkResult(
        trajectory=traj,
        metrics=metrics,
        qpos_frames=frames.array(len(sim.render_qpos())),
        fps=fps,
        gait=planned,
        fall_time=fall_time,
        fall_reason=reason,
        mount=mount,
        friction=sim.friction,
        feedforward=feedforward,
        terrain=ground,
    )
