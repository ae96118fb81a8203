"""The biped in PyBullet, a second physics engine for sim-to-sim checks beside MuJoCo (:mod:`biped.sim.simulator`).

The robot is the exported URDF (:func:`biped.robot.urdf.to_urdf`, the file ROS loads), with the lab boom of the
``planar`` mount put above its root: a fixed ``boom`` base and three joints (x slide, z slide, pitch hinge) to the
waist, as MuJoCo's planar mount does. PyBullet gives a link without ``<inertial>`` a mass of 1 kg, so the sole frames
(massless in the URDF) get an explicit zero ``<inertial>`` in Bullet's copy, and Bullet's default velocity damping
of every multibody (0.04 /s) is turned off; every other mass, inertia, joint limit and damping is the file's. The
floor is a plane whose friction is the robot config's (Bullet multiplies the two bodies' coefficients, so the feet
are given 1). Robot links collide only with the floor, as in MuJoCo.

:class:`BulletSimulator` has the accessors of :class:`~biped.sim.simulator.Simulator` that the spline walk, the
environments and :class:`~biped.sim.trajectory.TrajectoryRecorder` read, with the same names, frames and units, so
they run on either engine unchanged. :class:`BulletServos` is :class:`~biped.control.servo.JointServos` for this
engine: the law of MuJoCo's ``dcmotor`` servo (Table II PID in torque space with the back-EMF on the velocity
error, the integral clamped, supply voltage and current limits), evaluated at every 1-kHz physics step in Python and
applied as joint torques.

Where the engines differ by construction (docs/sim2sim.md measures what it does to the walk):

- **no armature**: Bullet's articulated bodies have no reflected rotor inertia; in MuJoCo each joint carries the
  servo's 0.0107 kg·m² (the foot alone has 0.0007 kg·m² about the ankle). Emulating it with an extra torque
  ``−A·q̈`` from the predicted accelerations made the walk fall at the first touchdown, so Bullet runs without it;
- **the PID's velocity terms are integrated semi-implicitly by hand**: with an explicit D term and no armature the
  ankle's kd = 8 N·m·s/rad on a 0.0007 kg·m² foot is unstable at any practical step (a spike with an explicit PID
  fell within 2 s at 1, 2 and 5 kHz), so every step predicts the accelerations from
  ``(M + h·D) q̈ = τ₀ − c + Jᵀλ`` with ``J q̈ = 0``: Bullet's own mass matrix ``M`` and bias forces ``c``
  (gravity, Coriolis), ``D`` the servo torque's slope against joint velocity (kd plus the back-EMF), ``J`` the
  feet that touch the floor held in place (:meth:`BulletSimulator.support_jacobian`), and applies the servo's
  torque at the predicted end-of-step velocity (Tan, Liu and Turk's stable PD, on velocity only, as MuJoCo's
  ``implicitfast`` treats the same D inside its step). Without ``J`` (the free-floating prediction) the stance
  joints see the inertia of a foot in the air and the damping eats the P term: the robot sinks and falls while
  standing;
- **rigid contacts**: Bullet solves contacts as a complementarity problem with position correction; MuJoCo's are
  soft (a 20 ms time constant by default);
- **1 kHz instead of MuJoCo's 500 Hz**, the paper's PID rate (:data:`TIMESTEP`).
"""

from __future__ import annotations

import ctypes
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains
from biped.control.servo import SubstepHook
from biped.errors import ConfigError
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.geometry import BOX_CORNERS, leg_geometry, sole_offset
from biped.robot.mjcf import Mount
from biped.robot.urdf import to_urdf
from biped.sim.simulator import CONTACT_THRESHOLD_N, judge_fall
from biped.terrain.spec import FLAT, Terrain

#: Physics step, s: the paper's 1-kHz PID, one torque per step.
TIMESTEP = 0.001
GRAVITY = 9.81
#: The boom's joints above the waist, in MuJoCo's planar order (its qpos: x, z, pitch, then the six joints).
BOOM_JOINTS: tuple[str, str, str] = (names.ROOT_X, names.ROOT_Z, names.ROOT_PITCH)
BOOM_BASE = "boom"


def _massless() -> ET.Element:
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "mass", value="0")
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
    return inertial


