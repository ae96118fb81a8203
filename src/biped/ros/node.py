"""ROS 1 adapter (rospy, dynamic_reconfigure): the only module of the package that imports ROS.

It converts messages to and from the plain types of :mod:`biped.ros.command` and wires topics, the parameter server
and dynamic_reconfigure to :class:`biped.ros.simloop.SimCore` and :mod:`biped.ros.gait_stream`; all logic lives
there. A ROS 2 port replaces this file only (``docs/ros.md``).

Sim node ``biped_sim`` (names relative to the node's namespace, ``~`` = private):

- publishes ``joint_states`` (sensor_msgs/JointState: position, velocity, effort = applied torque),
  ``joint_references`` (sensor_msgs/JointState: the reference the PID tracks), ``imu`` (sensor_msgs/Imu: the waist
  IMU in the ``waist`` frame, orientation, gyro, accelerometer), ``foot_contacts`` (std_msgs/UInt8MultiArray:
  [left, right], 1 = touching), ``/tf`` (world -> waist; with ``all_tf`` every link too, for use without
  robot_state_publisher) and ``/clock`` (simulation time), at ``publish_rate_hz`` of simulation time. Every stamp
  is simulation time.
- subscribes ``~command`` (trajectory_msgs/JointTrajectory), validated like joint_trajectory_controller; a rejected
  command is logged with ``rospy.logerr`` and the robot holds its measured position.
- serves the PID gains through dynamic_reconfigure (``~set_parameters``; ``rosrun rqt_reconfigure
  rqt_reconfigure``).

Policy node ``biped_policy`` (:func:`run_policy_node`): a walking-task policy (:mod:`biped.ros.policy_loop`) reading
``joint_states``, ``imu``, ``foot_contacts`` and ``/clock`` and sending one JointTrajectory per control step (50 Hz
of simulation time) to ``/biped_sim/command``; the standing pose when the joint state is stale.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rospy
from dynamic_reconfigure.server import Server
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from numpy.typing import ArrayLike, NDArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header, MultiArrayDimension, MultiArrayLayout, UInt8MultiArray
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from biped.control.pid import GainsConfig
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.names import JOINT_NAMES
from biped.ros.command import CommandError, JointTrajectoryCommand, TrajectoryPoint
from biped.ros.frames import UNKNOWN_COVARIANCE, FrameTransform, joint_transforms, waist_transform, wxyz_to_xyzw
from biped.ros.gains_config import PARAM_NAMES, gains_config_type, gains_to_params, params_to_gains
from biped.ros.gait_stream import GaitFunction, StreamConfig, gait_window
from biped.ros.policy_loop import ImuSample, JointSample, PolicyCore, describe
from biped.ros.simloop import SimCore, SimState, run

SIM_NODE = "biped_sim"
GAIT_NODE = "biped_gait"
POLICY_NODE = "biped_policy"
#: Where the gait publisher sends its commands by default: the sim node's private command topic.
DEFAULT_COMMAND_TOPIC = f"/{SIM_NODE}/command"


# ---------------------------------------------------------------------------------------------- conversions
def command_from_msg(msg: JointTrajectory) -> JointTrajectoryCommand:
    return JointTrajectoryCommand(
        joint_names=list(msg.joint_names),
        points=[
            TrajectoryPoint(
                positions=list(p.positions),
                time_from_start=p.time_from_start.to_sec(),
                velocities=list(p.velocities),
                accelerations=list(p.accelerations),
                effort=list(p.effort),
            )
            for p in msg.points
        ],
        stamp=msg.header.stamp.to_sec(),
    )


def msg_from_command(cmd: JointTrajectoryCommand) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = rospy.Time.from_sec(cmd.stamp)
    msg.joint_names = list(cmd.joint_names)
    for p in cmd.points:
        msg.points.append(
            JointTrajectoryPoint(
                positions=list(p.positions),
                velocities=list(p.velocities),
                accelerations=list(p.accelerations),
                effort=list(p.effort),
                time_from_start=rospy.Duration.from_sec(p.time_from_start),
            )
        )
    return msg


def _joint_state(stamp: rospy.Time, pos: ArrayLike, vel: ArrayLike, eff: ArrayLike) -> JointState:
    return JointState(
        header=Header(stamp=stamp),
        name=list(JOINT_NAMES),
        position=np.asarray(pos, dtype=float).tolist(),
        velocity=np.asarray(vel, dtype=float).tolist(),
        effort=np.asarray(eff, dtype=float).tolist(),
    )


def _imu(stamp: rospy.Time, quat_wxyz: ArrayLike, gyro: ArrayLike, accel: ArrayLike) -> Imu:
    unknown = list(UNKNOWN_COVARIANCE)
    return Imu(
        header=Header(stamp=stamp, frame_id=names.WAIST),
        orientation=Quaternion(*map(float, wxyz_to_xyzw(quat_wxyz))),
        orientation_covariance=unknown,
        angular_velocity=Vector3(*map(float, np.asarray(gyro))),
        angular_velocity_covariance=unknown,
        linear_acceleration=Vector3(*map(float, np.asarray(accel))),
        linear_acceleration_covariance=unknown,
    )


def _contacts(flags: ArrayLike) -> UInt8MultiArray:
    f = np.asarray(flags, dtype=np.uint8)
    label = ",".join(names.foot_name(s) for s in names.SIDES)
    dim = MultiArrayDimension(label=label, size=len(f), stride=len(f))
    return UInt8MultiArray(layout=MultiArrayLayout(dim=[dim], data_offset=0), data=f.tolist())


def _tf(stamp: rospy.Time, transforms: Sequence[FrameTransform]) -> TFMessage:
    return TFMessage(
        transforms=[
            TransformStamped(
                header=Header(stamp=stamp, frame_id=tf.parent),
                child_frame_id=tf.child,
                transform=Transform(
                    translation=Vector3(*map(float, tf.translation)), rotation=Quaternion(*map(float, tf.rotation))
                ),
            )
            for tf in transforms
        ]
    )


# ---------------------------------------------------------------------------------------------- sim node
class SimNode:
    """Publishers, subscriber and reconfigure server around a :class:`SimCore`."""

    def __init__(self, robot: RobotConfig, core: SimCore, gains: GainsConfig, *, all_tf: bool = False) -> None:
        self.robot, self.core, self.all_tf = robot, core, all_tf
        self.pub_js = rospy.Publisher("joint_states", JointState, queue_size=10)
        self.pub_ref = rospy.Publisher("joint_references", JointState, queue_size=10)
        self.pub_imu = rospy.Publisher("imu", Imu, queue_size=10)
        self.pub_contacts = rospy.Publisher("foot_contacts", UInt8MultiArray, queue_size=10)
        self.pub_tf = rospy.Publisher("/tf", TFMessage, queue_size=10)
        self.pub_clock = rospy.Publisher("/clock", Clock, queue_size=10)
        self.reconfigure = Server(gains_config_type(gains), self._on_reconfigure)
        self.sub = rospy.Subscriber("~command", JointTrajectory, self._on_command, queue_size=10)

    def _on_command(self, msg: JointTrajectory) -> None:
        try:
            valid = self.core.command(command_from_msg(msg))
        except CommandError as err:
            rospy.logerr(f"rejected trajectory command: {err}; holding position")
            return
        if len(valid) == 0:
            rospy.loginfo("empty trajectory command: stopping and holding position")
        else:
            rospy.logdebug(f"accepted trajectory of {len(valid)} points over {valid.times[-1]:.3f} s")

    def _on_reconfigure(self, config: Any, level: int) -> Any:
        gains = params_to_gains(dict(config))
        self.core.set_gains(gains)
        rospy.loginfo("PID gains: " + ", ".join(f"{k}={v:g}" for k, v in gains_to_params(gains).items()))
        return config

    def publish(self, s: SimState) -> None:
        try:
            self._publish(s)
        except rospy.ROSException:
            if not rospy.is_shutdown():  # publishers close during shutdown; anything else is real
                raise

    def _publish(self, s: SimState) -> None:
        stamp = rospy.Time.from_sec(s.t)
        self.pub_clock.publish(Clock(clock=stamp))
        self.pub_js.publish(_joint_state(stamp, s.q, s.qd, s.effort))
        self.pub_ref.publish(_joint_state(stamp, s.q_ref, s.qd_ref, []))
        self.pub_imu.publish(_imu(stamp, s.imu_quat, s.imu_gyro, s.imu_accel))
        self.pub_contacts.publish(_contacts(s.foot_touch))
        tfs = [waist_transform(s.waist_pos, s.waist_quat)]
        if self.all_tf:
            tfs += joint_transforms(self.robot, s.q)
        self.pub_tf.publish(_tf(stamp, tfs))


def run_sim_node(
    robot: RobotConfig,
    gains: GainsConfig,
    *,
    publish_rate_hz: float = 100.0,
    realtime_factor: float = 1.0,
    all_tf: bool = False,
    q0: Sequence[float] | None = None,
    duration: float | None = None,
    bag: Path | None = None,
) -> SimCore:
    """Run ``biped_sim`` until shutdown (Ctrl-C, ``rosnode kill``) or ``duration`` s of simulation time."""
    from biped.ros.bag import write_bag

    core = SimCore(robot, gains, q0=None if q0 is None else np.asarray(q0), record=bag is not None)
    rospy.init_node(SIM_NODE)
    node = SimNode(robot, core, gains, all_tf=all_tf)
    rospy.loginfo(
        f"simulating at {1.0 / core.sim.dt:g} Hz, publishing at {publish_rate_hz:g} Hz, "
        f"real-time factor {realtime_factor:g}; "
        f"commands on {rospy.resolve_name('~command')}"
    )
    run(
        core,
        node.publish,
        publish_rate_hz=publish_rate_hz,
        realtime_factor=realtime_factor,
        should_stop=rospy.is_shutdown,
        duration=duration,
    )
    if bag is not None and (traj := core.trajectory()) is not None:
        rospy.loginfo(f"wrote {write_bag(traj, robot, bag)}")
    return core


# ---------------------------------------------------------------------------------------------- gait node
class _SimClock:
    """Latest ``/clock`` time, with a wait for it to pass a given time."""

    def __init__(self) -> None:
        self.t: float | None = None
        self._cv = threading.Condition()

    def on_clock(self, msg: Clock) -> None:
        with self._cv:
            self.t = msg.clock.to_sec()
            self._cv.notify_all()

    def wait_until(self, t: float, timeout: float) -> float | None:
        """The clock once it reaches ``t`` (None on timeout or shutdown)."""
        with self._cv:
            self._cv.wait_for(lambda: (self.t is not None and self.t >= t) or rospy.is_shutdown(), timeout=timeout)
            return self.t if self.t is not None and self.t >= t else None


def _wait_for_sim(clock: _SimClock, pub: rospy.Publisher, topic: str, timeout: float) -> float:
    """The simulation time once ``/clock`` ticks and someone subscribes to ``topic`` (or a :class:`CommandError`)."""
    start = clock.wait_until(-np.inf, timeout)
    if start is None:
        raise CommandError(f"no /clock within {timeout:g} s: is `biped ros sim` running?")
    deadline = time.monotonic() + timeout
    while pub.get_num_connections() == 0 and not rospy.is_shutdown():
        if time.monotonic() > deadline:
            raise CommandError(f"nobody subscribes to {topic} within {timeout:g} s")
        time.sleep(0.01)
    return start


def run_gait_node(
    reference: GaitFunction,
    t_end: float,
    *,
    cfg: StreamConfig | None = None,
    topic: str = DEFAULT_COMMAND_TOPIC,
    wait_timeout: float = 30.0,
) -> int:
    """Stream the gait to ``topic`` until gait time ``t_end`` or shutdown; returns the number of messages sent.

    Simulation time comes from ``/clock`` (published by the sim node), so this works with or without
    ``use_sim_time``.
    """
    cfg = cfg or StreamConfig()
    rospy.init_node(GAIT_NODE)
    pub = rospy.Publisher(topic, JointTrajectory, queue_size=10)
    clock = _SimClock()
    rospy.Subscriber("/clock", Clock, clock.on_clock, queue_size=10)
    start = _wait_for_sim(clock, pub, topic, wait_timeout)
    gait_t0 = start + cfg.transition
    rospy.loginfo(f"streaming the gait to {topic}: gait time 0 at simulation time {gait_t0:.2f} s, {t_end:.2f} s long")
    sent, next_send = 0, start
    while not rospy.is_shutdown():
        t = clock.wait_until(next_send, timeout=1.0)
        if t is None:
            continue
        if t - gait_t0 > t_end:
            break
        pub.publish(msg_from_command(gait_window(reference, gait_t0, t, cfg, t_end)))
        sent += 1
        next_send = t + cfg.period
    return sent


# ---------------------------------------------------------------------------------------------- policy node
class _Sensors:
    """The newest joint state, IMU and foot contacts (joint arrays reordered to ``JOINT_NAMES``)."""

    def __init__(self) -> None:
        self.joints: JointSample | None = None
        self.imu: ImuSample | None = None
        self.touch: NDArray[np.float64] | None = None
        self.cv = threading.Condition()

    def on_joints(self, msg: JointState) -> None:
        try:
            order = [list(msg.name).index(n) for n in JOINT_NAMES]
        except ValueError:
            rospy.logerr_throttle(5.0, f"joint_states without every joint of {JOINT_NAMES}: ignored")
            return
        pos, vel = np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float)
        if len(vel) != len(pos):
            rospy.logerr_throttle(5.0, "joint_states without velocities: ignored")
            return
        with self.cv:
            self.joints = JointSample(msg.header.stamp.to_sec(), pos[order], vel[order])
            self.cv.notify_all()

    def on_imu(self, msg: Imu) -> None:
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        with self.cv:
            self.imu = ImuSample(
                msg.header.stamp.to_sec(), np.array([o.w, o.x, o.y, o.z]), np.array([w.x, w.y, w.z]),
                np.array([a.x, a.y, a.z]),
            )  # fmt: skip

    def on_touch(self, msg: UInt8MultiArray) -> None:
        data = msg.data  # rospy gives uint8[] as bytes
        flags = np.frombuffer(data, dtype=np.uint8) if isinstance(data, bytes | bytearray) else np.asarray(data)
        with self.cv:
            self.touch = flags.astype(float)

    def wait_joints(self, stamp: float, timeout: float) -> tuple[JointSample | None, ImuSample | None, Any]:
        """The newest samples once a joint state stamped ``stamp`` or later is in (or after ``timeout`` s)."""
        with self.cv:
            self.cv.wait_for(lambda: self.joints is not None and self.joints.stamp >= stamp - 1e-9, timeout=timeout)
            return self.joints, self.imu, self.touch


def run_policy_node(
    core: PolicyCore, *, topic: str = DEFAULT_COMMAND_TOPIC, namespace: str = "", wait_timeout: float = 30.0
) -> PolicyCore:
    """Walk the simulated (or real) robot with ``core``'s policy over ROS until its walk ends or shutdown.

    Reads ``joint_states``, ``imu`` and ``foot_contacts`` (as ``biped ros sim`` publishes them, under
    ``namespace``) and ``/clock``; every control step of simulation time it sends the next step's references to
    ``topic`` as a JointTrajectory. The newest joint state is awaited for at most one control step of wall time; older
    than :data:`STALE_AFTER_S`, the standing pose is sent instead.
    """
    rospy.init_node(POLICY_NODE)
    pub = rospy.Publisher(topic, JointTrajectory, queue_size=10)
    sensors, clock = _Sensors(), _SimClock()
    ns = namespace.rstrip("/")
    rospy.Subscriber("/clock", Clock, clock.on_clock, queue_size=10)
    rospy.Subscriber(f"{ns}/joint_states", JointState, sensors.on_joints, queue_size=10)
    rospy.Subscriber(f"{ns}/imu", Imu, sensors.on_imu, queue_size=10)
    rospy.Subscriber(f"{ns}/foot_contacts", UInt8MultiArray, sensors.on_touch, queue_size=10)
    start = _wait_for_sim(clock, pub, topic, wait_timeout)
    pub.publish(msg_from_command(core.start(start)))
    assert core.t_policy is not None  # set by start
    tick = core.t_policy
    info = ", ".join(f"{k} {v}" for k, v in describe(core).items())
    rospy.loginfo(f"policy takes over at simulation time {tick:.2f} s ({info}); commands on {topic}")
    while not rospy.is_shutdown() and not core.done(tick):
        t = clock.wait_until(tick, timeout=1.0)
        if t is None:
            continue
        joints, imu, touch = sensors.wait_joints(tick, timeout=core.control_dt)
        cmd = core.step(t, joints, imu, touch)
        if cmd is not None:
            pub.publish(msg_from_command(cmd))
        tick += core.control_dt
        if t >= tick:  # fell behind by a whole step (slow CPU): skip to the next one instead of bursting
            tick = t + core.control_dt
    pub.publish(msg_from_command(core.stand(core.transition)))  # the walk is over: stand
    rospy.loginfo(f"walk done: {core.acted} control steps acted, {core.stale} on stale input")
    return core


# ---------------------------------------------------------------------------------------------- live tuning
def tune_gains(changes: dict[str, float], *, node: str = f"/{SIM_NODE}", timeout: float = 10.0) -> dict[str, float]:
    """Set some PID gains of a running sim node through dynamic_reconfigure (what rqt_reconfigure does) and return
    all of them as the node now has them. ``changes`` may be empty (just read)."""
    from dynamic_reconfigure.client import Client

    rospy.init_node("biped_tune", anonymous=True, disable_signals=True)
    try:
        client = Client(node, timeout=timeout)
    except rospy.ROSException:
        raise CommandError(f"no dynamic_reconfigure server at {node} within {timeout:g} s: is it running?") from None
    try:
        config = client.update_configuration(changes) if changes else client.get_configuration(timeout=timeout)
        return {name: float(config[name]) for name in PARAM_NAMES}
    finally:
        client.close()
