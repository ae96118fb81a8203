"""A recorded run as a ROS bag (``rosbags``; no ROS install needed): ROS 2 with MCAP storage, or ROS 1 ``.bag``.

Topics (stamps and bag times are simulation time, downsampled to ``rate_hz``, 100 Hz by default):

=====================  =================================  ==================================================
topic                  type                               content
=====================  =================================  ==================================================
/robot_description     std_msgs/String (latched)          the URDF (:func:`biped.robot.urdf.to_urdf`)
/joint_states          sensor_msgs/JointState             measured position, velocity, effort (applied torque)
/joint_references      sensor_msgs/JointState             the tracked target: position, velocity; no effort
/tf                    tf2_msgs/TFMessage                 world -> waist (simulation) and every leg link
/tf_static             tf2_msgs/TFMessage (latched)       foot -> sole frames
/com                   geometry_msgs/PointStamped         whole-robot centre of mass, world frame
/foot_contacts         std_msgs/UInt8MultiArray           [left, right], 1 = touching (normal force > 1 N)
/<side>_foot/wrench    geometry_msgs/WrenchStamped        net floor wrench on the foot, in the sole frame
/imu                   sensor_msgs/Imu                    waist IMU (frame ``waist``): orientation, gyro, accelerometer
=====================  =================================  ==================================================

The foot wrench is the net contact wrench of the floor on the foot: force (N) and torque (N·m) about the
``<side>_sole`` site, expressed in the ``<side>_sole`` frame, summed over MuJoCo's contacts of the foot
(:meth:`biped.sim.simulator.Simulator.foot_wrenches`, recorded in the trajectory's ``foot_wrench``);
``-torque_y / force_z`` is the foot's centre of pressure ahead of the sole point. A trajectory saved before
wrenches were recorded loads with the normal force only (:meth:`biped.sim.trajectory.Trajectory.load`).

"Latched" is ROS 1 ``latching=1`` and ROS 2 ``transient_local`` durability, so late subscribers (RViz, Foxglove)
still get the URDF and the static frames. The link transforms come from the URDF's own joint origins
(:mod:`biped.ros.frames`), so RViz and Foxglove draw the same robot whether or not robot_state_publisher runs. A
message stamped at simulation time 0 is filed at 1 ns in the bag (:func:`bag_time`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from biped.errors import BipedError
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.urdf import to_urdf
from biped.ros.frames import (
    UNKNOWN_COVARIANCE,
    WORLD_FRAME,
    FrameTransform,
    compose,
    joint_transforms,
    static_transforms,
    waist_transform,
    wrench_in_frame,
    wxyz_to_xyzw,
)
from biped.sim.trajectory import Trajectory

BagFormat = Literal["ros1", "ros2"]
BAG_FORMATS: tuple[BagFormat, ...] = ("ros1", "ros2")
DEFAULT_RATE_HZ = 100.0
#: rosbag2 metadata version written (8 is read by rosbag2 since Jazzy; rosbags writes 8 or 9 only).
ROSBAG2_VERSION: Literal[8] = 8

TOPIC_ROBOT_DESCRIPTION = "/robot_description"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_JOINT_REFERENCES = "/joint_references"
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_COM = "/com"
TOPIC_FOOT_CONTACTS = "/foot_contacts"
TOPIC_IMU = "/imu"


def foot_wrench_topic(side: names.Side) -> str:
    return f"/{names.foot_name(side)}/wrench"


T_STRING = "std_msgs/msg/String"
T_JOINT_STATE = "sensor_msgs/msg/JointState"
T_TF = "tf2_msgs/msg/TFMessage"
T_POINT = "geometry_msgs/msg/PointStamped"
T_CONTACTS = "std_msgs/msg/UInt8MultiArray"
T_WRENCH = "geometry_msgs/msg/WrenchStamped"
T_IMU = "sensor_msgs/msg/Imu"

#: Every topic the writer creates, with its message type.
TOPICS: dict[str, str] = {
    TOPIC_ROBOT_DESCRIPTION: T_STRING,
    TOPIC_JOINT_STATES: T_JOINT_STATE,
    TOPIC_JOINT_REFERENCES: T_JOINT_STATE,
    TOPIC_TF: T_TF,
    TOPIC_TF_STATIC: T_TF,
    TOPIC_COM: T_POINT,
    TOPIC_FOOT_CONTACTS: T_CONTACTS,
    **{foot_wrench_topic(s): T_WRENCH for s in names.SIDES},
    TOPIC_IMU: T_IMU,
}
LATCHED_TOPICS: frozenset[str] = frozenset({TOPIC_ROBOT_DESCRIPTION, TOPIC_TF_STATIC})

_LATCHED_QOS = Qos(
    QosHistory.KEEP_LAST,
    1,
    QosReliability.RELIABLE,
    QosDurability.TRANSIENT_LOCAL,
    QosTime(0, 0),
    QosTime(0, 0),
    QosLiveliness.AUTOMATIC,
    QosTime(0, 0),
    False,
)


class BagError(BipedError, ValueError):
    """A bag cannot be written where or how it was asked for."""


def bag_format(path: str | Path, fmt: str | None = None) -> BagFormat:
    """``fmt`` if given, else from the name: ``.bag`` is ROS 1; ``.mcap`` or no suffix is a ROS 2 bag."""
    if fmt is not None:
        if fmt not in BAG_FORMATS:
            raise BagError(f"bag format must be one of {', '.join(BAG_FORMATS)} (got {fmt!r})")
        return fmt
    suffix = Path(path).suffix.lower()
    if suffix == ".bag":
        return "ros1"
    if suffix in ("", ".mcap"):
        return "ros2"
    raise BagError(f"bag path must end in .bag (ROS 1), .mcap or nothing (ROS 2 directory), got {str(path)!r}")


def ros2_bag_dir(path: str | Path) -> Path:
    """Where a ROS 2 bag for ``path`` goes: a directory; ``run.mcap`` becomes ``run/`` holding ``run.mcap``."""
    p = Path(path)
    return p.with_suffix("") if p.suffix.lower() == ".mcap" else p


def typestore_for(fmt: BagFormat) -> Typestore:
    """Message definitions: ROS 1 Noetic (plus tf2_msgs, which rosbags lacks) or ROS 2 Humble."""
    if fmt == "ros1":
        ts = get_typestore(Stores.ROS1_NOETIC)
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", T_TF))
        return ts
    return get_typestore(Stores.ROS2_HUMBLE)


def downsample_indices(t: ArrayLike, rate_hz: float | None) -> NDArray[np.intp]:
    """Indices of the first sample in each ``1/rate_hz`` bin of ``t`` (all samples when ``rate_hz`` is None or the
    run is already slower)."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return np.zeros(0, dtype=np.intp)
    if rate_hz is None:
        return np.arange(len(t))
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise BagError(f"bag rate must be a finite number > 0 Hz (got {rate_hz})")
    bins = np.floor((t - t[0]) * rate_hz + 1e-9).astype(np.int64)
    keep = np.concatenate([[True], bins[1:] != bins[:-1]])
    return np.flatnonzero(keep)