def _import_pybullet() -> Any:
    """``import pybullet`` without the build-date line its C code writes to stderr at import."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet

            ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


def boom_urdf(urdf: str, waist_height: float) -> str:
    """``urdf`` (the robot's, rooted at the waist) hung from a fixed boom by x and z slides and a pitch hinge; at
    zero the waist origin is ``waist_height`` above the floor, as in MuJoCo's planar model."""
    root = ET.fromstring(urdf)
    for frame in root.findall("link"):
        if frame.find("inertial") is None:  # a frame (the soles): massless, which Bullet needs said (else 1 kg)
            frame.append(_massless())
    if root.find(f"link[@name='{names.WAIST}']") is None:
        raise ConfigError(f"the URDF has no link {names.WAIST!r} to hang from the boom")
    first = list(root).index(root.find("link"))  # type: ignore[arg-type]
    links = [BOOM_BASE, f"{names.ROOT_X}_link", f"{names.ROOT_Z}_link"]
    new: list[ET.Element] = []
    for name in links:  # massless carriages
        link = ET.Element("link", name=name)
        link.append(_massless())
        new.append(link)
    for (joint, kind, axis, origin), parent, child in zip(
        [
            (names.ROOT_X, "prismatic", "1 0 0", "0 0 0"),
            (names.ROOT_Z, "prismatic", "0 0 1", f"0 0 {waist_height:.9g}"),
            (names.ROOT_PITCH, "continuous", "0 1 0", "0 0 0"),
        ],
        links,
        [*links[1:], names.WAIST],
        strict=True,
    ):
        el = ET.Element("joint", name=joint, type=kind)
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=child)
        ET.SubElement(el, "origin", xyz=origin, rpy="0 0 0")
        ET.SubElement(el, "axis", xyz=axis)
        if kind == "prismatic":
            ET.SubElement(el, "limit", lower="-1000", upper="1000", effort="0", velocity="1000")
        new.append(el)
    for k, el in enumerate(new):
        root.insert(first + k, el)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


