"""The MuJoCo simulation of the biped: named physics accessors, reset to standing, stepping, blow-up detection.

Tasks (the spline walk, the RL environment, the ROS node) read the physics only through these accessors, in the
spirit of dm_control's ``Physics`` classes: nothing outside this module indexes ``qpos`` by hand.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.geometry import BOX_CORNERS
from biped.robot.mjcf import (
    Mount,
    build_model,
    joint_dof_indices,
    joint_qpos_indices,
    servo_ctrl_slices,
)
from biped.terrain.build import PATCH_PREFIX, is_ground
from biped.terrain.spec import FLAT, Terrain

BLOW_UP_WARNINGS = [
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
]

#: What the foot-wrench scratch copy takes from the run: everything ``mj_forward`` reads (state, controls, warm start).
_WRENCH_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

#: A foot is in contact when its touch sensor reads more than this normal force, N.
CONTACT_THRESHOLD_N = 1.0


def _as_slice(indices: NDArray[np.int_]) -> slice | NDArray[np.int_]:
    """Consecutive indices as a slice (indexing with one is several times faster than with an index array)."""
    i = np.asarray(indices)
    if i.size and (np.diff(i) == 1).all():
        return slice(int(i[0]), int(i[-1]) + 1)
    return i


def sensor_slices(model: mujoco.MjModel) -> dict[str, slice]:
    """Where the IMU's and the CoM's sensors lie in ``sensordata``."""
    names_ = (names.IMU_QUAT, names.IMU_GYRO, names.IMU_ACCEL, names.COM_POS, names.COM_VEL)
    return {n: slice(model.sensor(n).adr[0], model.sensor(n).adr[0] + model.sensor(n).dim[0]) for n in names_}


def ground_contact_adr(model: mujoco.MjModel) -> NDArray[np.int_]:
    """``sensordata`` addresses of the ground-contact sensors of every link but the feet."""
    return np.array([model.sensor(names.ground_contact_sensor(n)).adr[0] for n in names.NON_FOOT_LINKS])


def judge_fall(
    finite: bool,
    other_body_on_ground: bool,
    height: float,
    roll_pitch: tuple[float, float],
    min_height: float,
    max_height: float,
    max_tilt: float,
) -> str | None:
    """The one fall test, on any engine's readings: why the robot counts as fallen, or None while it stands (see
    :meth:`Simulator.fall_reason`). ``height``: the waist's above the ground under it, m."""
    if not finite:
        return "physics blew up (NaN/inf state)"
    if other_body_on_ground:
        return "a body other than a foot touched the ground"
    if not min_height <= height <= max_height:
        return f"waist height {height:.3f} m outside [{min_height:.3f}, {max_height:.3f}] m"
    tilt = max(abs(roll_pitch[0]), abs(roll_pitch[1]))
    if tilt > max_tilt:
        return f"waist tilted {tilt:.2f} rad (limit {max_tilt} rad)"
    return None


