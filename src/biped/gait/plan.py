"""The Cartesian walk plan: footsteps, swing-foot paths, the ZMP and the LIPM CoM, and the waist that carries it.

A walk is ``start`` (stand, then a half step of the left foot) + the periodic cycle + ``stop`` (a half step of the
left foot back beside the right, then stand). Times are world times from the start of the walk; positions are world
x (forward) and z (up) of the sole points and the waist origin (the hip axis), m.

Cycle coordinates (phase ``tau`` in ``[0, T)``): at ``tau = 0`` the left foot lifts off at ``-s/2`` while the right
foot stands at 0; it lands at ``+s/2`` at ``tau = T_ss``; after a double support the right foot swings from 0 to
``s`` during ``[T/2, T/2 + T_ss]``. The world walk is this cycle repeated with a shift of one stride per cycle,
starting at phase ``T_ss`` (just after the first, half, step) at world time ``t_start``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.errors import GaitError
from biped.gait.com import PeriodicCoM, PiecewiseCoM, com_position, lipm_omega, periodic_com, transition_com
from biped.gait.params import GaitParams
from biped.gait.swing import blend, swing_height, swing_progress
from biped.kinematics.workspace import leg_ik_unchecked
from biped.robot.config import RobotConfig
from biped.robot.names import SIDES

#: The planned ZMP keeps this far inside the foot's heel and toe, m.
ZMP_MARGIN = 0.01
#: Samples per cycle of the planned ZMP for the periodic CoM solution.
N_FFT = 1024
#: ZMP interval of the start and stop transitions, s.
TRANSITION_DT = 0.02
_WAIST_ITERATIONS = 20
_WAIST_TOL = 1e-11  # m


@dataclass(frozen=True)
class Swing:
    """One swing of one foot (world frame)."""

    foot: int  # 0 = left, 1 = right (``SIDES`` order)
    t_lift: float
    t_touch: float
    x_from: float
    x_to: float


@dataclass(frozen=True)
class ZmpCorrection:
    """Whole-body ZMP minus LIPM ZMP of a previous plan (``biped.gait.zmp``), on the plan's ZMP grids, m.

    The next plan asks the LIPM for ``planned - correction`` so that the whole-body ZMP lands on the plan.
    """

    cycle: NDArray[np.float64]  # (N_FFT,) at tau_i = i·T/N_FFT
    start: NDArray[np.float64]  # (n,) at the midpoints of WalkPlan.start_grid()
    stop: NDArray[np.float64]  # (n,) at the midpoints of WalkPlan.stop_grid()


@dataclass(frozen=True)
class CartesianState:
    """The plan sampled at ``n`` instants: foot soles, CoM and waist, world frame."""

    t: NDArray[np.float64]  # (n,)
    foot_x: NDArray[np.float64]  # (n, 2) sole x of (left, right)
    foot_z: NDArray[np.float64]  # (n, 2) sole height
    com_x: NDArray[np.float64]  # (n,) planned CoM x (LIPM)
    waist_x: NDArray[np.float64]  # (n,) waist origin x that puts the whole-robot CoM at com_x
    waist_z: NDArray[np.float64]  # (n,)
    pitch: NDArray[np.float64]  # (n,) waist pitch
    zmp: NDArray[np.float64]  # (n,) planned whole-body ZMP x
    foot_pitch: NDArray[np.float64] | None = None  # (n, 2) sole pitch in the world (+ = toes down); None: flat


def hip_frame(
    foot_x: ArrayLike,
    foot_z: ArrayLike,
    waist_x: ArrayLike,
    waist_z: ArrayLike,
    pitch: ArrayLike,
    foot_pitch: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Sole target ``(x, z, phi)`` in the hip frame for a sole pitched by ``foot_pitch`` in the world (None: flat;
    + = toes down, so an uphill sole has minus the slope angle) under a waist pitched by ``pitch``."""
    fx, fz, wx, wz, th = (np.asarray(a, dtype=float) for a in (foot_x, foot_z, waist_x, waist_z, pitch))
    dx, dz = fx - wx, fz - wz
    c, s = np.cos(th), np.sin(th)
    phi = -th + np.zeros_like(dx)
    if foot_pitch is not None:
        phi = phi + np.asarray(foot_pitch, dtype=float)
    return c * dx - s * dz, s * dx + c * dz, phi