class BulletSimulator:
    """One robot in one PyBullet world (its own ``DIRECT`` connection, so several can live in one process)."""

    engine = "pybullet"

    def __init__(self, robot: RobotConfig, mount: Mount = "planar", terrain: Terrain | None = None) -> None:
        pybullet = _import_pybullet()
        if mount != "planar":
            raise ConfigError(f"the pybullet engine has the planar mount only (got --mount {mount})")
        ground = FLAT if terrain is None else terrain
        if not ground.is_flat:
            raise ConfigError(f"the pybullet engine has a flat floor only (got --terrain {ground})")
        self.robot = robot
        self.mount: Mount = mount
        self.terrain: Terrain = ground
        self._p = pybullet
        self.client = pybullet.connect(pybullet.DIRECT)
        p, c = pybullet, self.client
        p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=c)
        p.setTimeStep(TIMESTEP, physicsClientId=c)
        #: The URDF Bullet loaded: the robot's exported file with the boom above its root.
        self.urdf = boom_urdf(to_urdf(robot), robot.leg_length)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{robot.name}_boom.urdf"
            path.write_text(self.urdf)
            self.body = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self.floor = p.createMultiBody(0.0, plane, physicsClientId=c)
        self.index = {
            p.getJointInfo(self.body, j, physicsClientId=c)[1].decode(): j
            for j in range(p.getNumJoints(self.body, physicsClientId=c))
        }
        link_of = {
            p.getJointInfo(self.body, j, physicsClientId=c)[12].decode(): j
            for j in range(p.getNumJoints(self.body, physicsClientId=c))
        }
        self.boom_ids = [self.index[j] for j in BOOM_JOINTS]
        self.joint_ids = [self.index[j] for j in names.JOINT_NAMES]
        #: Every dof of the multibody, boom first: the rows and columns of Bullet's mass matrix.
        self.dof_ids = self.boom_ids + self.joint_ids
        self.waist_link = link_of[names.WAIST]
        self.link_ids = [link_of[n] for n in names.LINK_NAMES]
        self.foot_links = [link_of[names.foot_name(s)] for s in names.SIDES]
        self.sole_links = [link_of[names.sole_site(s)] for s in names.SIDES]
        self._foot_rows = [self.link_ids.index(link) for link in self.foot_links]  # rows of _link_states()
        for link in self.foot_links:
            p.changeDynamics(self.body, link, lateralFriction=1.0, physicsClientId=c)
        # Bullet damps every multibody's velocities by default (0.04 /s, an air drag MuJoCo does not have)
        p.changeDynamics(self.body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        # no self-collision (not asked for at load), and the floor touches the robot only: nothing else to filter
        p.setJointMotorControlArray(  # Bullet's default velocity motors off: the servos apply torques
            self.body,
            self.dof_ids,
            p.VELOCITY_CONTROL,
            forces=[0.0] * len(self.dof_ids),
            physicsClientId=c,
        )
        masses = [p.getDynamicsInfo(self.body, j, physicsClientId=c)[0] for j in self.link_ids]
        self.link_masses = np.array(masses)
        self._foot_boxes = [leg_geometry(robot, s)[2][1] for s in names.SIDES]
        self._friction = robot.contact.friction
        self.set_friction(self._friction)
        self._steps = 0
        self._torque = np.zeros(names.N_JOINTS)
        self._state: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._links: list[Any] | None = None
        self._contacts: list[Any] | None = None
        self._imu_vel_prev = np.zeros(3)
        self._imu_accel = np.array([0.0, 0.0, GRAVITY])
        self._push = 0.0
        self._render_model: Any = None
        self.reset()

    def close(self) -> None:
        if self.client >= 0:
            self._p.disconnect(physicsClientId=self.client)
            self.client = -1

    def __del__(self) -> None:
        # at interpreter shutdown pybullet, and module globals such as contextlib, may be gone already: no names
        # from outside the method here
        try:  # noqa: SIM105
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ time
    @property
    def dt(self) -> float:
        return TIMESTEP

    @property
    def time(self) -> float:
        return self._steps * TIMESTEP

    @property
    def total_mass(self) -> float:
        return float(self.link_masses.sum())

    # ------------------------------------------------------------------ cached reads of the current state
    def _dofs(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions and velocities of every dof (boom, then joints), read once per state."""
        if self._state is None:
            states = self._p.getJointStates(self.body, self.dof_ids, physicsClientId=self.client)
            self._state = (np.array([s[0] for s in states]), np.array([s[1] for s in states]))
        return self._state

    def _link_states(self) -> list[Any]:
        if self._links is None:
            self._links = self._p.getLinkStates(
                self.body,
                self.link_ids + self.sole_links,
                computeLinkVelocity=1,
                computeForwardKinematics=1,
                physicsClientId=self.client,
            )
        return self._links

    def _floor_contacts(self) -> list[Any]:
        if self._contacts is None:
            self._contacts = list(self._p.getContactPoints(self.body, self.floor, physicsClientId=self.client))
        return self._contacts

    def _invalidate(self) -> None:
        self._state = self._links = self._contacts = None

    # ------------------------------------------------------------------ state accessors
    def joint_pos(self) -> NDArray[np.float64]:
        return self._dofs()[0][3:].copy()

    def joint_vel(self) -> NDArray[np.float64]:
        return self._dofs()[1][3:].copy()

    def joint_torque(self) -> NDArray[np.float64]:
        """Motor torque on each joint in the last step (drive plus back-EMF, after the current limit), N·m."""
        return self._torque.copy()

    @property
    def render_model(self) -> Any:
        """MuJoCo's planar model of the same robot, which draws :meth:`render_qpos` (built at the first call)."""
        if self._render_model is None:
            from biped.robot.mjcf import build_model

            self._render_model = build_model(self.robot, "planar")
        return self._render_model

    def push_waist(self, force_x: float) -> None:
        """A horizontal force on the waist's centre of mass from the next step on, N (0 ends it)."""
        self._push = float(force_x)

    def render_qpos(self) -> NDArray[np.float64]:
        """This state as the ``qpos`` of MuJoCo's planar model (the boom's z slide counts from the leg length, as
        MuJoCo's does): the same video pipeline renders either engine."""
        return self._dofs()[0].copy()

    def waist_pos(self) -> NDArray[np.float64]:
        return np.array(self._link_states()[0][4])

    def waist_quat(self) -> NDArray[np.float64]:
        """(w, x, y, z), MuJoCo's order (Bullet's is x, y, z, w)."""
        x, y, z, w = self._link_states()[0][5]
        return np.array([w, x, y, z])

    def waist_rpy(self) -> NDArray[np.float64]:
        roll, pitch, yaw = self._p.getEulerFromQuaternion(self._link_states()[0][5])
        return np.array([roll, pitch, yaw])

    def _waist_rot(self) -> NDArray[np.float64]:
        return np.array(self._p.getMatrixFromQuaternion(self._link_states()[0][5])).reshape(3, 3)

    def waist_angvel(self) -> NDArray[np.float64]:
        return np.array(self._link_states()[0][7])

    def _imu_velocity(self) -> NDArray[np.float64]:
        """World velocity of the IMU point (top centre of the waist box)."""
        s = self._link_states()[0]
        r = self._waist_rot() @ np.array([0.0, 0.0, self.robot.dimensions.waist_height / 2]) + np.array(s[4])
        com = np.array(s[0])  # Bullet's link velocity is its centre of mass's
        return np.array(s[6]) + np.cross(np.array(s[7]), r - com)

    def imu(self) -> dict[str, NDArray[np.float64]]:
        """Waist IMU in its frame: orientation (w, x, y, z), gyro (rad/s), accelerometer (m/s², specific force: the
        IMU point's acceleration over the last step minus gravity)."""
        rot = self._waist_rot()
        return {"quat": self.waist_quat(), "gyro": rot.T @ self.waist_angvel(), "accel": rot.T @ self._imu_accel}

    def com_pos(self) -> NDArray[np.float64]:
        pos = np.array([s[0] for s in self._link_states()[: len(self.link_ids)]])
        return np.asarray(self.link_masses @ pos / self.link_masses.sum())

    def com_vel(self) -> NDArray[np.float64]:
        vel = np.array([s[6] for s in self._link_states()[: len(self.link_ids)]])
        return np.asarray(self.link_masses @ vel / self.link_masses.sum())

    def foot_forces(self) -> NDArray[np.float64]:
        """Normal contact force of the floor under each foot (left, right), N, from the step just taken."""
        out = np.zeros(2)
        for c in self._floor_contacts():
            if c[3] in self.foot_links:
                out[self.foot_links.index(c[3])] += c[9]
        return out

    def foot_contacts(self) -> NDArray[np.bool_]:
        return self.foot_forces() > CONTACT_THRESHOLD_N

    def foot_wrenches(self) -> NDArray[np.float64]:
        """Net wrench of the floor on each foot, ``(2, 6)``: force (N) and torque about its sole point (N·m), world
        frame, summed over its contact points (normal force along the contact normal, which Bullet points from the
        floor to the foot, plus the two friction forces)."""
        out = np.zeros((2, 6))
        soles = self.sole_positions()
        for c in self._floor_contacts():
            if c[3] not in self.foot_links:
                continue
            k = self.foot_links.index(c[3])
            f = c[9] * np.array(c[7]) + c[10] * np.array(c[11]) + c[12] * np.array(c[13])
            out[k, :3] += f
            out[k, 3:] += np.cross(np.array(c[5]) - soles[k], f)
        return out

    def sole_positions(self) -> NDArray[np.float64]:
        return np.array([s[4] for s in self._link_states()[len(self.link_ids) :]])

    def non_foot_ground_contact(self) -> bool:
        return any(c[3] not in self.foot_links for c in self._floor_contacts())

    def fall_reason(
        self,
        min_height: float,
        max_height: float = np.inf,
        max_tilt: float = 1.0,
        rpy: NDArray[np.float64] | None = None,
    ) -> str | None:
        """:meth:`Simulator.fall_reason` on this engine (flat floor)."""
        if not self.is_finite():
            return judge_fall(False, False, 0.0, (0.0, 0.0), min_height, max_height, max_tilt)
        rpy = self.waist_rpy() if rpy is None else rpy
        z = float(self.waist_pos()[2])
        return judge_fall(True, self.non_foot_ground_contact(), z, (rpy[0], rpy[1]), min_height, max_height, max_tilt)

    def is_finite(self) -> bool:
        q, qd = self._dofs()
        return math.isfinite(q.sum()) and math.isfinite(qd.sum())

    # ------------------------------------------------------------------ modification
    @property
    def friction(self) -> float:
        return self._friction

    def set_friction(self, mu: float) -> None:
        """Sliding friction of the floor (the feet's is 1; Bullet multiplies them)."""
        if not (np.isfinite(mu) and mu > 0):
            raise ValueError(f"friction must be a finite number > 0 (got {mu})")
        self._p.changeDynamics(self.floor, -1, lateralFriction=float(mu), physicsClientId=self.client)
        self._friction = float(mu)

    def reset(self, q_joints: ArrayLike | None = None, x: float = 0.0, pitch: float = 0.0) -> None:
        """Zero velocities and time, set the joint angles and the waist pitch, and the waist height so that the
        lowest corner of either foot box touches the floor (:meth:`Simulator.reset`)."""
        p, c = self._p, self.client
        q = np.zeros(names.N_JOINTS) if q_joints is None else np.asarray(q_joints, dtype=float)
        for j, v in zip(self.dof_ids, [x, 0.0, pitch, *q.tolist()], strict=True):
            p.resetJointState(self.body, j, float(v), 0.0, physicsClientId=c)
        self._invalidate()
        p.resetJointState(self.body, self.boom_ids[1], -self.lowest_foot_point(), 0.0, physicsClientId=c)
        p.performCollisionDetection(physicsClientId=c)
        self._invalidate()
        self._steps = 0
        self._torque[:] = 0.0
        self._push = 0.0
        self._imu_vel_prev = self._imu_velocity()
        self._imu_accel = np.array([0.0, 0.0, GRAVITY])  # at rest: the specific force holds gravity up

    def lowest_foot_point(self) -> float:
        """Height of the lowest corner of the two foot boxes, m (negative: inside the floor)."""
        lowest = np.inf
        for k, box in enumerate(self._foot_boxes):
            s = self._link_states()[len(self.link_ids) + k]  # the sole frame has the foot's orientation
            rot = np.array(self._p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            foot_origin = np.array(s[4]) - rot @ sole_offset(self.robot)
            z = foot_origin[2] + (BOX_CORNERS * box.half_size + box.center) @ rot[2]
            lowest = min(lowest, float(z.min()))
        return lowest

    def apply_torques(self, tau: NDArray[np.float64]) -> None:
        """Joint torques for the next steps (the servos' output), N·m."""
        self._torque = np.asarray(tau, dtype=float).copy()
        self._p.setJointMotorControlArray(
            self.body, self.joint_ids, self._p.TORQUE_CONTROL, forces=self._torque.tolist(), physicsClientId=self.client
        )

    def advance(self, n: int = 1) -> None:
        """``n`` physics steps with the torques last applied."""
        if n < 1:
            raise ValueError(f"n must be >= 1 physics step (got {n})")
        p, c = self._p, self.client
        for _ in range(n):
            if self._push != 0.0:  # Bullet clears external forces after every step
                com = self._link_states()[0][0]
                p.applyExternalForce(
                    self.body, self.waist_link, [self._push, 0.0, 0.0], com, p.WORLD_FRAME, physicsClientId=c
                )
            p.stepSimulation(physicsClientId=c)
            self._steps += 1
            self._invalidate()
            v = self._imu_velocity()
            self._imu_accel = (v - self._imu_vel_prev) / TIMESTEP + np.array([0.0, 0.0, GRAVITY])
            self._imu_vel_prev = v

    def dynamics(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bullet's joint-space mass matrix ``M`` (9 x 9, boom dofs first) and bias forces ``c`` (gravity,
        Coriolis and centrifugal) at the current state."""
        q, qd = self._dofs()
        p, c = self._p, self.client
        mass = np.array(p.calculateMassMatrix(self.body, q.tolist(), physicsClientId=c))
        bias = np.array(
            p.calculateInverseDynamics(self.body, q.tolist(), qd.tolist(), [0.0] * len(q), physicsClientId=c)
        )
        return mass, bias

    def support_jacobian(self) -> NDArray[np.float64]:
        """Rows of the constraints the floor puts on the feet now, ``(k, 9)``, for the servos' prediction: for each
        foot in contact, its contact point's x and z velocity, and its pitch rate too when it stands on more than
        an edge (contact points more than 1 cm apart along x). Empty when both feet are in the air."""
        p, c = self._p, self.client
        q = self._dofs()[0]
        zeros = [0.0] * len(q)
        rows: list[NDArray[np.float64]] = []
        states = self._link_states()
        for k, link in enumerate(self.foot_links):
            points = np.array([pt[5] for pt in self._floor_contacts() if pt[3] == link and pt[9] > 0.0])
            if len(points) == 0:
                continue
            com, orn = np.array(states[self._foot_rows[k]][0]), states[self._foot_rows[k]][1]
            rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
            local = rot.T @ (points.mean(axis=0) - com)  # Bullet wants the point in the link's inertial frame
            lin, ang = p.calculateJacobian(self.body, link, local.tolist(), q.tolist(), zeros, zeros, physicsClientId=c)
            lin, ang = np.array(lin), np.array(ang)
            rows += [lin[0], lin[2]]
            if np.ptp(points[:, 0]) > 0.01:
                rows.append(ang[1])
        return np.array(rows).reshape(-1, len(q))


class BulletServos:
    """The six servos of a :class:`BulletSimulator`: the law of MuJoCo's ``dcmotor`` servo
    (:mod:`biped.robot.mjcf`), one torque per physics step, with the velocity terms integrated semi-implicitly (the
    module's docstring): ``tau = kp·e + (kd + b)·ė + ki·x_I + tau_ff``, delivered until the supply voltage
    (``tau <= stall - b·qdot``, ``b = stall/no_load_speed``) or the current limit (``|tau| <= stall``) bounds it; the
    integral ``x_I`` of the position error is clamped to ``± stall/ki`` and, as MuJoCo's activation with ``actearly``,
    taken after this step's update."""

    def __init__(self, sim: BulletSimulator, gains: PIDGains) -> None:
        self.sim = sim
        robot = sim.robot
        self.limit = robot.effort_limit
        self.back_emf = robot.back_emf_damping
        self.integral = np.zeros(names.N_JOINTS)
        self.gains = gains
        self.set_gains(gains)

    def set_gains(self, gains: PIDGains) -> None:
        self.gains = gains
        self._i_max = gains.integral_limit(self.limit)

    def reset(self) -> None:
        self.integral[:] = 0.0

    def _step(
        self, q_ref: NDArray[np.float64], qd_ref: NDArray[np.float64] | None, ff: NDArray[np.float64] | None
    ) -> None:
        g, sim, h = self.gains, self.sim, TIMESTEP
        q_all, qd_all = sim._dofs()
        q, qd = q_all[3:], qd_all[3:]
        self.integral = np.clip(self.integral + h * (q_ref - q), -self._i_max, self._i_max)
        ctrl = g.kp * q_ref + g.ki * self.integral
        if qd_ref is not None:
            ctrl = ctrl + (g.kd + self.back_emf) * qd_ref
        if ff is not None:
            ctrl = ctrl + ff
        # This step's accelerations with the velocity terms taken at the end of the step, the feet that touch the
        # floor held: (M + h·D) q̈ = τ₀ − c + Jᵀλ, J q̈ = 0 (the module's docstring).
        kd = g.kd + self.back_emf  # the voltage-mode drive: the back-EMF acts on the velocity error (mjcf)
        tau0 = ctrl - g.kp * q - kd * qd  # the commanded torque at the current velocity, unclamped
        mass, bias = sim.dynamics()
        mass[3:, 3:] += np.diag(h * kd)
        rhs = -bias
        rhs[3:] += tau0
        jac = sim.support_jacobian()
        n, k = len(rhs), len(jac)
        kkt = np.zeros((n + k, n + k))
        kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = mass, -jac.T, jac
        b = np.concatenate([rhs, np.zeros(k)])
        try:
            qdd = np.linalg.solve(kkt, b)[3:n]
        except np.linalg.LinAlgError:  # redundant support rows (both feet flat and held): least squares
            qdd = np.linalg.lstsq(kkt, b, rcond=None)[0][3:n]
        qd_next = qd + h * qdd
        tau = ctrl - g.kp * q - kd * qd_next
        emf = self.back_emf * qd_next  # the supply voltage bounds the torque plus the back-EMF it must overcome
        torque = np.clip(np.clip(tau + emf, -self.limit, self.limit) - emf, -self.limit, self.limit)
        sim.apply_torques(torque)
        sim.advance(1)

    def track(
        self,
        q_ref: ArrayLike,
        qd_ref: ArrayLike | None = None,
        n: int = 1,
        tau_ff: ArrayLike | None = None,
        hook: SubstepHook | None = None,
    ) -> None:
        """:meth:`JointServos.track`: hold ``(q_ref, qd_ref)`` and ``tau_ff`` for ``n`` physics steps; the PID runs
        at every step (the integral too)."""
        q_ref = np.asarray(q_ref, dtype=float)
        qd = None if qd_ref is None else np.asarray(qd_ref, dtype=float)
        ff = None if tau_ff is None else np.asarray(tau_ff, dtype=float)
        for _ in range(n):
            self._step(q_ref, qd, ff)
            if hook is not None:
                hook(self.sim)  # type: ignore[arg-type]

    def track_each(self, q_refs: NDArray[np.float64], qd_refs: NDArray[np.float64]) -> None:
        """One physics step per row of ``q_refs``/``qd_refs``."""
        for q_ref, qd_ref in zip(q_refs, qd_refs, strict=True):
            self._step(q_ref, qd_ref, None)
