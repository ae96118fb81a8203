"""A recorded run: what metrics, figures, videos and ROS bags are computed from.

The spline walk, the RL evaluation and the ROS node all produce a :class:`Trajectory`; nothing downstream touches
the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.io import atomic_write_bytes
from biped.sim.engines import Physics
from biped.sim.simulator import CONTACT_THRESHOLD_N


@dataclass(frozen=True)
class Trajectory:
    """Samples of one run, all in SI units, world frame unless noted; joint arrays in ``JOINT_NAMES`` order."""

    t: NDArray[np.float64]  # (N,) s, simulation time
    q: NDArray[np.float64]  # (N, 6) rad, joint angles
    qd: NDArray[np.float64]  # (N, 6) rad/s
    q_ref: NDArray[np.float64]  # (N, 6) rad, the reference the controller tracked
    qd_ref: NDArray[np.float64]  # (N, 6) rad/s
    torque: NDArray[np.float64]  # (N, 6) N·m, applied actuator torque
    waist_pos: NDArray[np.float64]  # (N, 3) m
    waist_quat: NDArray[np.float64]  # (N, 4) (w, x, y, z)
    com: NDArray[np.float64]  # (N, 3) m, whole-robot centre of mass
    com_vel: NDArray[np.float64]  # (N, 3) m/s
    foot_force: NDArray[np.float64]  # (N, 2) N, normal force under (left, right) foot
    contact: NDArray[np.bool_]  # (N, 2) foot touches the ground
    sole_pos: NDArray[np.float64]  # (N, 2, 3) m, sole points (left, right)
    #: (N, 2, 6) N and N·m, net floor wrench on each (left, right) foot, force then torque about its sole site
    #: (:meth:`Simulator.foot_wrenches`). Left out, it is the normal force along world z with zero torque.
    foot_wrench: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2, 6)))
    #: Waist IMU, in its frame (axes of the waist): orientation (N, 4) (w, x, y, z), gyro (N, 3) rad/s and
    #: accelerometer (N, 3) m/s². Empty in a trajectory saved before they were recorded.
    imu_quat: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    imu_gyro: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    imu_accel: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        if len(self.foot_wrench) == 0 and len(self) > 0:
            object.__setattr__(self, "foot_wrench", normal_force_wrench(self.foot_force))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def has_imu(self) -> bool:
        return len(self) > 0 and len(self.imu_quat) == len(self)

    @property
    def dt(self) -> float:
        """Sample interval, s."""
        return float(self.t[1] - self.t[0]) if len(self) > 1 else 0.0

    def slice(self, start: int, stop: int | None = None) -> Trajectory:
        return Trajectory(**{f.name: getattr(self, f.name)[start:stop] for f in fields(self)})

    def save(self, path: str | Path) -> Path:
        """Write as a compressed ``.npz`` (atomically)."""
        import io

        buf = io.BytesIO()
        np.savez_compressed(buf, **{f.name: getattr(self, f.name) for f in fields(self)})
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a :meth:`save` file. One written before trajectories recorded ``foot_wrench`` gets the fallback
        (:func:`normal_force_wrench` of its ``foot_force``: the normal force along world z, zero torque); one written
        before the IMU was recorded has none."""
        with np.load(path) as z:
            return cls(**{f.name: z[f.name] for f in fields(cls) if f.name not in OPTIONAL or f.name in z.files})


#: Fields a trajectory saved by an earlier version may lack.
OPTIONAL: frozenset[str] = frozenset({"foot_wrench", "imu_quat", "imu_gyro", "imu_accel"})


def normal_force_wrench(foot_force: ArrayLike) -> NDArray[np.float64]:
    """``(N, 2, 6)`` foot wrenches from ``(N, 2)`` normal forces alone: each along world z, with zero torque."""
    f = np.asarray(foot_force, dtype=float)
    out = np.zeros((*f.shape, 6))
    out[..., 2] = f
    return out


class TrajectoryRecorder:
    """Appends one sample per call to :meth:`record`; :meth:`finish` stacks them into a :class:`Trajectory`."""

    def __init__(self, foot_wrenches: bool = True) -> None:
        """``foot_wrenches``: record the feet's contact wrenches too (what a ROS bag needs; a quarter of the
        recording's cost); without, the trajectory's ``foot_wrench`` is the normal-force fallback."""
        self._rows: dict[str, list[NDArray[Any]]] = {f.name: [] for f in fields(Trajectory)}
        self._wrenches = foot_wrenches

    def __len__(self) -> int:
        return len(self._rows["t"])

    def record(self, sim: Physics, q_ref: ArrayLike, qd_ref: ArrayLike) -> None:
        r = self._rows
        r["t"].append(np.asarray(sim.time))
        r["q"].append(sim.joint_pos())
        r["qd"].append(sim.joint_vel())
        r["q_ref"].append(np.array(q_ref, dtype=float))
        r["qd_ref"].append(np.array(qd_ref, dtype=float))
        r["torque"].append(sim.joint_torque())
        r["waist_pos"].append(sim.waist_pos())
        r["waist_quat"].append(sim.waist_quat())
        r["com"].append(sim.com_pos())
        r["com_vel"].append(sim.com_vel())
        forces = sim.foot_forces()
        r["foot_force"].append(forces)
        r["contact"].append(forces > CONTACT_THRESHOLD_N)
        r["sole_pos"].append(sim.sole_positions())
        if self._wrenches:
            r["foot_wrench"].append(sim.foot_wrenches())
        imu = sim.imu()
        r["imu_quat"].append(imu["quat"])
        r["imu_gyro"].append(imu["gyro"])
        r["imu_accel"].append(imu["accel"])

    def finish(self) -> Trajectory:
        if not self:
            raise ValueError("no samples recorded")
        return Trajectory(**{k: np.stack(v) for k, v in self._rows.items() if v or k != "foot_wrench"})
