"""Gait metrics of a recorded run (paper §II-D): tracking, stability, stride and energy, as a JSON-ready dict.

Everything is computed from a :class:`~biped.sim.trajectory.Trajectory`, so the spline walk, the RL evaluation and
a ROS recording are measured the same way. Definitions (``docs/gait.md`` repeats them):

* ``rmse_rad`` / ``max_abs_error_rad``: per joint (by name), of ``q_ref - q`` over every sample up to the fall.
* ``distance_m``: forward (x) displacement of the whole-robot centre of mass, first to last sample;
  ``mean_speed_mps`` = distance / elapsed time.
* Touchdowns come from ``traj.contact``: a foot touches down when its contact turns on after at least
  ``min_air_s`` without contact (so contact chatter at impact is not counted twice). A foot in contact at the first
  sample has not touched down. The touchdown position is the sole point's x at that sample.
* ``stride_length_m``: distance between two consecutive touchdowns of the same foot (both feet pooled), mean and
  std; only touchdowns inside ``window`` when one is given (the walk runner passes its steady-walking interval so
  the half steps of the start and the stop are not counted as strides).
* ``foot_placement_error_m``: mean ``|x_touchdown - x_planned|`` over the planned footholds, each matched to the
  touchdown of the same foot nearest in time; null without a plan or without a match.
* ``com_height_m``: mean and std of the CoM height; ``waist_pitch_rad_std``: std of the waist pitch.
* ``peak_joint_speed_rad_s`` / ``peak_torque_nm``: per joint, the largest ``|qd|`` and ``|tau|`` (motor torque).
  ``torque_speed_excess_nm``: the largest ``tau·sign(qd) - stall·(1 - |qd|/no_load_speed)`` over the samples,
  pairing each torque with the velocity of the sample before (the one MuJoCo computed it from, when the
  trajectory has every physics step); ``<= 0`` means every sample lay inside the servo's torque-speed envelope.
  ``torque_limited_share``: the share of joint-samples whose torque is within 1 % of the stall torque of that
  envelope (the current limit, or the torque-speed line while driving); ``above_no_load_speed_share``: the share of
  joint-samples faster than the no-load speed (where the motor can only brake).
* ``cadence_steps_per_min``: touchdowns of both feet per minute of the run; ``joint_range_rad``: per joint, the
  largest minus the smallest angle up to the fall; ``foot_clearance_m``: the mean over the swings that end in a
  touchdown of the highest point the swing sole reached (the floor at z = 0).
* ``energy_j``: ``sum_t sum_j |tau_j * qd_j| * dt``, the positive and negative mechanical work of all joints
  counted alike (no regeneration); ``cost_of_transport`` = energy / (m g distance), null unless the robot moved
  forward at least 1 cm.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.robot.config import RobotConfig
from biped.robot.names import JOINT_NAMES, SIDES
from biped.sim.trajectory import Trajectory

G = 9.81  # m/s², as in MuJoCo's default gravity
#: A touchdown needs the foot off the ground for at least this long before, s.
MIN_AIR_S = 0.1
#: Below this forward distance the cost of transport is undefined (null), m.
MIN_DISTANCE_M = 0.01

#: Columns of ``planned_footholds``: planned touchdown time (s), foot (0 = left, 1 = right), planned sole x (m).
FOOTHOLD_COLUMNS = ("t", "foot", "x")


def waist_pitch(quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pitch (rad, + = nose down, about +y) of ``(w, x, y, z)`` quaternions ``[..., 4]`` (ZYX Euler, like
    :meth:`biped.sim.simulator.Simulator.waist_rpy`)."""
    w, x, y, z = (quat[..., i] for i in range(4))
    out: NDArray[np.float64] = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return out


def touchdowns(traj: Trajectory, min_air_s: float = MIN_AIR_S) -> list[NDArray[np.int64]]:
    """Sample indices of every touchdown of each foot (left, right), see the module docstring."""
    out = []
    for f in range(len(SIDES)):
        c = traj.contact[:, f].astype(bool)
        idx: list[int] = []
        last_contact_t = traj.t[0] if c[0] else -np.inf
        for i in range(1, c.size):
            if c[i] and not c[i - 1] and traj.t[i] - last_contact_t >= min_air_s:
                idx.append(i)
            if c[i]:
                last_contact_t = traj.t[i]
        out.append(np.array(idx, dtype=np.int64))
    return out


def _mean_std(values: NDArray[np.float64]) -> dict[str, float | None]:
    if values.size == 0:
        return {"mean": None, "std": None}
    return {"mean": float(np.mean(values)), "std": float(np.std(values))}


def _stride_lengths(traj: Trajectory, td: list[NDArray[np.int64]], window: tuple[float, float] | None) -> NDArray:
    strides = []
    for f, idx in enumerate(td):
        if window is not None:
            t = traj.t[idx]
            idx = idx[(t >= window[0]) & (t <= window[1])]
        x = traj.sole_pos[idx, f, 0]
        strides.append(np.diff(x))
    return np.concatenate(strides) if strides else np.zeros(0)


