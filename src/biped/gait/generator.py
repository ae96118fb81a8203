"""From gait parameters to joint references: plan, check the workspace, solve the IK keyframes, fit the splines.

:func:`make_gait` is the one entry point: it raises :class:`biped.errors.GaitError` (naming the parameter and its
limit) before any simulation when the legs cannot execute the gait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.errors import GaitError, UnreachableError
from biped.gait.params import GaitParams
from biped.gait.plan import CartesianState, WalkPlan, ZmpCorrection, phase_keyframe_times
from biped.gait.spline import GaitReference, Keyframes, clamped_spline, periodic_spline
from biped.gait.zmp import inverse_model, root_wrench, zmp_from_root_wrench
from biped.kinematics.ik import check_joint_limits
from biped.robot.config import RobotConfig
from biped.robot.names import N_JOINTS

#: Spacing of the dense workspace check of the Cartesian plan and of the splines, s.
CHECK_INTERVAL = 0.005
#: Rounds of the whole-body ZMP correction of the CoM plan (0: pure LIPM).
ZMP_ITERATIONS = 4
_FD_STEP = 1e-3  # s, central differences of the planned waist motion


class PlannedWalk:
    """What a walk ready to run offers the runner and the metrics, whatever the ground (mixed into :class:`Gait` and
    :class:`biped.gait.terrain.TerrainGait`): both have a ``plan`` and a ``reference``."""

    plan: WalkPlan
    reference: Any

    @property
    def x_offset(self) -> float:
        """World x of the plan's origin (the robot's start), m."""
        return 0.0

    @property
    def walking_window(self) -> tuple[float, float]:
        """Interval of periodic walking (after the first half step, before the last one), s."""
        return self.plan.t_start, self.plan.t_stop

    def initial_pose(self) -> NDArray[np.float64]:
        """Joint angles at t = 0 (standing, feet side by side)."""
        q: NDArray[np.float64] = self.reference(0.0)
        return q

    def start_x(self) -> float:
        """Waist x in the world at t = 0."""
        return float(self.plan.world_state(0.0).waist_x[0]) + self.x_offset


@dataclass(frozen=True)
class Gait(PlannedWalk):
    """A walk ready to run: its plan, the spline reference, and the keyframes the splines pass through."""

    params: GaitParams
    plan: WalkPlan
    reference: GaitReference
    cycle_keys: Keyframes  # cycle coordinates, phase 0..T
    start_keys: Keyframes  # world time
    stop_keys: Keyframes  # world time
    zmp_error: float  # max |whole-body ZMP of the reference - planned ZMP| over the walk, m

    @property
    def footholds(self) -> NDArray[np.float64]:
        return self.plan.footholds


def cycles_for(gait: GaitParams, duration: float) -> int:
    """Number of full cycles between start and stop that fit in ``duration``; GaitError when none fits."""
    fixed = gait.start_duration + gait.single_support_time + gait.stop_duration
    n = math.floor((duration - fixed) / gait.period + 1e-9) - 1
    if n < 0:
        need = fixed + gait.period
        raise GaitError(
            f"duration = {duration} s is too short for a walk with this gait: at least {need:.2f} s "
            f"(start {gait.start_duration} s + one cycle {gait.period} s + the last step and stop)"
        )
    return n


def _keyframes(plan: WalkPlan, state: CartesianState) -> Keyframes:
    q = plan.joint_angles(state.foot_x, state.foot_z, state.waist_x, state.waist_z, state.pitch, check=True)
    return Keyframes(t=state.t, q=q)


def _check_cycle(robot: RobotConfig, gait: GaitParams) -> str | None:
    """First workspace violation of the cycle's dense Cartesian path, or None."""
    plan = WalkPlan(robot, gait, 0)
    tau = np.arange(0.0, gait.period, CHECK_INTERVAL)
    try:
        st = plan.cycle_state(tau)
        plan.joint_angles(st.foot_x, st.foot_z, st.waist_x, st.waist_z, st.pitch, check=True)
    except (UnreachableError, GaitError) as err:
        return str(err)
    return None


def _replace(gait: GaitParams, **update: float) -> GaitParams:
    return GaitParams.model_validate({**gait.model_dump(), **update})


def check_workspace(robot: RobotConfig, gait: GaitParams) -> None:
    """Raise :class:`GaitError` naming ``stride_length`` (with the longest reachable one) or ``hip_height_ratio``
    when the cycle's foot path leaves the workspace (``check_foot_path``)."""
    problem = _check_cycle(robot, gait)
    if problem is None:
        return
    tiny = _replace(gait, stride_length=0.01)
    if _check_cycle(robot, tiny) is None:
        lo, hi = 0.01, gait.stride_length
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            if _check_cycle(robot, _replace(gait, stride_length=mid)) is None:
                lo = mid
            else:
                hi = mid
        raise GaitError(
            f"stride_length = {gait.stride_length} m is out of reach (hip height {gait.hip_height(robot):.3f} m, "
            f"step_height {gait.step_height} m): at most {lo:.3f} m; {problem}"
        )
    raise GaitError(
        f"hip_height_ratio = {gait.hip_height_ratio} ({gait.hip_height(robot):.3f} m) with step_height = "
        f"{gait.step_height} m leaves no reachable gait "
        f"(straight leg {robot.leg_length:.3f} m): {problem}"
    )


