"""Centre-of-mass planning: the whole-robot CoM of a pose, and linear-inverted-pendulum (LIPM) CoM trajectories.

The LIPM ``x'' = omega² (x - p)`` (``omega² = g / z_c``) links the horizontal CoM ``x`` to the zero-moment point
``p``. The periodic walk gets the exact periodic solution for a planned ZMP (solved in Fourier space); the start
and stop transitions choose a ZMP inside the support polygon that carries the CoM from rest onto that cycle and back
(bounded least squares). All positions are sagittal (x forward, z up), world frame, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial.polynomial import polyval
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import lsq_linear

from biped.errors import GaitError
from biped.robot.config import RobotConfig
from biped.robot.geometry import leg_geometry, waist_geometry
from biped.robot.names import SIDES

G = 9.81  # m/s², MuJoCo's default gravity
#: Harmonics kept of the periodic CoM: its coefficients fall below 1e-9 m well before this.
N_HARMONICS = 128


def _rotate(alpha: NDArray[np.float64], vx: float, vz: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotate the link-frame vector ``(vx, vz)`` by pitch ``alpha`` (about +y) into the world x-z plane."""
    c, s = np.cos(alpha), np.sin(alpha)
    return c * vx + s * vz, -s * vx + c * vz


def com_position(
    robot: RobotConfig,
    waist_x: ArrayLike,
    waist_z: ArrayLike,
    pitch: ArrayLike,
    q: ArrayLike,
) -> NDArray[np.float64]:
    """Whole-robot CoM ``[..., (x, z)]`` for waist poses and joint angles ``q[..., 6]`` (``JOINT_NAMES`` order).

    Pure planar forward kinematics of the link centres of ``biped.robot.geometry`` (the same boxes MuJoCo uses).
    """
    qa = np.asarray(q, dtype=float)
    wx, wz, th = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (waist_x, waist_z, pitch)))
    waist = waist_geometry(robot)
    dx, dz = _rotate(th, float(waist.center[0]), float(waist.center[2]))
    mx, mz, mass = waist.mass * (wx + dx), waist.mass * (wz + dz), waist.mass
    for i, side in enumerate(SIDES):
        jx, jz, alpha = wx, wz, th
        for j, (joint, link) in enumerate(leg_geometry(robot, side)):
            if j > 0:  # joint origin in the parent link frame (the hip sits on the waist origin in x-z)
                ox, oz = _rotate(alpha, float(joint.origin[0]), float(joint.origin[2]))
                jx, jz = jx + ox, jz + oz
            alpha = alpha + qa[..., 3 * i + j]
            cx, cz = _rotate(alpha, float(link.center[0]), float(link.center[2]))
            mx, mz, mass = mx + link.mass * (jx + cx), mz + link.mass * (jz + cz), mass + link.mass
    return np.stack([mx / mass, mz / mass], axis=-1)


def lipm_omega(com_height: float) -> float:
    """Natural frequency ``sqrt(g / z_c)`` of the LIPM, 1/s."""
    if com_height <= 0:
        raise ValueError(f"com_height must be > 0 (got {com_height})")
    return float(np.sqrt(G / com_height))