class Simulator:
    """One robot in one MuJoCo world."""

    engine = "mujoco"

    def __init__(
        self,
        robot: RobotConfig,
        mount: Mount = "planar",
        model: mujoco.MjModel | None = None,
        terrain: Terrain | None = None,
        gains: PIDGains | None = None,
    ) -> None:
        self.robot = robot
        self.mount: Mount = mount
        #: The ground (:mod:`biped.terrain`): the fall test measures the waist height above it.
        self.terrain: Terrain = FLAT if terrain is None else terrain
        self.model = build_model(robot, mount, self.terrain, gains) if model is None else model
        self.data = mujoco.MjData(self.model)
        self._bind_views()
        self.qadr = _as_slice(joint_qpos_indices(self.model))
        self.dofadr = _as_slice(joint_dof_indices(self.model))
        self.waist_id = self.model.body(names.WAIST).id
        self.floor_id = self.model.geom(names.FLOOR).id
        geom_names = [self.model.geom(i).name for i in range(self.model.ngeom)]
        #: Every geom of the ground, and those of them whose friction follows :meth:`set_friction`.
        self.ground_ids = np.array([i for i, n in enumerate(geom_names) if is_ground(n)])
        self._floor_friction_ids = np.array([i for i in self.ground_ids if not geom_names[i].startswith(PATCH_PREFIX)])
        self._is_ground = np.zeros(self.model.ngeom, dtype=bool)
        self._is_ground[self.ground_ids] = True
        self._flat = self.terrain.is_flat
        self._servo_ff = servo_ctrl_slices(self.model)[2]
        self.foot_geom_ids = np.array([self.model.geom(f"{names.foot_name(s)}_geom").id for s in names.SIDES])
        #: Each foot box's 8 corners in its own frame, m (for :meth:`lowest_foot_point`).
        self._foot_corners = [BOX_CORNERS * self.model.geom_size[g] for g in self.foot_geom_ids]
        self.sole_site_ids = np.array([self.model.site(names.sole_site(s)).id for s in names.SIDES])
        self._touch_adr = np.array([self.model.sensor(names.touch_sensor(s)).adr[0] for s in names.SIDES])
        self._ground_contact_adr = ground_contact_adr(self.model)
        self._sensor = sensor_slices(self.model)
        #: Scratch copy for :meth:`foot_wrenches`, so that reading the contact forces leaves ``data`` untouched;
        #: made at the first call (training never reads wrenches: its envs need not carry a second MjData).
        self._wrench_scratch: tuple[mujoco.MjData, NDArray[np.float64]] | None = None

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot now (a payload or a mass draw included), kg."""
        return float(self.model.body_subtreemass[self.waist_id])

    # ------------------------------------------------------------------ time
    @property
    def dt(self) -> float:
        """Physics timestep, s."""
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def _bind_views(self) -> None:
        """Views of MjData's arrays, taken once (MjData never reallocates them): each attribute access through the
        bindings makes a new view, about a microsecond, and the env's step reads dozens of them."""
        d = self.data
        self._qpos, self._qvel, self._qacc, self._sensordata = d.qpos, d.qvel, d.qacc, d.sensordata
        self._xpos, self._xquat, self._cvel, self._site_xpos = d.xpos, d.xquat, d.cvel, d.site_xpos
        self._warnings = d.warning.number

    def __setstate__(self, state: dict[str, object]) -> None:
        """A copy or unpickled Simulator takes its views again from its own MjData: the copied arrays are no longer
        views of it (a ``copy.deepcopy`` of an env would read the state it was copied in for ever)."""
        self.__dict__.update(state)
        self._bind_views()

    # ------------------------------------------------------------------ state accessors
    def joint_pos(self) -> NDArray[np.float64]:
        """Actuated joint angles in :data:`names.JOINT_NAMES` order, rad."""
        return self._qpos[self.qadr].copy()

    def joint_vel(self) -> NDArray[np.float64]:
        return self._qvel[self.dofadr].copy()

    def joint_torque(self) -> NDArray[np.float64]:
        """Motor torque on each joint in the last step (drive plus back-EMF, after the current limit), N·m."""
        return self.data.qfrc_actuator[self.dofadr].copy()

    def waist_pos(self) -> NDArray[np.float64]:
        """Waist origin (hip axis midpoint) in the world, m."""
        return self._xpos[self.waist_id].copy()

    def waist_quat(self) -> NDArray[np.float64]:
        """Waist orientation quaternion (w, x, y, z)."""
        return self._xquat[self.waist_id].copy()

    def waist_rpy(self) -> NDArray[np.float64]:
        """Waist roll, pitch, yaw (ZYX Euler), rad; + pitch = nose down (rotation about +y)."""
        w, x, y, z = self._xquat[self.waist_id].tolist()  # Python floats: math on them is the fastest here
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return np.array([roll, pitch, yaw])

    def waist_linvel(self) -> NDArray[np.float64]:
        """Waist origin velocity in the world frame, m/s."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.waist_id, vel, 0)
        return vel[3:].copy()

    def waist_angvel(self) -> NDArray[np.float64]:
        """Waist angular velocity in the world frame, rad/s (the rotational part of MuJoCo's ``cvel``)."""
        return self._cvel[self.waist_id, :3].copy()

    def imu(self) -> dict[str, NDArray[np.float64]]:
        """Waist IMU: orientation quaternion, gyro (rad/s) and accelerometer (m/s²), sensor frame."""
        s = self.data.sensordata
        return {
            "quat": s[self._sensor[names.IMU_QUAT]].copy(),
            "gyro": s[self._sensor[names.IMU_GYRO]].copy(),
            "accel": s[self._sensor[names.IMU_ACCEL]].copy(),
        }

    def com_pos(self) -> NDArray[np.float64]:
        """Whole-robot centre of mass in the world, m."""
        return self._sensordata[self._sensor[names.COM_POS]].copy()

    def com_vel(self) -> NDArray[np.float64]:
        return self._sensordata[self._sensor[names.COM_VEL]].copy()

    def foot_forces(self) -> NDArray[np.float64]:
        """Normal contact force under each foot (left, right), N."""
        return self._sensordata[self._touch_adr]

    def foot_contacts(self) -> NDArray[np.bool_]:
        """Whether each foot (left, right) touches the ground."""
        return self.foot_forces() > CONTACT_THRESHOLD_N

    def foot_wrenches(self) -> NDArray[np.float64]:
        """Net wrench of the floor on each foot (left, right), ``(2, 6)``: force (N) and torque (N·m) about the foot's
        sole site, both in the world frame, summed over every contact of the foot with the floor.

        After :meth:`advance` the contacts describe the new state but ``efc_force`` still holds the forces of the
        step just taken (``mj_step1`` rebuilds the contacts, not their forces), so the wrench is computed on a
        scratch copy of the state after ``mj_forward``: the run itself is untouched (its touch sensors and warm
        start stay as they were). Each contact's force comes from ``mujoco.mj_contactForce`` in the contact frame
        (normal first), is rotated to the world by the contact frame and taken about the site as ``r x f`` (plus any
        torsional or rolling torque of the contact). MuJoCo's contact force acts on ``geom2`` along the normal
        (which points from ``geom1`` to ``geom2``), so it is negated when the foot is ``geom1``.
        """
        m, spec = self.model, _WRENCH_STATE
        if self._wrench_scratch is None:
            self._wrench_scratch = (mujoco.MjData(m), np.zeros(mujoco.mj_stateSize(m, spec)))
        d, state = self._wrench_scratch
        mujoco.mj_getState(m, self.data, state, spec)
        mujoco.mj_setState(m, d, state, spec)
        mujoco.mj_forward(m, d)
        out = [[0.0] * 6 for _ in names.SIDES]
        if d.ncon == 0:
            return np.array(out)
        # Python floats: a handful of contacts, so this beats numpy calls (np.cross alone costs tens of µs).
        ground, feet = self._is_ground, self.foot_geom_ids.tolist()
        sites = d.site_xpos[self.sole_site_ids].tolist()
        con, f6 = d.contact, np.zeros(6)
        contacts = zip(con.geom.tolist(), con.frame.tolist(), con.pos.tolist(), strict=True)
        for i, ((g1, g2), frame, pos) in enumerate(contacts):
            foot = g2 if ground[g1] else g1 if ground[g2] else -1
            if foot not in feet:
                continue
            k = feet.index(foot)
            mujoco.mj_contactForce(m, d, i, f6)
            sign = 1.0 if g2 == foot else -1.0
            fn, f1, f2, tn, t1, t2 = (sign * v for v in f6.tolist())
            nx, ny, nz, ax, ay, az, bx, by, bz = frame  # rows: normal, tangent 1, tangent 2 (world)
            fx, fy, fz = nx * fn + ax * f1 + bx * f2, ny * fn + ay * f1 + by * f2, nz * fn + az * f1 + bz * f2
            rx, ry, rz = (c - o for c, o in zip(pos, sites[k], strict=True))  # site -> contact
            w = out[k]
            w[0] += fx
            w[1] += fy
            w[2] += fz
            w[3] += ry * fz - rz * fy + nx * tn + ax * t1 + bx * t2
            w[4] += rz * fx - rx * fz + ny * tn + ay * t1 + by * t2
            w[5] += rx * fy - ry * fx + nz * tn + az * t1 + bz * t2
        return np.array(out)

    def sole_positions(self) -> NDArray[np.float64]:
        """World position of each sole point (left, right), shape (2, 3), m."""
        return self._site_xpos[self.sole_site_ids]

    def non_foot_ground_contact(self) -> bool:
        """True when any robot link other than a foot touches the ground (a fall): the links' ground-contact sensors,
        computed with the positions (:func:`biped.robot.mjcf.build_spec`)."""
        return bool(self._sensordata[self._ground_contact_adr].any())

    def fall_reason(
        self,
        min_height: float,
        max_height: float = np.inf,
        max_tilt: float = 1.0,
        rpy: NDArray[np.float64] | None = None,
    ) -> str | None:
        """Why the robot counts as fallen now, or None while it stands: the physics blew up, a body other than a
        foot touches the ground, the waist height above the ground under it (m) leaves ``[min_height,
        max_height]``, or its roll or pitch exceeds ``max_tilt`` (rad). The one fall test of the spline walk and the
        RL environment. ``rpy``: the current :meth:`waist_rpy`, if the caller has it already."""
        if not self.is_finite():
            return judge_fall(False, False, 0.0, (0.0, 0.0), min_height, max_height, max_tilt)
        z = float(self._xpos[self.waist_id, 2])
        if not self._flat:
            x, y = self._xpos[self.waist_id, :2].tolist()
            z -= float(self.terrain.height(x, y))
        roll, pitch, _ = (self.waist_rpy() if rpy is None else rpy).tolist()
        return judge_fall(True, self.non_foot_ground_contact(), z, (roll, pitch), min_height, max_height, max_tilt)

    def is_finite(self) -> bool:
        """False once the physics has blown up since the last :meth:`reset`.

        MuJoCo itself catches NaN, inf or huge values in qpos/qvel/qacc and silently resets the state to the model's
        defaults, raising a warning counter; so a finite state alone proves nothing: the counters are checked too.
        """
        w = self._warnings
        if any(w[i] for i in BLOW_UP_WARNINGS):
            return False
        # a sum is finite only if every element is (NaN and inf propagate; MuJoCo resets any value beyond 1e10, so
        # a sum of finite values cannot overflow), and is one C call
        return math.isfinite(self._qacc.sum()) and math.isfinite(self._qvel.sum()) and math.isfinite(self._qpos.sum())

    def render_qpos(self) -> NDArray[np.float64]:
        """The state to draw (:mod:`biped.sim.render`): ``qpos``."""
        return self._qpos.copy()

    @property
    def render_model(self) -> mujoco.MjModel:
        """The model that draws :meth:`render_qpos`."""
        return self.model

    # ------------------------------------------------------------------ modification
    def push_waist(self, force_x: float) -> None:
        """A horizontal force on the waist's centre of mass from the next step on, N (0 ends it)."""
        self.data.xfrc_applied[self.waist_id, 0] = force_x

    @property
    def friction(self) -> float:
        return float(self.model.geom_friction[self.floor_id, 0])

    def set_friction(self, mu: float) -> None:
        """Sliding friction of the ground (which decides every foot contact: the ground has contact priority),
        except patches of a terrain's own friction."""
        if not (np.isfinite(mu) and mu > 0):
            raise ValueError(f"friction must be a finite number > 0 (got {mu})")
        self.model.geom_friction[self._floor_friction_ids, 0] = mu

    def reset(self, q_joints: ArrayLike | None = None, x: float = 0.0, pitch: float = 0.0) -> None:
        """Zero velocities, controls and time, set joint angles and waist pitch, and set the waist height so that
        the lowest corner of either foot touches the floor: no penetration, whatever the pose (the feet are flat
        when ``sum(q_leg) == pitch`` for both legs)."""
        self.place(q_joints, x, pitch)
        self.data.qfrc_actuator[:] = 0.0  # no step taken, no motor torque (as the PyBullet engine reads)
        self.forward()

    def place(self, q_joints: ArrayLike | None = None, x: float = 0.0, pitch: float = 0.0) -> None:
        """The positions of :meth:`reset` (MuJoCo's defaults otherwise, kinematics only): what a batch reset copies."""
        mujoco.mj_resetData(self.model, self.data)
        q = np.zeros(names.N_JOINTS) if q_joints is None else np.asarray(q_joints, dtype=float)
        self.data.qpos[self.qadr] = q
        zi = 1 if self.mount == "planar" else 2  # qpos index of the waist height
        if self.mount == "planar":
            self.data.qpos[0] = x
            self.data.qpos[2] = pitch
        else:
            self.data.qpos[:3] = [x, 0.0, 0.0]
            self.data.qpos[3:7] = [np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0]
        mujoco.mj_kinematics(self.model, self.data)
        self.data.qpos[zi] -= self.lowest_foot_point()

    def lowest_foot_point(self) -> float:
        """Height of the lowest corner of the two foot boxes, m (negative: inside the floor). Needs current
        kinematics."""
        d, lowest = self.data, np.inf
        for g, corners in zip(self.foot_geom_ids, self._foot_corners, strict=True):
            z = d.geom_xpos[g, 2] + corners @ d.geom_xmat[g].reshape(3, 3)[2]
            lowest = min(lowest, float(z.min()))
        return lowest

    def forward(self) -> None:
        """Recompute every derived quantity after editing ``data.qpos``/``qvel`` by hand, but the motor torque:
        :meth:`joint_torque` stays the last step's. ``mj_forward`` would evaluate the servos at the edited state and
        the current ctrl (after :meth:`reset`, ctrl = 0: a reference of 0 rad, the stall torque on every bent joint),
        a torque no step applied. ``mj_step2`` computes ``qfrc_actuator`` afresh, so the physics is unchanged."""
        last = self.data.qfrc_actuator.copy()
        mujoco.mj_forward(self.model, self.data)
        self.data.qfrc_actuator[:] = last

    def step(self, command: ArrayLike, n: int = 1) -> None:
        """Hold the servos' torque feed-forwards (N·m) for ``n`` physics steps: with zero servo gains
        (:func:`~biped.robot.mjcf.set_servo_gains`), a voltage (PWM) command in units of stall torque, less the
        motor's back-EMF, within its limits.
        :class:`biped.control.servo.JointServos` drives the servos as position servos instead."""
        self.data.ctrl[self._servo_ff] = command
        self.advance(n)

    def advance(self, n: int = 1) -> None:
        """``n`` physics steps with the current controls, in three C calls whatever ``n``.

        ``mj_step2`` (actuation, constraint forces, integration), ``n - 1`` full ``mj_step``, then ``mj_step1``
        (kinematics, contacts, position and velocity sensors of the new state): the same physics and cost as ``n``
        ``mj_step``, but afterwards body and site poses, the CoM and the contacts describe the *new* state, matching
        ``qpos`` (after a plain ``mj_step`` they lag it by one step). The touch sensors and ``qfrc_actuator``,
        computed with the forces, describe the step just taken. Requires a forwarded state, which :meth:`reset` and
        :meth:`forward` leave.
        """
        if n < 1:
            raise ValueError(f"n must be >= 1 physics step (got {n})")
        mujoco.mj_step2(self.model, self.data)
        if n > 1:
            mujoco.mj_step(self.model, self.data, nstep=n - 1)
        mujoco.mj_step1(self.model, self.data)