def _splines(plan: WalkPlan) -> tuple[GaitReference, Keyframes, Keyframes, Keyframes]:
    """IK keyframes of the plan and the spline reference through them."""
    gait = plan.gait
    T, Tss, iv = plan.T, plan.T_ss, gait.keyframe_interval
    cycle_keys = _keyframes(plan, plan.cycle_state(phase_keyframe_times([0.0, Tss, T / 2, T / 2 + Tss, T], iv)))
    cycle = periodic_spline(cycle_keys)
    start = _keyframes(plan, plan.world_state(phase_keyframe_times([0.0, gait.start_duration, plan.t_start], iv)))
    stop = _keyframes(plan, plan.world_state(phase_keyframe_times([plan.t_stop, plan.t_stop + Tss, plan.t_end], iv)))
    # The transitions end/begin exactly on the cycle (same Cartesian state; copy to remove round-off).
    start.q[-1], stop.q[0] = cycle(Tss), cycle(0.0)
    zero = np.zeros(N_JOINTS)
    reference = GaitReference(
        cycle=cycle,
        start=clamped_spline(start, zero, cycle(Tss, 1)),
        stop=clamped_spline(stop, cycle(0.0, 1), zero),
        t_start=plan.t_start,
        t_stop=plan.t_stop,
        t_end=plan.t_end,
        phase0=Tss,
    )
    return reference, cycle_keys, start, stop


def waist_motion(
    plan: WalkPlan, t: NDArray[np.float64], world: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], CartesianState]:
    """Planned waist ``(x, z, pitch)`` ``[n, 3]`` and its first two time derivatives (central differences) at world
    times (``world``) or cycle phases ``t``, with the plan state there."""
    sample = plan.world_state if world else plan.cycle_state
    mid, before, after = sample(t), sample(t - _FD_STEP), sample(t + _FD_STEP)
    h, zeros = _FD_STEP, np.zeros_like(mid.waist_x)
    xd = (after.waist_x - before.waist_x) / (2 * h)
    xdd = (after.waist_x - 2 * mid.waist_x + before.waist_x) / (h * h)
    waist = np.stack([mid.waist_x, mid.waist_z, mid.pitch], axis=1)
    return waist, np.stack([xd, zeros, zeros], axis=1), np.stack([xdd, zeros, zeros], axis=1), mid


def _whole_body_zmp(
    plan: WalkPlan, t: NDArray[np.float64], world: bool, joints: NDArray[np.float64], model: Any
) -> tuple[NDArray[np.float64], CartesianState]:
    """Whole-body ZMP of the planned waist motion with the joint reference ``joints = (q, qd, qdd)`` stacked."""
    waist, waist_d, waist_dd, mid = waist_motion(plan, t, world)
    root, _ = root_wrench(plan.robot, waist, waist_d, waist_dd, joints[0], joints[1], joints[2], model=model)
    return zmp_from_root_wrench(root, mid.waist_x, mid.waist_z), mid


def measure_correction(plan: WalkPlan, reference: GaitReference) -> tuple[ZmpCorrection, float]:
    """Whole-body minus LIPM ZMP of the plan tracked exactly by ``reference``, and the largest whole-body ZMP
    error against the planned ZMP (m)."""
    model = inverse_model(plan.robot)
    tau = plan.cycle_grid()
    q = np.stack([reference.cycle(tau, nu) for nu in range(3)])
    p_mb, st = _whole_body_zmp(plan, tau, False, q, model)
    _, _, xdd = plan.cycle_com.state(tau)
    cycle = p_mb - (st.com_x - xdd / plan.omega**2)
    worst = float(np.max(np.abs(p_mb - st.zmp)))
    parts = []
    for tm, spline, piece in (
        (plan.start_grid(), reference.start, plan.start_com),
        (plan.stop_grid(), reference.stop, plan.stop_com),
    ):
        qs = np.stack([spline(tm, nu) for nu in range(3)])
        p_mb, st = _whole_body_zmp(plan, tm, True, qs, model)
        parts.append(p_mb - piece.p)
        worst = max(worst, float(np.max(np.abs(p_mb - st.zmp))))
    return ZmpCorrection(cycle=cycle, start=parts[0], stop=parts[1]), worst


def make_gait(robot: RobotConfig, gait: GaitParams, duration: float, zmp_iterations: int = ZMP_ITERATIONS) -> Gait:
    """Plan a walk that fills ``duration`` and return its spline reference (see the module docstring).

    The CoM plan is corrected ``zmp_iterations`` times so that the whole-body ZMP of the reference (not only the
    LIPM's) follows the planned ZMP.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise GaitError(f"duration must be a finite number > 0 s (got {duration})")
    check_workspace(robot, gait)
    n_cycles = cycles_for(gait, duration)
    correction = None
    for _ in range(zmp_iterations):
        plan = WalkPlan(robot, gait, n_cycles, correction)
        reference, *_ = _splines(plan)
        correction, _ = measure_correction(plan, reference)
    plan = WalkPlan(robot, gait, n_cycles, correction)
    reference, cycle_keys, start, stop = _splines(plan)
    _, zmp_error = measure_correction(plan, reference)
    # The splines themselves (between keyframes) must respect the joint limits too.
    dense = np.arange(0.0, plan.t_end + CHECK_INTERVAL, CHECK_INTERVAL)
    try:
        check_joint_limits(robot, reference(dense).reshape(-1, 2, 3))
        _check_dense_path(plan, dense)
    except UnreachableError as err:
        raise GaitError(f"the planned walk leaves the workspace: {err}") from None
    return Gait(gait, plan, reference, cycle_keys, start, stop, zmp_error)


def _check_dense_path(plan: WalkPlan, t: NDArray[np.float64]) -> None:
    st = plan.world_state(t)
    plan.joint_angles(st.foot_x, st.foot_z, st.waist_x, st.waist_z, st.pitch, check=True)
