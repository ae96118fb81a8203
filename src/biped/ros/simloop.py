"""The simulation behind ``biped ros sim``, without ROS: MuJoCo and the servos tracking trajectory commands.

:class:`SimCore` owns the simulator, the controller and the current reference; every method takes its lock, so the
ROS adapter may call :meth:`SimCore.command` and :meth:`SimCore.set_gains` from callback threads while :func:`run`
steps it. :func:`run` paces simulation time against the wall clock (``realtime_factor`` 1 = real time, 2 = twice as
fast, 0 = as fast as the CPU allows) and hands a :class:`SimState` to a publish callback at a fixed simulation rate.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.control.pid import GainsConfig
from biped.control.servo import JointServos
from biped.errors import BipedError
from biped.robot.config import RobotConfig
from biped.robot.mjcf import Mount
from biped.ros.command import CommandError, JointTrajectoryCommand, ValidTrajectory, validate_command
from biped.ros.tracking import Hold, Reference, WaypointReference
from biped.sim.simulator import Simulator
from biped.sim.trajectory import Trajectory, TrajectoryRecorder

#: Starting pose: a slight crouch with the feet flat (hip + knee + ankle = 0), stable on the planar mount.
CROUCH: NDArray[np.float64] = np.array([-0.25, 0.5, -0.25, -0.25, 0.5, -0.25])


class SimulationError(BipedError, RuntimeError):
    """The physics blew up (NaN/inf or MuJoCo's own reset); the run ends."""


@dataclass(frozen=True)
class SimState:
    """What the node publishes at one instant; joint arrays in ``JOINT_NAMES`` order."""

    t: float  # s, simulation time
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    effort: NDArray[np.float64]  # N·m, torque applied in the last physics step
    q_ref: NDArray[np.float64]
    qd_ref: NDArray[np.float64]
    waist_pos: NDArray[np.float64]
    waist_quat: NDArray[np.float64]  # (w, x, y, z)
    imu_quat: NDArray[np.float64]  # waist IMU orientation (w, x, y, z), in the waist's axes
    imu_gyro: NDArray[np.float64]  # rad/s
    imu_accel: NDArray[np.float64]  # m/s² (gravity's reaction included)
    foot_touch: NDArray[np.bool_]  # (left, right) touching the ground


class SimCore:
    """Simulator + PID + the reference being tracked (initially: hold ``q0``)."""

    def __init__(
        self,
        robot: RobotConfig,
        gains: GainsConfig,
        *,
        mount: Mount = "planar",
        q0: ArrayLike | None = None,
        record: bool = False,
    ) -> None:
        self.robot = robot
        self.sim = Simulator(robot, mount)
        q_start = CROUCH if q0 is None else np.asarray(q0, dtype=float)
        self.sim.reset(q_start)
        self.gains = gains
        self.servos = JointServos(self.sim, gains.arrays())
        self.reference: Reference = Hold(q_start)
        self._lock = threading.Lock()
        self._recorder = TrajectoryRecorder() if record else None
        self.accepted = 0
        self.rejected = 0

    @property
    def time(self) -> float:
        return self.sim.time

    def command(self, cmd: JointTrajectoryCommand) -> ValidTrajectory:
        """Follow a new trajectory from now on. An empty one means hold; an invalid one raises
        :class:`CommandError` after switching to holding the current measured position."""
        with self._lock:
            now = self.sim.time
            try:
                valid = validate_command(cmd)
                if len(valid) == 0:
                    self._hold()
                else:
                    self.reference = WaypointReference(valid, now, *self.reference.sample(now))
            except CommandError:
                self.rejected += 1
                self._hold()
                raise
            self.accepted += 1
            return valid

    def _hold(self) -> None:
        self.reference = Hold(self.sim.joint_pos())

    def set_gains(self, gains: GainsConfig) -> None:
        """New PID gains from the next physics step on (live tuning)."""
        with self._lock:
            self.gains = gains
            self.servos.set_gains(gains.arrays())

    def step(self, n: int = 1) -> None:
        """``n`` physics steps of PID tracking; :class:`SimulationError` if the physics blows up."""
        with self._lock:
            sim = self.sim
            for _ in range(n):
                q_ref, qd_ref = self.reference.sample(sim.time)
                self.servos.track(q_ref, qd_ref)
            if not sim.is_finite():
                raise SimulationError(f"the simulation became unstable at t = {sim.time:.3f} s (NaN/inf state)")

    def snapshot(self) -> SimState:
        """The current state (``Simulator.step`` leaves body poses in step with ``qpos``); records it too when
        recording."""
        with self._lock:
            sim = self.sim
            q_ref, qd_ref = self.reference.sample(sim.time)  # the target at this instant, paired with q
            if self._recorder is not None:
                self._recorder.record(sim, q_ref, qd_ref)
            imu = sim.imu()
            return SimState(
                sim.time,
                sim.joint_pos(),
                sim.joint_vel(),
                sim.joint_torque(),
                q_ref.copy(),
                qd_ref.copy(),
                sim.waist_pos(),
                sim.waist_quat(),
                imu["quat"],
                imu["gyro"],
                imu["accel"],
                sim.foot_contacts().copy(),
            )

    def trajectory(self) -> Trajectory | None:
        """Everything :meth:`snapshot` recorded, or None when not recording (or nothing yet)."""
        with self._lock:
            if self._recorder is None or len(self._recorder) == 0:
                return None
            return self._recorder.finish()


def steps_per_publish(dt: float, publish_rate_hz: float) -> int:
    """Physics steps between two publications; the rate must divide into whole steps of at least one."""
    if not (np.isfinite(publish_rate_hz) and 0 < publish_rate_hz <= 1.0 / dt):
        raise ValueError(f"publish rate must be in (0, {1.0 / dt:g}] Hz (got {publish_rate_hz})")
    return max(1, round(1.0 / (publish_rate_hz * dt)))


def run(
    core: SimCore,
    publish: Callable[[SimState], None],
    *,
    publish_rate_hz: float = 100.0,
    realtime_factor: float = 1.0,
    should_stop: Callable[[], bool] = lambda: False,
    duration: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Step and publish until ``should_stop()`` or ``duration`` seconds of simulation time; returns publications.

    A publication happens every ``1/publish_rate_hz`` s of simulation time (first at the start). With
    ``realtime_factor > 0`` the loop sleeps so that simulation time runs that many times faster than the wall clock;
    when the CPU cannot keep up it runs flat out and does not try to catch up later.
    """
    if not (np.isfinite(realtime_factor) and realtime_factor >= 0):
        raise ValueError(f"realtime factor must be >= 0 (got {realtime_factor})")
    n = steps_per_publish(core.sim.dt, publish_rate_hz)
    sim0 = core.time
    wall0 = clock()
    publish(core.snapshot())
    count = 1
    end = None if duration is None else sim0 + duration - 0.5 * core.sim.dt
    while not should_stop() and (end is None or core.time < end):
        core.step(n)
        publish(core.snapshot())
        count += 1
        if realtime_factor > 0:
            target = wall0 + (core.time - sim0) / realtime_factor
            delay = target - clock()
            if delay > 0:
                sleep(delay)
            elif delay < -0.1:  # more than 100 ms behind: re-anchor instead of racing to catch up
                wall0, sim0 = clock(), core.time
    return count