class WalkPlan:
    """The Cartesian plan of a walk of ``n_cycles`` full cycles between the start and the stop."""

    def __init__(
        self, robot: RobotConfig, gait: GaitParams, n_cycles: int, correction: ZmpCorrection | None = None
    ) -> None:
        if n_cycles < 0:
            raise ValueError(f"n_cycles must be >= 0 (got {n_cycles})")
        self.robot, self.gait, self.n_cycles, self.correction = robot, gait, n_cycles, correction
        g = gait
        self.T, self.T_ss, self.s = g.period, g.single_support_time, g.stride_length
        self.t_start = g.start_duration + self.T_ss  # end of the first half step = cycle phase T_ss
        self.t_stop = g.start_duration + (n_cycles + 1) * self.T  # cycle phase 0: the last left lift-off
        self.t_end = self.t_stop + self.T_ss + g.stop_duration
        self.x_final = (n_cycles + 1) * self.s

    # ------------------------------------------------------------------ footsteps
    @cached_property
    def swings(self) -> tuple[Swing, ...]:
        """Every swing of the walk in time order."""
        g, T, Tss, s = self.gait, self.T, self.T_ss, self.s
        out = []
        for k in range(self.n_cycles + 2):
            t0 = g.start_duration + k * T
            x_from = 0.0 if k == 0 else (k - 0.5) * s
            x_to = self.x_final if k == self.n_cycles + 1 else (k + 0.5) * s
            out.append(Swing(0, t0, t0 + Tss, x_from, x_to))
            if k <= self.n_cycles:
                out.append(Swing(1, t0 + T / 2, t0 + T / 2 + Tss, k * s, (k + 1) * s))
        return tuple(out)

    @cached_property
    def footholds(self) -> NDArray[np.float64]:
        """Planned touchdowns ``[M, 3]``: time, foot (0 left, 1 right), sole x (see ``biped.eval.metrics``)."""
        return np.array([[sw.t_touch, sw.foot, sw.x_to] for sw in self.swings])

    @staticmethod
    def _feet(swings: tuple[Swing, ...], t: NDArray[np.float64], height: float, start: tuple[float, float]) -> tuple:
        fx = np.tile(np.asarray(start, dtype=float), (t.size, 1))
        fz = np.zeros((t.size, 2))
        for sw in swings:
            ph = (t - sw.t_lift) / (sw.t_touch - sw.t_lift)
            after = t >= sw.t_touch
            during = (t > sw.t_lift) & ~after
            fx[after, sw.foot] = sw.x_to
            fx[during, sw.foot] = sw.x_from + (sw.x_to - sw.x_from) * swing_progress(ph[during])
            fz[during, sw.foot] = swing_height(ph[during], height)
        return fx, fz

    def cycle_swings(self) -> tuple[Swing, ...]:
        """The two swings of one cycle in cycle coordinates (module docstring)."""
        T, Tss, s = self.T, self.T_ss, self.s
        return (Swing(0, 0.0, Tss, -s / 2, s / 2), Swing(1, T / 2, T / 2 + Tss, 0.0, s))

    # ------------------------------------------------------------------ ZMP and CoM
    def cycle_zmp(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Planned ZMP of the cycle (cycle coordinates): on the stance ankle (+ ``zmp_offset``) in single support,
        handed over smoothly from the rear to the front ankle in double support."""
        ta = np.asarray(tau, dtype=float)
        T, Tss, s, off = self.T, self.T_ss, self.s, self.gait.zmp_offset
        half = np.floor(ta / (T / 2))
        local = ta - half * T / 2
        base = half * s / 2 + off
        hand = blend((local - Tss) / (T / 2 - Tss))
        return base + np.where(local < Tss, 0.0, hand * s / 2)

    @cached_property
    def com_height(self) -> float:
        """CoM height of the walking posture (both soles flat below the hips), the LIPM's ``z_c``, m."""
        h, th = self.gait.hip_height(self.robot), self.gait.waist_pitch
        x, z, phi = hip_frame(0.0, 0.0, 0.0, h, th)
        q_leg = leg_ik_unchecked(self.robot, x, z, phi, self.gait.knee)
        if not np.all(np.isfinite(q_leg)):
            raise GaitError(
                f"hip_height_ratio = {self.gait.hip_height_ratio} ({h:.3f} m) is out of reach: the legs reach "
                f"{self.robot.leg_length:.3f} m at most"
            )
        return float(com_position(self.robot, 0.0, h, th, np.concatenate([q_leg, q_leg]))[1])

    @cached_property
    def omega(self) -> float:
        return lipm_omega(self.com_height)

    def cycle_grid(self) -> NDArray[np.float64]:
        """Phases at which the cycle's ZMP is sampled for the periodic CoM solution."""
        return np.arange(N_FFT) * self.T / N_FFT

    def start_grid(self) -> NDArray[np.float64]:
        """Midpoints of the start transition's ZMP intervals (world time)."""
        n = max(2, round(self.t_start / TRANSITION_DT))
        return (np.arange(n) + 0.5) * self.t_start / n

    def stop_grid(self) -> NDArray[np.float64]:
        """Midpoints of the stop transition's ZMP intervals (world time)."""
        dur = self.t_end - self.t_stop
        n = max(2, round(dur / TRANSITION_DT))
        return self.t_stop + (np.arange(n) + 0.5) * dur / n

    def cycle_correction(self, tau: ArrayLike) -> NDArray[np.float64]:
        """The ZMP correction of the cycle at any phase (periodic linear interpolation), m."""
        ta = np.asarray(tau, dtype=float)
        if self.correction is None:
            return np.zeros_like(ta)
        out: NDArray[np.float64] = np.interp(
            np.mod(ta, self.T), self.cycle_grid(), self.correction.cycle, period=self.T
        )
        return out

    @cached_property
    def cycle_com(self) -> PeriodicCoM:
        tau = self.cycle_grid()
        return periodic_com(self.cycle_zmp(tau) - self.cycle_correction(tau), self.T, self.gait.speed, self.omega)

    def _support(self, t: NDArray[np.float64], swings: tuple[Swing, ...], start: tuple[float, float]) -> tuple:
        """Heel-to-toe interval of the feet on the ground at each instant (the support polygon) less the margin."""
        d = self.robot.dimensions
        fx, fz = self._feet(swings, t, 1.0, start)
        down = fz <= 0.0
        heel = np.where(down, fx - d.heel_length, np.inf).min(axis=1) + ZMP_MARGIN
        toe = np.where(down, fx + d.foot_length - d.heel_length, -np.inf).max(axis=1) - ZMP_MARGIN
        return heel, toe

    @cached_property
    def start_com(self) -> PiecewiseCoM:
        """CoM from rest over the ankles to the cycle's state at phase ``T_ss`` (left touchdown)."""
        g = self.gait
        x_end, v_end, _ = self.cycle_com.state(self.T_ss)
        tm = self.start_grid()
        d = np.zeros_like(tm) if self.correction is None else self.correction.start
        lo, hi = self._support(tm, self.swings[:1], (0.0, 0.0))
        ref = np.where(tm < g.start_duration, 0.0, g.zmp_offset)
        return transition_com(
            0.0,
            self.t_start,
            self.omega,
            (0.0, 0.0),
            (float(x_end), float(v_end)),
            ref - d,
            lo - d,
            hi - d,
            p_first=0.0,
            p_last=float(self.cycle_zmp(self.T_ss) - self.cycle_correction(self.T_ss)),
            dt=TRANSITION_DT,
            label="start (gait.start_duration)",
        )

    @cached_property
    def stop_com(self) -> PiecewiseCoM:
        """CoM from the cycle's state at the last left lift-off to rest over the feet, side by side."""
        tau0 = self.t_stop - self.gait.start_duration
        x0, v0, _ = self.cycle_com.state(tau0)
        tm = self.stop_grid()
        d = np.zeros_like(tm) if self.correction is None else self.correction.stop
        lo, hi = self._support(tm, self.swings[-1:], (self.x_final - self.s / 2, self.x_final))
        ref = self.x_final + np.where(tm < self.t_stop + self.T_ss, self.gait.zmp_offset, 0.0)
        return transition_com(
            self.t_stop,
            self.t_end - self.t_stop,
            self.omega,
            (float(x0), float(v0)),
            (self.x_final, 0.0),
            ref - d,
            lo - d,
            hi - d,
            p_first=float(self.cycle_zmp(tau0) - self.cycle_correction(tau0)),
            p_last=self.x_final,
            dt=TRANSITION_DT,
            label="stop (gait.stop_duration)",
        )

    # ------------------------------------------------------------------ sampling
    def _solve_waist(
        self,
        fx: NDArray[np.float64],
        fz: NDArray[np.float64],
        com_x: NDArray[np.float64],
        wz: NDArray[np.float64] | None = None,
        foot_pitch: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Waist x such that the whole-robot CoM (legs posed by IK) sits at ``com_x``: secant iterations per
        sample (the CoM moves about 0.7 m per metre of waist, so plain fixed-point steps would also converge).
        ``wz``: the waist height per sample (None: the gait's hip height)."""
        g = self.gait
        if wz is None:
            wz = np.full(com_x.shape, g.hip_height(self.robot))
        th = np.full(com_x.shape, g.waist_pitch)

        def com_of(wx: NDArray[np.float64]) -> NDArray[np.float64]:
            q = self.joint_angles(fx, fz, wx, wz, th, check=False, foot_pitch=foot_pitch)
            out: NDArray[np.float64] = com_position(self.robot, wx, wz, th, np.nan_to_num(q))[..., 0]
            return out

        wx_old, cx_old = com_x.copy(), com_of(com_x)
        wx = wx_old + (com_x - cx_old)
        for _ in range(_WAIST_ITERATIONS):
            cx = com_of(wx)
            if np.max(np.abs(cx - com_x)) < _WAIST_TOL:
                break
            dw = wx - wx_old
            with np.errstate(divide="ignore", invalid="ignore"):
                slope = np.where(np.abs(dw) > 1e-12, (cx - cx_old) / dw, 1.0)
            slope = np.clip(np.nan_to_num(slope, nan=1.0), 0.3, 1.5)
            wx_old, cx_old = wx, cx
            wx = wx + (com_x - cx) / slope
        return wx

    def joint_angles(
        self,
        fx: NDArray[np.float64],
        fz: NDArray[np.float64],
        wx: NDArray[np.float64],
        wz: NDArray[np.float64],
        th: NDArray[np.float64],
        check: bool = True,
        foot_pitch: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Joint angles ``[n, 6]`` putting the soles at ``(fx, fz)`` (flat, or pitched by ``foot_pitch[n, 2]``)
        under the waist; NaN where unreachable (``check=False``) or :class:`biped.errors.UnreachableError`
        (``check=True``, via ``check_foot_path``)."""
        from biped.kinematics.workspace import check_foot_path

        legs = []
        for i, side in enumerate(SIDES):
            x, z, phi = hip_frame(fx[:, i], fz[:, i], wx, wz, th, None if foot_pitch is None else foot_pitch[:, i])
            if check:
                legs.append(check_foot_path(self.robot, x, z, phi, self.gait.knee, label=f"{side} foot path"))
            else:
                legs.append(leg_ik_unchecked(self.robot, x, z, phi, self.gait.knee))
        return np.concatenate(legs, axis=-1)

    def _state(
        self, t: NDArray[np.float64], fx: NDArray[np.float64], fz: NDArray[np.float64], com: tuple, zmp: NDArray
    ) -> CartesianState:
        g = self.gait
        com_x = np.asarray(com[0], dtype=float)
        wx = self._solve_waist(fx, fz, com_x)
        return CartesianState(
            t=t,
            foot_x=fx,
            foot_z=fz,
            com_x=com_x,
            waist_x=wx,
            waist_z=np.full(t.shape, g.hip_height(self.robot)),
            pitch=np.full(t.shape, g.waist_pitch),
            zmp=np.asarray(zmp, dtype=float),
        )

    def cycle_state(self, tau: ArrayLike) -> CartesianState:
        """The cycle in cycle coordinates at phases ``tau`` in ``[0, T]``."""
        ta = np.atleast_1d(np.asarray(tau, dtype=float))
        fx, fz = self._feet(self.cycle_swings(), ta, self.gait.step_height, (-self.s / 2, 0.0))
        return self._state(ta, fx, fz, self.cycle_com.state(ta), self.cycle_zmp(ta))

    def world_state(self, t: ArrayLike) -> CartesianState:
        """The whole walk at world times ``t`` (standing still after ``t_end``)."""
        ta = np.atleast_1d(np.asarray(t, dtype=float))
        fx, fz = self._feet(self.swings, ta, self.gait.step_height, (0.0, 0.0))
        cx, zmp = self.world_com(ta)
        return self._state(ta, fx, fz, (cx,), zmp)

    def world_com(self, ta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Planned CoM x and whole-body ZMP x of the walk at world times ``ta``."""
        tau = ta - self.gait.start_duration
        cx, _, _ = self.cycle_com.state(tau)
        zmp = self.cycle_zmp(tau)
        for piece, corr in ((self.start_com, "start"), (self.stop_com, "stop")):
            inside = (ta >= piece.t0) & (ta <= piece.t_end)
            if np.any(inside):
                cx[inside] = piece.state(ta[inside])[0]
                k = np.clip(((ta[inside] - piece.t0) / piece.dt).astype(int), 0, piece.p.size - 1)
                d = 0.0 if self.correction is None else getattr(self.correction, corr)[k]
                zmp[inside] = piece.p[k] + d
        after = ta > self.t_end
        cx[after], zmp[after] = self.x_final, self.x_final
        before = ta < 0.0  # standing still before the walk begins
        cx[before], zmp[before] = self.start_com.x[0], self.start_com.x[0]
        return cx, zmp


def phase_keyframe_times(bounds: ArrayLike, interval: float) -> NDArray[np.float64]:
    """Keyframe instants: every phase ``[bounds[i], bounds[i+1]]`` split evenly into steps of at most ``interval``
    (phase boundaries included, no duplicates)."""
    b = np.asarray(bounds, dtype=float)
    pieces = [np.array([b[0]])]
    for a, c in itertools.pairwise(b):
        n = max(1, math.ceil((c - a) / interval - 1e-9))
        pieces.append(np.linspace(a, c, n + 1)[1:])
    return np.concatenate(pieces)
