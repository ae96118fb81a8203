"""N robots in N MuJoCo worlds, stepped together in C: the robot core of the batched environments.

:class:`BatchSimulator` holds one ``mujoco.batch.Batch`` of the robot's model (persistent, so that a step continues
from the stages the last one computed) and live ``(N, ...)`` arrays over it: the state (``qpos``, ``qvel``, the
servos' controls, applied forces) and what the tasks read (sensors, body and site poses, the motor torques). One
call steps every simulation by a control step on ``nthread`` threads with the GIL released. The physics of each row
is bit for bit that of a :class:`~biped.sim.simulator.Simulator` given the same model, state and controls (MuJoCo's
batch guarantees it; ``tests/test_batch.py`` checks it against ours).

Per-simulation randomization writes MuJoCo's per-simulation model fields (``Batch.expand``): the floor's friction,
link masses and inertias (then ``set_const``), the servos' strength. A simulation that goes unstable is reported
in :attr:`BatchSimulator.failed` after the step that broke it; the others step on.
"""

from __future__ import annotations

import os

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import PIDGains, load_gains
from biped.errors import ConfigError
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.mjcf import (
    Mount,
    build_model,
    joint_dof_indices,
    joint_qpos_indices,
    servo_actuator_ids,
    servo_ctrl_slices,
    strengthened_servo_rows,
)
from biped.sim.simulator import (
    BLOW_UP_WARNINGS,
    CONTACT_THRESHOLD_N,
    Simulator,
    ground_contact_adr,
    sensor_slices,
)

#: The most simulations one batch holds.
MAX_SIMS = 4096


#: What a :meth:`BatchSimulator.snapshot` keeps of each simulation: MuJoCo's integration state (time, positions,
#: velocities, activations, the constraint solver's warm start) and its inputs (servo controls, applied forces).
SNAPSHOT_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl", "xfrc_applied")

#: What :meth:`BatchSimulator.step_each` sets before each substep: the controls and the applied body forces.
_PUSH_CONTROL = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)


def check_batch_size(nsim: int, nthread: int) -> None:
    """One line naming the field and its range for a batch that cannot be made."""
    if not 1 <= nsim <= MAX_SIMS:
        raise ConfigError(f"n_envs must be in [1, {MAX_SIMS}] for a batch (got {nsim})")
    cores = os.cpu_count() or 1
    if not 1 <= nthread <= cores:
        raise ConfigError(f"batch threads must be in [1, {cores}] (the cores of this machine; got {nthread})")