def _placement_error(traj: Trajectory, td: list[NDArray[np.int64]], planned: NDArray | None) -> float | None:
    if planned is None:
        return None
    plan = np.asarray(planned, dtype=float).reshape(-1, len(FOOTHOLD_COLUMNS))
    errors = []
    for t_plan, foot, x_plan in plan:
        idx = td[int(foot)]
        if idx.size == 0:
            continue
        i = idx[int(np.argmin(np.abs(traj.t[idx] - t_plan)))]
        errors.append(abs(float(traj.sole_pos[i, int(foot), 0]) - x_plan))
    return float(np.mean(errors)) if errors else None


def _clearance(traj: Trajectory, td: list[NDArray[np.int64]]) -> float | None:
    """Mean over the swings that end in a touchdown of the swing sole's highest point, m (None: no swing)."""
    peaks = []
    for side, idx in enumerate(td):
        down = np.flatnonzero(traj.contact[:, side])
        for i in idx:
            lift = down[down < i].max() + 1 if (down < i).any() else 0
            peaks.append(float(traj.sole_pos[lift:i, side, 2].max()))
    return float(np.mean(peaks)) if peaks else None


def gait_metrics(
    traj: Trajectory,
    robot: RobotConfig,
    *,
    fall_time: float | None,
    planned_footholds: NDArray | None = None,
    window: tuple[float, float] | None = None,
    min_air_s: float = MIN_AIR_S,
) -> dict[str, Any]:
    """The metrics of one run (module docstring), every value a plain ``float``/``bool``/``None``/dict.

    ``fall_time`` is when the caller's fall test fired (None: no fall); tracking errors are taken up to it.
    ``planned_footholds`` is an ``[M, 3]`` array with the columns of :data:`FOOTHOLD_COLUMNS`.
    """
    if len(traj) == 0:
        raise ValueError("empty trajectory")
    keep = np.ones(len(traj), dtype=bool) if fall_time is None else traj.t <= fall_time
    if not keep.any():
        keep[0] = True
    err = (traj.q_ref - traj.q)[keep]
    rmse = np.sqrt(np.mean(err**2, axis=0))
    max_abs = np.max(np.abs(err), axis=0)

    elapsed = float(traj.t[-1] - traj.t[0])
    distance = float(traj.com[-1, 0] - traj.com[0, 0])
    dt = np.diff(traj.t, prepend=traj.t[0])
    energy = float(np.sum(np.abs(traj.torque * traj.qd).sum(axis=1) * dt))
    weight_distance = robot.total_mass * G * distance
    td = touchdowns(traj, min_air_s)
    qd_from = traj.qd[:-1] if len(traj) > 1 else traj.qd
    tau_at = traj.torque[1:] if len(traj) > 1 else traj.torque
    excess = tau_at * np.sign(qd_from) - robot.effort_limit * (1.0 - np.abs(qd_from) / robot.velocity_limit)
    margin = 0.01 * robot.effort_limit
    limited = (np.abs(tau_at) >= robot.effort_limit - margin) | (excess >= -margin)
    return {
        "duration_s": elapsed,
        "rmse_rad": {name: float(v) for name, v in zip(JOINT_NAMES, rmse, strict=True)},
        "max_abs_error_rad": {name: float(v) for name, v in zip(JOINT_NAMES, max_abs, strict=True)},
        "rmse_max_rad": float(np.max(rmse)),
        "fell": fall_time is not None,
        "fall_time_s": None if fall_time is None else float(fall_time),
        "distance_m": distance,
        "mean_speed_mps": distance / elapsed if elapsed > 0 else None,
        "touchdowns": {side: int(idx.size) for side, idx in zip(SIDES, td, strict=True)},
        "stride_length_m": _mean_std(_stride_lengths(traj, td, window)),
        "foot_placement_error_m": _placement_error(traj, td, planned_footholds),
        "com_height_m": _mean_std(traj.com[:, 2]),
        "waist_pitch_rad_std": float(np.std(waist_pitch(traj.waist_quat))),
        "peak_joint_speed_rad_s": {n: float(v) for n, v in zip(JOINT_NAMES, np.abs(traj.qd).max(0), strict=True)},
        "peak_torque_nm": {n: float(v) for n, v in zip(JOINT_NAMES, np.abs(traj.torque).max(0), strict=True)},
        "torque_speed_excess_nm": float(excess.max()),
        "torque_limited_share": float(limited.mean()),
        "above_no_load_speed_share": float((np.abs(traj.qd) > robot.velocity_limit).mean()),
        "cadence_steps_per_min": 60.0 * sum(int(i.size) for i in td) / elapsed if elapsed > 0 else None,
        "joint_range_rad": {n: float(v) for n, v in zip(JOINT_NAMES, np.ptp(traj.q[keep], axis=0), strict=True)},
        "foot_clearance_m": _clearance(traj, td),
        "energy_j": energy,
        "cost_of_transport": energy / weight_distance if distance >= MIN_DISTANCE_M else None,
    }