@dataclass(frozen=True)
class PeriodicCoM:
    """Exact periodic LIPM solution ``x(t) = speed·t + x̃(t)`` for ``p(t) = speed·t + p̃(t)``, ``x̃, p̃`` T-periodic.

    Stored as the real Fourier coefficients of ``x̃``; evaluation gives position, velocity and acceleration.
    """

    period: float
    speed: float
    coef: NDArray[np.complex128]  # rfft coefficients of x̃, normalised (x̃ = sum_k Re(c_k e^{i k w0 t}))

    def state(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(x, xd, xdd)`` at times ``t``."""
        ta = np.asarray(t, dtype=float)
        w = 2.0 * np.pi * np.arange(self.coef.size) / self.period
        # the three series as polynomials in z = exp(i·w0·t) (numpy's polyval, Horner's rule): one complex exp per
        # instant instead of one per instant and harmonic
        z = np.exp(1j * (2.0 * np.pi / self.period) * ta)
        x, xd, xdd = polyval(z, np.stack([self.coef, 1j * w * self.coef, -(w**2) * self.coef], axis=1)).real
        return x + self.speed * ta, xd + self.speed, xdd


def periodic_com(zmp: ArrayLike, period: float, speed: float, omega: float) -> PeriodicCoM:
    """Periodic CoM for a ZMP sampled at ``n`` even instants ``t_i = i·period/n`` (``p(t) - speed·t`` periodic).

    Each Fourier mode of the LIPM is solved exactly: ``X_k = omega² P_k / (omega² + (k w0)²)``; the drift
    ``speed·t`` passes through unchanged (its second derivative is zero).
    """
    p = np.asarray(zmp, dtype=float)
    n = p.size
    t = np.arange(n) * period / n
    p_tilde = p - speed * t
    P = np.fft.rfft(p_tilde) / n
    P[1:] *= 2.0
    if n % 2 == 0:
        P[-1] /= 2.0  # the Nyquist term is not doubled
    P = P[: N_HARMONICS + 1]
    k = np.arange(P.size)
    X = omega**2 * P / (omega**2 + (2.0 * np.pi * k / period) ** 2)
    return PeriodicCoM(period=period, speed=speed, coef=X.astype(np.complex128))


@dataclass(frozen=True)
class PiecewiseCoM:
    """LIPM CoM under a piecewise-constant ZMP ``p[k]`` on ``[t0 + k·dt, t0 + (k+1)·dt)``; exact in between."""

    t0: float
    dt: float
    omega: float
    x: NDArray[np.float64]  # (N+1,) CoM at the grid instants
    v: NDArray[np.float64]  # (N+1,)
    p: NDArray[np.float64]  # (N,) ZMP per interval

    @property
    def t_end(self) -> float:
        return self.t0 + self.dt * self.p.size

    def state(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(x, xd, xdd)`` at times ``t`` in ``[t0, t_end]``."""
        ta = np.asarray(t, dtype=float)
        k = np.clip(np.floor((ta - self.t0) / self.dt).astype(int), 0, self.p.size - 1)
        tau = ta - (self.t0 + k * self.dt)
        p = self.p[k]
        ch, sh = np.cosh(self.omega * tau), np.sinh(self.omega * tau)
        dx, v0 = self.x[k] - p, self.v[k]
        x = p + dx * ch + v0 / self.omega * sh
        xd = dx * self.omega * sh + v0 * ch
        return x, xd, self.omega**2 * (x - p)


def _transition_matrices(n: int, dt: float, omega: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Response of the state ``(x, v)`` at every grid instant to each interval's ZMP, from a zero initial state,
    and the free response to the initial state: ``S[k] = Phi_p[k] @ p + Phi_0[k] @ s0``."""
    ch, sh = np.cosh(omega * dt), np.sinh(omega * dt)
    A = np.array([[ch, sh / omega], [omega * sh, ch]])
    B = np.array([1.0 - ch, -omega * sh])
    Phi_p = np.zeros((n + 1, 2, n))
    Phi_0 = np.zeros((n + 1, 2, 2))
    Phi_0[0] = np.eye(2)
    for k in range(n):
        Phi_p[k + 1] = A @ Phi_p[k]
        Phi_p[k + 1, :, k] += B
        Phi_0[k + 1] = A @ Phi_0[k]
    return Phi_p, Phi_0


def transition_com(
    t0: float,
    duration: float,
    omega: float,
    start: tuple[float, float],
    end: tuple[float, float],
    zmp_ref: ArrayLike,
    zmp_lower: ArrayLike,
    zmp_upper: ArrayLike,
    *,
    p_first: float | None = None,
    p_last: float | None = None,
    dt: float = 0.02,
    smooth: float = 2.0,
    label: str = "transition",
) -> PiecewiseCoM:
    """A CoM that goes from state ``start = (x, v)`` to ``end = (x, v)`` in ``duration`` while its ZMP stays inside
    ``[zmp_lower, zmp_upper]`` (per interval) and close to ``zmp_ref``, with ZMP changes penalised by ``smooth``.

    ``p_first``/``p_last`` pin the first/last interval's ZMP (so the acceleration joins the neighbouring motion).
    Raises :class:`GaitError` when the end state cannot be reached within the support polygon.
    """
    n = max(2, round(duration / dt))
    h = duration / n
    ref, lo, hi = (np.broadcast_to(np.asarray(a, dtype=float), (n,)).copy() for a in (zmp_ref, zmp_lower, zmp_upper))
    if np.any(lo > hi):
        raise ValueError("zmp_lower must be <= zmp_upper")
    Phi_p, Phi_0 = _transition_matrices(n, h, omega)
    s0 = np.asarray(start, dtype=float)
    se = np.asarray(end, dtype=float)
    scale = np.array([1.0, 1.0 / omega])  # velocity error in metres of CoM travel
    w_end = 1e4
    rows = [w_end * scale[:, None] * Phi_p[n], np.eye(n), smooth * (np.eye(n, k=1) - np.eye(n))[:-1]]
    rhs = [w_end * scale * (se - Phi_0[n] @ s0), ref, np.zeros(n - 1)]
    for idx, val in ((0, p_first), (n - 1, p_last)):
        if val is not None:
            lo[idx], hi[idx] = val - 1e-9, val + 1e-9
            ref[idx] = val
    sol = lsq_linear(np.vstack(rows), np.concatenate(rhs), bounds=(lo, hi), method="bvls", tol=1e-12)
    p = sol.x
    states = Phi_p @ p + Phi_0 @ s0
    miss = np.abs((states[n] - se) * scale)
    if np.any(miss > 1e-3):
        raise GaitError(
            f"{label}: the CoM cannot reach the walking state within the support polygon in {duration:.2f} s "
            f"(misses by {1000 * float(np.max(miss)):.1f} mm); lengthen it or shorten the stride"
        )
    return PiecewiseCoM(t0=t0, dt=h, omega=omega, x=states[:, 0], v=states[:, 1], p=p)