def bag_time(ns: int) -> int:
    """The time a message is filed under in the bag: its stamp, but at least 1 ns, because ROS 1's rosbag refuses
    index time 0 (``ros::TIME_MIN``) and a run starts at simulation time 0. Header stamps stay exact."""
    return max(ns, 1)


def link_transforms(robot: RobotConfig, traj: Trajectory, i: int) -> list[FrameTransform]:
    """World -> waist and every link at sample ``i``: the dynamic part of the tf tree."""
    return [waist_transform(traj.waist_pos[i], traj.waist_quat[i]), *joint_transforms(robot, traj.q[i])]


class _Messages:
    """Builds messages for one typestore (ROS 1 headers carry ``seq``, ROS 2 ones do not)."""

    def __init__(self, ts: Typestore, fmt: BagFormat) -> None:
        self.ts, self.fmt = ts, fmt
        self.T = ts.types

    def _time(self, ns: int) -> Any:
        return self.T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, ns: int, frame: str, seq: int = 0) -> Any:
        H = self.T["std_msgs/msg/Header"]
        if self.fmt == "ros1":
            return H(seq=seq, stamp=self._time(ns), frame_id=frame)
        return H(stamp=self._time(ns), frame_id=frame)

    def string(self, text: str) -> Any:
        return self.T[T_STRING](data=text)

    def joint_state(self, ns: int, seq: int, pos: NDArray[Any], vel: NDArray[Any], eff: NDArray[Any] | None) -> Any:
        return self.T[T_JOINT_STATE](
            header=self.header(ns, "", seq),
            name=list(names.JOINT_NAMES),
            position=np.asarray(pos, dtype=np.float64),
            velocity=np.asarray(vel, dtype=np.float64),
            effort=np.zeros(0) if eff is None else np.asarray(eff, dtype=np.float64),
        )

    def tf(self, ns: int, transforms: list[FrameTransform]) -> Any:
        G = self.T
        out = []
        for tf in transforms:
            x, y, z = (float(v) for v in tf.translation)
            qx, qy, qz, qw = (float(v) for v in tf.rotation)
            out.append(
                G["geometry_msgs/msg/TransformStamped"](
                    header=self.header(ns, tf.parent),
                    child_frame_id=tf.child,
                    transform=G["geometry_msgs/msg/Transform"](
                        translation=G["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                        rotation=G["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                    ),
                )
            )
        return G[T_TF](transforms=out)

    def point(self, ns: int, seq: int, frame: str, p: NDArray[Any]) -> Any:
        x, y, z = (float(v) for v in p)
        return self.T[T_POINT](
            header=self.header(ns, frame, seq), point=self.T["geometry_msgs/msg/Point"](x=x, y=y, z=z)
        )

    def contacts(self, flags: NDArray[np.bool_]) -> Any:
        G = self.T
        dim = G["std_msgs/msg/MultiArrayDimension"](
            label=",".join(names.foot_name(s) for s in names.SIDES), size=len(flags), stride=len(flags)
        )
        layout = G["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0)
        return G[T_CONTACTS](layout=layout, data=np.asarray(flags, dtype=np.uint8))

    def wrench(self, ns: int, seq: int, frame: str, wrench: NDArray[Any]) -> Any:
        G = self.T
        fx, fy, fz, tx, ty, tz = (float(v) for v in wrench)
        return G[T_WRENCH](
            header=self.header(ns, frame, seq),
            wrench=G["geometry_msgs/msg/Wrench"](
                force=G["geometry_msgs/msg/Vector3"](x=fx, y=fy, z=fz),
                torque=G["geometry_msgs/msg/Vector3"](x=tx, y=ty, z=tz),
            ),
        )

    def imu(self, ns: int, seq: int, quat_wxyz: NDArray[Any], gyro: NDArray[Any], accel: NDArray[Any]) -> Any:
        G = self.T
        x, y, z, w = (float(v) for v in wxyz_to_xyzw(quat_wxyz))
        unknown = np.array(UNKNOWN_COVARIANCE)
        return G[T_IMU](
            header=self.header(ns, names.WAIST, seq),
            orientation=G["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
            orientation_covariance=unknown,
            angular_velocity=G["geometry_msgs/msg/Vector3"](*(float(v) for v in gyro)),
            angular_velocity_covariance=unknown.copy(),
            linear_acceleration=G["geometry_msgs/msg/Vector3"](*(float(v) for v in accel)),
            linear_acceleration_covariance=unknown.copy(),
        )

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        if self.fmt == "ros1":
            return bytes(self.ts.serialize_ros1(msg, msgtype))
        return bytes(self.ts.serialize_cdr(msg, msgtype))


def _check_trajectory(traj: Trajectory) -> None:
    if len(traj) == 0:
        raise BagError("cannot write a bag of an empty trajectory")
    if not np.all(np.diff(traj.t) > 0):
        raise BagError("trajectory times must be strictly increasing")
    if not (np.isfinite(traj.t).all() and traj.t[0] >= 0):
        raise BagError(f"trajectory times must be finite and >= 0 s (simulation time), got t[0] = {traj.t[0]}")
    shape = (len(traj), len(names.SIDES), 6)
    if traj.foot_wrench.shape != shape:
        raise BagError(f"foot_wrench must have shape {shape} (got {traj.foot_wrench.shape})")
    if not np.isfinite(traj.foot_wrench).all():
        raise BagError("foot_wrench must be finite")


def _bag_messages(
    traj: Trajectory, robot: RobotConfig, m: _Messages, rate_hz: float | None
) -> Iterator[tuple[str, int, Any]]:
    """``(topic, time_ns, message)`` for a run, in time order; the latched topics first, at the first stamp."""
    idx = downsample_indices(traj.t, rate_hz)
    t0 = round(float(traj.t[idx[0]]) * 1e9)
    yield TOPIC_ROBOT_DESCRIPTION, t0, m.string(to_urdf(robot))
    statics = static_transforms(robot)
    yield TOPIC_TF_STATIC, t0, m.tf(t0, statics)
    for seq, i in enumerate(idx):
        ns = round(float(traj.t[i]) * 1e9)
        yield TOPIC_JOINT_STATES, ns, m.joint_state(ns, seq, traj.q[i], traj.qd[i], traj.torque[i])
        yield TOPIC_JOINT_REFERENCES, ns, m.joint_state(ns, seq, traj.q_ref[i], traj.qd_ref[i], None)
        dynamic = link_transforms(robot, traj, i)
        yield TOPIC_TF, ns, m.tf(ns, dynamic)
        yield TOPIC_COM, ns, m.point(ns, seq, WORLD_FRAME, traj.com[i])
        yield TOPIC_FOOT_CONTACTS, ns, m.contacts(traj.contact[i])
        if traj.has_imu:
            yield TOPIC_IMU, ns, m.imu(ns, seq, traj.imu_quat[i], traj.imu_gyro[i], traj.imu_accel[i])
        tree = dynamic + statics
        for k, side in enumerate(names.SIDES):
            sole = names.sole_site(side)
            R = compose(tree, WORLD_FRAME, sole)[:3, :3]
            yield foot_wrench_topic(side), ns, m.wrench(ns, seq, sole, wrench_in_frame(traj.foot_wrench[i, k], R))


def _write_ros1(path: Path, traj: Trajectory, robot: RobotConfig, rate_hz: float | None) -> None:
    m = _Messages(typestore_for("ros1"), "ros1")
    with Writer1(path) as writer:
        conns = {
            topic: writer.add_connection(
                topic, msgtype, typestore=m.ts, latching=1 if topic in LATCHED_TOPICS else None
            )
            for topic, msgtype in TOPICS.items()
        }
        for topic, ns, msg in _bag_messages(traj, robot, m, rate_hz):
            writer.write(conns[topic], bag_time(ns), m.serialize(msg, TOPICS[topic]))


def _write_ros2(path: Path, traj: Trajectory, robot: RobotConfig, rate_hz: float | None) -> None:
    m = _Messages(typestore_for("ros2"), "ros2")
    with Writer2(path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            topic: writer.add_connection(
                topic,
                msgtype,
                typestore=m.ts,
                offered_qos_profiles=[_LATCHED_QOS] if topic in LATCHED_TOPICS else [],
            )
            for topic, msgtype in TOPICS.items()
        }
        for topic, ns, msg in _bag_messages(traj, robot, m, rate_hz):
            writer.write(conns[topic], bag_time(ns), m.serialize(msg, TOPICS[topic]))


def write_bag(
    traj: Trajectory,
    robot: RobotConfig,
    path: str | Path,
    *,
    fmt: str | None = None,
    rate_hz: float | None = DEFAULT_RATE_HZ,
) -> Path:
    """Write a run as a ROS bag and return its path (a ``.bag`` file, or a ROS 2 bag directory).

    The format comes from ``fmt`` (``"ros1"``/``"ros2"``) or the name (see :func:`bag_format`). The bag is built
    beside the target and moved into place when complete, so a failure leaves any earlier bag at ``path`` intact;
    an existing bag there is replaced. ``rate_hz=None`` keeps every sample.
    """
    kind = bag_format(path, fmt)
    _check_trajectory(traj)
    downsample_indices(traj.t[:1], rate_hz)  # validates the rate before anything is written
    target = Path(path) if kind == "ros1" else ros2_bag_dir(path)
    if target.exists():
        if kind == "ros1" and not target.is_file():
            raise BagError(f"{target} exists and is not a file")
        if kind == "ros2" and not (target.is_dir() and (target / "metadata.yaml").is_file()):
            raise BagError(f"{target} exists and is not a ROS 2 bag directory; not overwriting it")
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}."))
    try:
        # Built under its final name inside the staging folder: rosbag2 names its MCAP file after the directory.
        built = staging / target.name
        (_write_ros1 if kind == "ros1" else _write_ros2)(built, traj, robot, rate_hz)
        if kind == "ros1":
            os.replace(built, target)
        else:
            old = staging / ".replaced"
            if target.exists():
                os.replace(target, old)
            try:
                os.replace(built, target)
            except BaseException:
                if old.exists():  # put the previous bag back before the staging folder goes
                    os.replace(old, target)
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target
