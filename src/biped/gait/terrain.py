"""The spline gait on known terrain (slopes, stairs): footholds and swing curves follow the ground, the waist stays
level and rides the ground's mean height, through the same IK and workspace checks as the flat walk.

How it differs from the flat walk (:func:`biped.gait.generator.make_gait`):

- **Footholds**: the flat walk's footholds (same x), each at the ground's height under the sole point and pitched
  with the ground (on a slope the whole sole lies on it). The robot starts at ``x_offset`` on the flat approach,
  chosen so that no sole straddles a step edge or the slope's kink (the largest margin within half a step).
  On stairs the stride is the flat gait's if its footholds fit the treads, else two treads per cycle (one tread
  per step), else one; the first that fits and is reachable wins.
- **Swing**: from the old to the new foothold height, climbing in the first 40 % of the swing when stepping up,
  descending in the last 40 % when stepping down, plus the gait's ``step_height`` of clearance; a dense check
  proves the sole clears every step edge on the way.
- **Waist**: level (the gait's ``waist_pitch``) at the gait's hip height above the ground's mean height over one step
  around the planned CoM (a ramp up a staircase, the incline itself on a slope).
- **Reference**: one clamped cubic spline through IK keyframes of the whole walk (the terrain is not periodic).
  The CoM plan is the flat walk's (LIPM with its whole-body ZMP correction): on these grades the CoM's vertical
  motion is slow, and what is left the PID absorbs.

An unreachable terrain (a step too high, a tread too short) raises :class:`biped.errors.GaitError` before any
simulation, naming the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from biped.errors import GaitError, UnreachableError
from biped.gait.generator import Gait, PlannedWalk, make_gait
from biped.gait.params import GaitParams
from biped.gait.plan import CartesianState, WalkPlan, ZmpCorrection, phase_keyframe_times
from biped.gait.spline import Keyframes, clamped_spline
from biped.gait.swing import swing_height, swing_progress
from biped.kinematics.ik import check_joint_limits
from biped.robot.config import RobotConfig
from biped.robot.names import N_JOINTS
from biped.terrain.spec import START, Slope, Stairs, Terrain

#: Least distance between a sole and a step edge (or the slope's kink) at a foothold, m.
EDGE_MARGIN = 0.01
#: Least clearance of the swinging sole above the ground away from its two footholds, m.
SWING_CLEARANCE = 0.005
#: ... within this distance of a step edge, m; elsewhere it must only stay out of the ground (by this tolerance).
EDGE_ZONE = 0.02
PENETRATION_TOL = 0.0005
#: Share of the swing over which the foot climbs (stepping up) or descends (stepping down).
VERTICAL_SHARE = 0.4
#: Spacing of the dense reach and clearance checks of a terrain walk, s.
TERRAIN_CHECK_INTERVAL = 0.01
#: Hip-height reductions tried on stairs when the stride a tread needs is out of reach, m.
STAIR_HIP_DROPS = (0.0, 0.02, 0.04)
_GRID = 0.0025  # m, resolution of the ground's running mean


class TerrainPlan(WalkPlan):
    """A :class:`WalkPlan` whose feet and waist follow ``terrain``; plan coordinates are world x minus
    ``x_offset`` (the robot's start)."""

    def __init__(
        self,
        robot: RobotConfig,
        gait: GaitParams,
        n_cycles: int,
        terrain: Terrain,
        x_offset: float,
        correction: ZmpCorrection | None = None,
    ) -> None:
        super().__init__(robot, gait, n_cycles, correction)
        self.terrain, self.x_offset = terrain, x_offset
        xs = np.arange(-1.0, self.x_final + 2.0, _GRID)
        self._mean_x, self._mean_z = xs, _running_mean(terrain.height(xs + x_offset), round(self.s / 2 / _GRID))

    def ground(self, x: ArrayLike) -> NDArray[np.float64]:
        """Ground height under plan x, m."""
        return self.terrain.height(np.asarray(x, dtype=float) + self.x_offset)

    def ground_pitch(self, x: ArrayLike) -> NDArray[np.float64]:
        return self.terrain.pitch(np.asarray(x, dtype=float) + self.x_offset)

    def waist_height(self, com_x: ArrayLike) -> NDArray[np.float64]:
        """The gait's hip height above the ground's mean over one step around ``com_x``, m."""
        mean = np.interp(np.asarray(com_x, dtype=float), self._mean_x, self._mean_z)
        out: NDArray[np.float64] = self.gait.hip_height(self.robot) + mean
        return out

    def terrain_feet(
        self, t: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Sole x, height and world pitch of both feet at world times ``t`` (``[n, 2]`` each)."""
        fx, _ = self._feet(self.swings, t, 0.0, (0.0, 0.0))
        fz = self.ground(fx)
        pitch = -self.ground_pitch(fx)
        h = self.gait.step_height
        for sw in self.swings:
            during = (t > sw.t_lift) & (t < sw.t_touch)
            if not during.any():
                continue
            ph = (t[during] - sw.t_lift) / (sw.t_touch - sw.t_lift)
            z0, z1 = float(self.ground(sw.x_from)), float(self.ground(sw.x_to))
            if z1 >= z0:
                v = swing_progress(np.clip(ph / VERTICAL_SHARE, 0.0, 1.0))
            else:
                v = swing_progress(np.clip((ph - (1.0 - VERTICAL_SHARE)) / VERTICAL_SHARE, 0.0, 1.0))
            fz[during, sw.foot] = z0 + (z1 - z0) * v + swing_height(ph, h)
            p0, p1 = -float(self.ground_pitch(sw.x_from)), -float(self.ground_pitch(sw.x_to))
            pitch[during, sw.foot] = p0 + (p1 - p0) * swing_progress(ph)
        return fx, fz, pitch

    def world_state(self, t: ArrayLike) -> CartesianState:
        ta = np.atleast_1d(np.asarray(t, dtype=float))
        fx, fz, foot_pitch = self.terrain_feet(ta)
        cx, zmp = self.world_com(ta)
        wz = self.waist_height(cx)
        wx = self._solve_waist(fx, fz, cx, wz, foot_pitch)
        return CartesianState(
            t=ta,
            foot_x=fx,
            foot_z=fz,
            com_x=cx,
            waist_x=wx,
            waist_z=wz,
            pitch=np.full(ta.shape, self.gait.waist_pitch),
            zmp=zmp,
            foot_pitch=foot_pitch,
        )

    def keyframe_times(self) -> NDArray[np.float64]:
        bounds = {0.0, self.gait.start_duration, self.t_end}
        for sw in self.swings:
            bounds |= {sw.t_lift, sw.t_touch}
        return phase_keyframe_times(sorted(bounds), self.gait.keyframe_interval)

    def angles(self, st: CartesianState) -> NDArray[np.float64]:
        """Joint angles of a state; :class:`UnreachableError` where the legs cannot reach."""
        return self.joint_angles(
            st.foot_x, st.foot_z, st.waist_x, st.waist_z, st.pitch, check=True, foot_pitch=st.foot_pitch
        )


def _running_mean(z: NDArray[np.float64], half: int) -> NDArray[np.float64]:
    """Mean of ``z`` over ``2·half + 1`` samples around each (the ends padded with their own value)."""
    half = max(1, half)
    padded = np.concatenate([np.full(half, z[0]), z, np.full(half, z[-1])])
    c = np.concatenate([[0.0], np.cumsum(padded)])
    out: NDArray[np.float64] = (c[2 * half + 1 :] - c[: -2 * half - 1]) / (2 * half + 1)
    return out


@dataclass(frozen=True)
class WorldReference:
    """Joint references of a non-periodic walk: one spline over ``[0, t_end]``, the last pose after it."""

    spline: CubicSpline
    t_end: float

    def __call__(self, t: ArrayLike, nu: int = 0) -> NDArray[np.float64]:
        ta = np.asarray(t, dtype=float)
        flat = np.atleast_1d(ta).ravel()
        out = self.spline(np.clip(flat, 0.0, self.t_end), nu)
        if nu > 0:
            out[(flat > self.t_end) | (flat < 0.0)] = 0.0
        result: NDArray[np.float64] = out.reshape((*ta.shape, N_JOINTS))
        return result


@dataclass(frozen=True)
class TerrainGait(PlannedWalk):
    """A walk planned for a known terrain (the same interface as :class:`biped.gait.generator.Gait` where the
    walk and the metrics need it)."""

    params: GaitParams
    plan: TerrainPlan
    reference: WorldReference
    terrain: Terrain
    edge_margin: float  # least distance of a foothold's sole to a step edge or kink, m

    @property
    def x_offset(self) -> float:
        return self.plan.x_offset

    @property
    def footholds(self) -> NDArray[np.float64]:
        """Planned touchdowns ``[M, 3]``: time, foot, sole x in the world."""
        f = self.plan.footholds.copy()
        f[:, 2] += self.x_offset
        return f


def _edges(terrain: Terrain) -> NDArray[np.float64]:
    """Where a sole must not rest: the step edges, or the slope's kink."""
    if isinstance(terrain, Stairs):
        return terrain.edges
    return np.array([START])


def _best_offset(
    robot: RobotConfig, footholds_x: NDArray[np.float64], edges: NDArray[np.float64], step: float
) -> tuple[float, float]:
    """The start x (on the approach) that keeps every foothold's sole farthest from the edges, and that margin."""
    d = robot.dimensions
    heel, toe = d.heel_length, d.foot_length - d.heel_length
    top = START - toe - EDGE_MARGIN  # the standing feet stay on the approach
    candidates = np.arange(top - step, top + 1e-9, 0.001)
    soles = footholds_x[None, :] + candidates[:, None]  # (n_cand, n_footholds)
    near = edges[(edges > candidates.min() - 1.0) & (edges < soles.max() + 1.0)]
    if near.size == 0:
        return float(top), math.inf
    # distance of each sole interval [x - heel, x + toe] to each edge (negative: the edge is under the sole)
    lo, hi = soles[..., None] - heel, soles[..., None] + toe
    gap = np.maximum(near - hi, lo - near)
    margin = gap.min(axis=(1, 2))
    i = int(np.argmax(margin))
    return float(candidates[i]), float(margin[i])


def _candidate_gaits(robot: RobotConfig, base: GaitParams, terrain: Terrain) -> list[GaitParams]:
    """The gaits to try, in order: the base gait; on stairs, one tread per step, then two steps per tread, each
    also with the hips lower (a longer reach)."""
    if not isinstance(terrain, Stairs):
        return [base]
    out = [base]
    for stride in (2.0 * terrain.step_depth, terrain.step_depth):
        if abs(stride - base.stride_length) < 1e-9 or stride > 1.0:
            continue
        for drop in STAIR_HIP_DROPS:
            lower = base.hip_height_ratio - drop / robot.leg_length
            out.append(base.model_copy(update={"stride_length": stride, "hip_height_ratio": lower}))
    return out


def _plan_terrain(
    robot: RobotConfig, gait: GaitParams, duration: float, terrain: Terrain, flats: dict[str, Gait | GaitError]
) -> tuple[TerrainPlan, float]:
    """The terrain plan of one candidate gait (workspace, foothold margins); GaitError if it does not fit.
    ``flats`` caches the flat walks (with their whole-body ZMP correction) by gait."""
    key = gait.model_dump_json()
    if key not in flats:
        try:
            flats[key] = make_gait(robot, gait, duration)  # checks the workspace of the flat cycle
        except GaitError as err:
            flats[key] = err
    got = flats[key]
    if isinstance(got, GaitError):
        raise got
    flat = got.plan
    offset, margin = _best_offset(robot, flat.footholds[:, 2], _edges(terrain), flat.s / 2)
    # on stairs a sole keeps off the edges; on a slope it may end exactly at the kink (the soles tile the floor)
    need = EDGE_MARGIN if isinstance(terrain, Stairs) else -1e-6
    if margin < need:
        raise GaitError(f"a sole comes within {margin:+.3f} m of a step edge (needs {EDGE_MARGIN} m)")
    return TerrainPlan(robot, gait, flat.n_cycles, terrain, offset, flat.correction), margin


def _check_swings(plan: TerrainPlan, st: CartesianState) -> None:
    """Raise GaitError when a swinging sole (its heel-to-toe line, sampled every 5 mm) of the planned states ``st``
    dips into the ground, or passes a step edge with less than :data:`SWING_CLEARANCE`."""
    d = plan.robot.dimensions
    t, fx, fz, pitch = st.t, st.foot_x, st.foot_z, st.foot_pitch
    assert pitch is not None  # a terrain plan's states carry the soles' pitch
    along = np.linspace(-d.heel_length, d.foot_length - d.heel_length, 31)
    edges = plan.terrain.edges if isinstance(plan.terrain, Stairs) else np.zeros(0)
    for sw in plan.swings:
        i = np.flatnonzero((t > sw.t_lift) & (t < sw.t_touch))
        if i.size == 0:
            continue
        x = fx[i, sw.foot][:, None] + along[None, :] * np.cos(pitch[i, sw.foot])[:, None]
        z = fz[i, sw.foot][:, None] - along[None, :] * np.sin(pitch[i, sw.foot])[:, None]
        clearance = z - plan.ground(x)
        near_edge = np.zeros(x.shape, dtype=bool)
        for e in edges - plan.x_offset:
            near_edge |= np.abs(x - e) < EDGE_ZONE
        bad = (clearance < -PENETRATION_TOL) | (near_edge & (clearance < SWING_CLEARANCE))
        if bad.any():
            k = np.unravel_index(int(np.argmax(bad)), bad.shape)
            raise GaitError(
                f"the swinging sole passes {clearance[k] * 1000:.1f} mm above the ground at x = "
                f"{float(x[k]) + plan.x_offset:.3f} m (needs {SWING_CLEARANCE * 1000:.0f} mm over a step edge): "
                "raise step_height"
            )


def _max_walkable(
    robot: RobotConfig, gait: GaitParams, duration: float, terrain: Slope | Stairs, flats: dict[str, Gait | GaitError]
) -> float:
    """The largest step height (stairs) or slope angle (slopes) of ``terrain``'s kind the gait reaches, with the same
    sign and tread."""
    value0 = terrain.step_height if isinstance(terrain, Stairs) else terrain.angle

    def walkable(value: float) -> bool:
        v = math.copysign(value, value0)
        t = Stairs(v, terrain.step_depth) if isinstance(terrain, Stairs) else Slope(v)
        try:
            _build(robot, gait, duration, t, flats)
        except GaitError:
            return False
        return True

    hi = abs(value0)
    lo = 0.0
    for _ in range(6):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if walkable(mid) else (lo, mid)
    return lo


def _build(
    robot: RobotConfig, gait: GaitParams, duration: float, terrain: Terrain, flats: dict[str, Gait | GaitError]
) -> TerrainGait:
    problems = []
    for g in _candidate_gaits(robot, gait, terrain):
        try:
            plan, margin = _plan_terrain(robot, g, duration, terrain, flats)
            t_keys = plan.keyframe_times()
            keys = Keyframes(t=t_keys, q=plan.angles(plan.world_state(t_keys)))
            dense = np.arange(0.0, plan.t_end + TERRAIN_CHECK_INTERVAL, TERRAIN_CHECK_INTERVAL)
            reference = WorldReference(clamped_spline(keys, np.zeros(N_JOINTS), np.zeros(N_JOINTS)), plan.t_end)
            check_joint_limits(robot, reference(dense).reshape(-1, 2, 3))
            dense_state = plan.world_state(dense)
            plan.angles(dense_state)
            _check_swings(plan, dense_state)
        except (GaitError, UnreachableError) as err:
            problems.append(f"stride {g.stride_length:g} m: {err}")
            continue
        return TerrainGait(g, plan, reference, terrain, margin)
    raise GaitError(f"{terrain} cannot be walked with this gait: " + "; ".join(problems))


def terrain_gait(robot: RobotConfig, gait: GaitParams, duration: float, terrain: Terrain) -> TerrainGait:
    """Plan ``gait`` over ``terrain`` (a slope or stairs) for ``duration`` s (module docstring). Raises
    :class:`GaitError` naming the largest walkable step height or slope angle when the terrain is out of reach."""
    if not isinstance(terrain, Slope | Stairs):
        raise GaitError(f"a gait is planned only for slopes and stairs, not {terrain.kind}: walk it blind")
    flats: dict[str, Gait | GaitError] = {}
    try:
        return _build(robot, gait, duration, terrain, flats)
    except GaitError as err:
        what = _limit_field(terrain)
        unit = next(p.unit for p in terrain.params if p.name == what)
        limit = _max_walkable(robot, gait, duration, terrain, flats)
        reach = f"up to {limit:.3g} {unit}" if limit > 0 else "nothing"
        raise GaitError(f"{err} (with this gait and depth, {terrain.kind} {what} reaches {reach})") from None


def _limit_field(terrain: Slope | Stairs) -> str:
    """The parameter whose largest walkable value an unwalkable terrain's error names."""
    return "step_height" if isinstance(terrain, Stairs) else "angle"