class BatchSimulator:
    """``nsim`` copies of one robot on ``mount``, flat floor, MuJoCo's servos with ``gains`` (None: Table II), stepped
    on ``nthread`` threads (None: one per core, at most one per simulation)."""

    engine = "mujoco"

    def __init__(
        self,
        robot: RobotConfig,
        nsim: int,
        nthread: int | None = None,
        gains: PIDGains | None = None,
        mount: Mount = "planar",
    ) -> None:
        threads = min(nsim, os.cpu_count() or 1) if nthread is None else nthread
        check_batch_size(nsim, threads)
        self.robot, self.mount, self.nsim = robot, mount, nsim
        self.gains = load_gains().arrays() if gains is None else gains
        self.model = build_model(robot, mount, gains=self.gains)
        self.batch = mujoco.batch.Batch(self.model, nsim, threads, persistent=True)
        b, m = self.batch, self.model
        #: State rows (writable views: a write is the simulation's state at its next call).
        self.qpos, self.qvel, self.act, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("act"), b.bind("ctrl")
        self.xfrc_applied = b.bind("xfrc_applied")
        #: Derived fields, refreshed after every call (read-only). Every bound field is copied out of every call:
        #: the rest (:meth:`derived`) are bound at their first use.
        self.sensordata, self.xpos, self.xquat = b.bind("sensordata"), b.bind("xpos"), b.bind("xquat")
        self.time = b.bind("time")
        self.qadr, self.dofadr = joint_qpos_indices(m), joint_dof_indices(m)
        self.waist_id = m.body(names.WAIST).id
        self.sole_site_ids = np.array([m.site(names.sole_site(s)).id for s in names.SIDES])
        self._pos, self._vel, self._ff = servo_ctrl_slices(m)
        self._touch_adr = np.array([m.sensor(names.touch_sensor(s)).adr[0] for s in names.SIDES])
        self._ground_contact_adr = ground_contact_adr(m)
        self._sensor = sensor_slices(m)
        self._servos = servo_actuator_ids(m)
        self._floor = m.geom(names.FLOOR).id
        self._links = np.array([m.body(n).id for n in names.LINK_NAMES])
        #: One robot in one world, for what is computed once per reset (the pose that puts the feet on the floor).
        self._scratch = Simulator(robot, mount, model=build_model(robot, mount, gains=self.gains))
        #: Simulations whose step raised since their last :meth:`reset` (a bool per simulation).
        self.failed = np.zeros(nsim, dtype=bool)
        self._derived: dict[str, NDArray[np.float64]] = {}
        self._ncontrol = mujoco.mj_stateSize(m, _PUSH_CONTROL)
        self._control: NDArray[np.float64] | None = None
        self._records: dict[object, NDArray[np.float64]] | None = None

    # ------------------------------------------------------------------ accessors, (N, ...) each
    def derived(self, name: str) -> NDArray[np.float64]:
        """A derived MjData field of every simulation, bound from its first use on (then copied out of every call,
        so it describes the state after the last one)."""
        if name not in self._derived:
            self._derived[name] = self.batch.bind(name)
            self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)  # a field bound between calls is zero until one
        return self._derived[name]

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    def joint_pos(self) -> NDArray[np.float64]:
        return self.qpos[:, self.qadr]

    def joint_vel(self) -> NDArray[np.float64]:
        return self.qvel[:, self.dofadr]

    def joint_torque(self) -> NDArray[np.float64]:
        """The motor torque on each joint in the last step, N·m."""
        return self.derived("qfrc_actuator")[:, self.dofadr]

    def sensor(self, name: str) -> NDArray[np.float64]:
        return self.sensordata[:, self._sensor[name]]

    def com_pos(self) -> NDArray[np.float64]:
        return self.sensor(names.COM_POS)

    def com_vel(self) -> NDArray[np.float64]:
        return self.sensor(names.COM_VEL)

    def foot_forces(self) -> NDArray[np.float64]:
        return self.sensordata[:, self._touch_adr]

    def foot_contacts(self) -> NDArray[np.bool_]:
        return self.foot_forces() > CONTACT_THRESHOLD_N

    def sole_positions(self) -> NDArray[np.float64]:
        return self.derived("site_xpos")[:, self.sole_site_ids]

    def waist_pos(self) -> NDArray[np.float64]:
        return self.xpos[:, self.waist_id]

    def waist_rpy(self) -> NDArray[np.float64]:
        """Waist roll, pitch, yaw (ZYX Euler), rad, ``(N, 3)``: :meth:`Simulator.waist_rpy` on every row."""
        w, x, y, z = self.xquat[:, self.waist_id].T
        roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return np.stack([roll, pitch, yaw], axis=1)

    def waist_angvel(self) -> NDArray[np.float64]:
        return self.derived("cvel")[:, self.waist_id, :3]

    def non_foot_ground_contact(self) -> NDArray[np.bool_]:
        return self.sensordata[:, self._ground_contact_adr].any(axis=1)

    def is_finite(self) -> NDArray[np.bool_]:
        """False where a simulation blew up since its last reset (MuJoCo's warnings, or a non-finite state)."""
        warned = (self.batch.warning[:, BLOW_UP_WARNINGS, 1] > 0).any(axis=1)
        finite = np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        return finite & ~warned & ~self.failed

    def fall_reasons(
        self,
        min_height: float,
        max_height: float = np.inf,
        max_tilt: float = 1.0,
        rpy: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """``(fallen, blown_up)`` per simulation, the test of :meth:`Simulator.fall_reason` on every row (flat floor):
        blown up, a link but a foot on the ground, the waist height out of range, or roll or pitch over ``max_tilt``
        (``rpy``: the current :meth:`waist_rpy`, if the caller has it)."""
        finite = self.is_finite()
        z = self.xpos[:, self.waist_id, 2]
        rpy = self.waist_rpy() if rpy is None else rpy
        tilt = np.maximum(np.abs(rpy[:, 0]), np.abs(rpy[:, 1]))
        fallen = ~finite | self.non_foot_ground_contact() | (z < min_height) | (z > max_height) | (tilt > max_tilt)
        return fallen, ~finite

    # ------------------------------------------------------------------ stepping
    def command(self, q_ref: ArrayLike, qd_ref: ArrayLike | None = None, tau_ff: ArrayLike | None = None) -> None:
        """The servos' references for every simulation, ``(N, 6)`` each (None = 0)."""
        self.ctrl[:, self._pos] = q_ref
        self.ctrl[:, self._vel] = 0.0 if qd_ref is None else qd_ref
        self.ctrl[:, self._ff] = 0.0 if tau_ff is None else tau_ff

    def step(self, n: int = 1) -> None:
        """``n`` physics steps of every simulation with the controls now held; afterwards positions, velocities
        and the sensors that follow from them describe the new state (as :meth:`Simulator.advance` leaves it). A
        simulation that raises keeps its state and is flagged in :attr:`failed`; the others step."""
        try:
            self.batch.step(nstep=n, stage=mujoco.mjtStage.mjSTAGE_VEL)
        except mujoco.batch.SimulationError as err:
            self.failed[err.ids] = True

    def step_each(
        self, q_refs: NDArray[np.float64], qd_refs: NDArray[np.float64], push_x: NDArray[np.float64] | None = None
    ) -> None:
        """One physics step per reference, ``(N, n, 6)`` each, in one call (``Batch.rollout`` sets the controls
        before each substep), then positions, velocities and their sensors of the new state: the physics of ``n``
        :meth:`command` and :meth:`step` pairs, bit for bit. ``push_x`` (``(N, n)``, N): a horizontal force on the
        waist during each substep."""
        n = q_refs.shape[1]
        if self._control is None or self._control.shape[1] != n:
            self._control = np.zeros((self.nsim, n, self._ncontrol))
            self._records = None
        c = self._control
        c[:, :, self._pos], c[:, :, self._vel], c[:, :, self._ff] = q_refs, qd_refs, 0.0
        c[:, :, self.model.nu :] = 0.0
        if push_x is not None:
            c[:, :, self.model.nu + 6 * self.waist_id] = push_x
        try:
            self._records = self.batch.rollout(
                n, c, control_spec=_PUSH_CONTROL, record=(mujoco.mjtState.mjSTATE_TIME,), out=self._records
            )
        except mujoco.batch.SimulationError as err:
            self.failed[err.ids] = True
            self._records = None
        self.xfrc_applied[:, self.waist_id, 0] = 0.0 if push_x is None else push_x[:, -1]
        self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)

    # ------------------------------------------------------------------ resets and randomization
    def reset(self, ids: ArrayLike, q_joints: ArrayLike, x: ArrayLike = 0.0, pitch: float = 0.0) -> None:
        """:meth:`Simulator.reset` for the simulations ``ids``, each to its row of ``q_joints`` (``(n, 6)``) and of
        ``x`` (one waist x, m, or one per simulation): zero velocities, controls, integrals and time, the lowest foot
        corner on the floor."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        q = np.atleast_2d(np.asarray(q_joints, dtype=float))
        xs = np.broadcast_to(np.asarray(x, dtype=float), (len(ids),))
        rows = np.empty((len(ids), self.model.nq))
        for k in range(len(ids)):
            self._scratch.place(q[k], x=float(xs[k]), pitch=pitch)
            rows[k] = self._scratch.data.qpos
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[ids] = rows
        self.xfrc_applied[ids] = 0.0
        self.failed[ids] = False
        self.batch.forward(ids)

    def snapshot(self, ids: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """The state of the simulations ``ids`` (:data:`SNAPSHOT_FIELDS`, a row each), for :meth:`restore`."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        return {f: self._state_row(f)[ids].copy() for f in SNAPSHOT_FIELDS}

    def restore(self, ids: ArrayLike, snap: dict[str, NDArray[np.float64]]) -> None:
        """Put the simulations ``ids`` back into the state ``snap`` (a :meth:`snapshot` of as many simulations, in
        order): the steps from there are bit for bit those that followed the snapshot (same controls given), with
        MuJoCo's warnings and :attr:`failed` cleared as at a reset; the model fields (friction, masses, servos)
        stay as they are."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        for f in SNAPSHOT_FIELDS:
            self._state_row(f)[ids] = snap[f]
        self.failed[ids] = False
        self.batch.forward(ids)

    def _state_row(self, name: str) -> NDArray[np.float64]:
        fixed = {"time": self.time, "qpos": self.qpos, "qvel": self.qvel, "act": self.act, "ctrl": self.ctrl}
        if name == "xfrc_applied":
            return self.xfrc_applied
        return fixed[name] if name in fixed else self.derived(name)

    def set_friction(self, ids: ArrayLike, mu: ArrayLike) -> None:
        """The floor's sliding friction of the simulations ``ids``."""
        self.batch.expand("geom_friction")[ids, self._floor, 0] = mu

    def set_mass_scale(self, ids: ArrayLike, factors: ArrayLike) -> None:
        """Each link's mass and inertia times its factor (``(n, links)``, :data:`names.LINK_NAMES` order), the
        mass-dependent constants recomputed (``set_const``): apply before a reset."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        f = np.atleast_2d(np.asarray(factors, dtype=float))
        mass, inertia = self.batch.expand("body_mass"), self.batch.expand("body_inertia")
        mass[np.ix_(ids, self._links)] = self.model.body_mass[self._links] * f
        inertia[np.ix_(ids, self._links)] = self.model.body_inertia[self._links] * f[:, :, None]
        self.batch.set_const(ids)

    def set_motor_strength(self, ids: ArrayLike, factors: ArrayLike) -> None:
        """:class:`~biped.envs.perturbations.MotorStrength` on the simulations ``ids`` (``(n, 6)`` factors)."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        s = np.atleast_2d(np.asarray(factors, dtype=float))
        m, a = self.model, self._servos
        nominal = (m.actuator_gainprm[a], m.actuator_dynprm[a], m.actuator_forcerange[a])
        fields = [self.batch.expand(f) for f in ("actuator_gainprm", "actuator_dynprm", "actuator_forcerange")]
        for i, factor in zip(ids, s, strict=True):
            rows = strengthened_servo_rows(*nominal, m.actuator_actnum[a], self.gains, factor)
            for field, row in zip(fields, rows, strict=True):
                field[i, a] = row
