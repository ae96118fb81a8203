"""``biped ros sim`` as a live ROS 1 node against a real rosmaster on loopback, started and stopped here.

The node runs in a subprocess at twice real time; the test process is a rospy node that commands it and listens.
Every wait polls simulation time (the stamps of /joint_states) with a timeout: no sleeps that race.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from biped.robot.config import load_robot
from biped.robot.names import JOINT_NAMES

rospy = pytest.importorskip("rospy", reason="Debian ROS 1 (python3-rospy) not importable")
pytestmark = pytest.mark.ros

Client = pytest.importorskip("dynamic_reconfigure.client", reason="python3-dynamic-reconfigure missing").Client
from rosgraph_msgs.msg import Log  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

CROUCH = np.array([-0.25, 0.5, -0.25] * 2)
SQUAT = np.array([-0.45, 0.9, -0.45] * 2)
REALTIME_FACTOR = 2.0
TIMEOUT = 30.0  # s of wall time for anything to happen
MASTER = "/usr/bin/rosmaster"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


@dataclass
class Sample:
    t: float
    q: np.ndarray
    effort: np.ndarray
    qd: np.ndarray


class Listener:
    """Keeps every message of a topic with its stamp; waits on a condition."""

    def __init__(self) -> None:
        self.cv = threading.Condition()
        self.states: list[Sample] = []
        self.refs: dict[float, np.ndarray] = {}
        self.errors: list[str] = []
        self.tf_children: set[str] = set()
        self.waist: list[tuple[float, float, float]] = []  # (t, x, z) of world -> waist

    def on_state(self, msg: JointState) -> None:
        assert tuple(msg.name) == JOINT_NAMES
        with self.cv:
            t, q, qd = msg.header.stamp.to_sec(), np.array(msg.position), np.array(msg.velocity)
            self.states.append(Sample(t, q, np.array(msg.effort), qd))
            self.cv.notify_all()

    def on_ref(self, msg: JointState) -> None:
        with self.cv:
            self.refs[round(msg.header.stamp.to_sec(), 6)] = np.array(msg.position)

    def on_log(self, msg: Log) -> None:
        if msg.name == "/biped_sim" and msg.level >= Log.ERROR:
            with self.cv:
                self.errors.append(msg.msg)
                self.cv.notify_all()

    def on_tf(self, msg: TFMessage) -> None:
        with self.cv:
            for t in msg.transforms:
                self.tf_children.add(t.child_frame_id)
                if t.child_frame_id == "waist":
                    tr = t.transform.translation
                    self.waist.append((t.header.stamp.to_sec(), tr.x, tr.z))

    def wait(self, pred: Callable[[], bool], what: str, timeout: float = TIMEOUT) -> None:
        with self.cv:
            if not self.cv.wait_for(pred, timeout=timeout):
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    @property
    def now(self) -> float:
        with self.cv:
            return self.states[-1].t if self.states else -1.0

    def wait_sim(self, t: float) -> None:
        self.wait(lambda: bool(self.states) and self.states[-1].t >= t, f"simulation time {t:.2f} s")

    def between(self, t0: float, t1: float) -> list[Sample]:
        with self.cv:
            return [s for s in self.states if t0 <= s.t <= t1]

    def ref(self, t: float) -> np.ndarray:
        """The reference published with stamp ``t`` (waiting for it: the topics arrive independently)."""
        key = round(t, 6)
        self.wait(lambda: key in self.refs, f"the reference stamped {t:.3f} s")
        with self.cv:
            return self.refs[key]

    def tracking_errors(self, samples: list[Sample]) -> list[float]:
        return [float(np.abs(self.ref(s.t) - s.q).max()) for s in samples]

    def at(self, t: float) -> Sample:
        """The last state at or before ``t``."""
        with self.cv:
            return [s for s in self.states if s.t <= t][-1]


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """A rosmaster on a free loopback port, and this process's environment pointing at it."""
    if not Path(MASTER).exists():
        pytest.skip("rosmaster not installed")
    home = tmp_path_factory.mktemp("ros_home")
    port = free_port()
    env = {
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": str(home),
        "ROS_LOG_DIR": str(home / "log"),
    }
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env.items():
            mp.setenv(k, v)
        mp.delenv("ROS_HOSTNAME", raising=False)
        log = (home / "master.log").open("wb")
        master = subprocess.Popen([MASTER, "--core", "-p", str(port)], stdout=log, stderr=subprocess.STDOUT)
        try:
            import rosgraph

            deadline = time.monotonic() + TIMEOUT
            while not rosgraph.Master("/pytest").is_online():
                if master.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"rosmaster did not come up: {(home / 'master.log').read_text()}")
                time.sleep(0.05)
            yield env
        finally:
            stop(master)
            log.close()


@pytest.fixture(scope="module")
def sim(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Listener]:
    """``biped ros sim`` in a subprocess, and this process as a listening rospy node."""
    out = tmp_path_factory.mktemp("sim") / "sim.log"
    log = out.open("wb")
    cmd = [sys.executable, "-m", "biped.cli.main", "ros", "sim", "--realtime-factor", str(REALTIME_FACTOR)]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, **ros_env})
    listener = Listener()
    try:
        rospy.init_node("pytest_commander", anonymous=True, disable_signals=True)
        rospy.Subscriber("/joint_states", JointState, listener.on_state, queue_size=1000)
        rospy.Subscriber("/joint_references", JointState, listener.on_ref, queue_size=1000)
        rospy.Subscriber("/rosout", Log, listener.on_log, queue_size=100)
        rospy.Subscriber("/tf", TFMessage, listener.on_tf, queue_size=100)
        listener.wait(lambda: len(listener.states) > 5 or proc.poll() is not None, "the first joint states")
        assert proc.poll() is None, out.read_text()
        listener.publisher = rospy.Publisher("/biped_sim/command", JointTrajectory, queue_size=10, latch=False)  # type: ignore[attr-defined]
        listener.wait(lambda: listener.publisher.get_num_connections() > 0, "the sim to subscribe")  # type: ignore[attr-defined]
        yield listener
    finally:
        rospy.signal_shutdown("tests done")
        stop(proc)
        log.close()
        assert "Traceback" not in out.read_text(), out.read_text()


def trajectory(points: list[tuple[float, Any, Any]], names: Any = JOINT_NAMES, stamp: float = 0.0) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = rospy.Time.from_sec(stamp)
    msg.joint_names = list(names)
    for t, q, qd in points:
        msg.points.append(
            JointTrajectoryPoint(positions=list(q), velocities=list(qd), time_from_start=rospy.Duration.from_sec(t))
        )
    return msg


def send(sim: Listener, msg: JointTrajectory) -> float:
    """Publish a command; returns the simulation time just before it was sent."""
    t = sim.now
    sim.publisher.publish(msg)  # type: ignore[attr-defined]
    return t


def go_to(sim: Listener, q: np.ndarray, duration: float = 0.6, settle: float = 0.6) -> None:
    t = send(sim, trajectory([(duration, q, [])]))
    sim.wait_sim(t + duration + settle)


def test_follows_a_trajectory(sim: Listener) -> None:
    go_to(sim, CROUCH)
    t0 = send(sim, trajectory([(0.5, (CROUCH + SQUAT) / 2, []), (1.0, SQUAT, [])]))
    sim.wait_sim(t0 + 1.8)
    moving = sim.between(t0, t0 + 1.8)
    assert len(moving) > 100
    assert max(sim.tracking_errors(moving)) < 0.05  # tracked all the way down
    np.testing.assert_allclose(sim.ref(moving[-1].t), SQUAT)
    assert np.abs(moving[-1].q - SQUAT).max() < 0.05
    assert np.abs(moving[0].q - SQUAT).max() > 0.3  # it really moved


def test_hermite_waypoints_with_absolute_stamps(sim: Listener) -> None:
    """Positions + velocities of a sine, stamped in simulation time: the live reference is the sine."""
    go_to(sim, CROUCH)
    start = sim.now + 0.3
    amp, w = np.array([-0.1, 0.2, -0.1] * 2), 2 * math.pi  # squat and rise at 1 Hz, feet flat
    ts = np.arange(0.0, 1.01, 0.1)
    pts = [(t, CROUCH + amp * math.sin(w * t), amp * w * math.cos(w * t)) for t in ts]
    send(sim, trajectory(pts, stamp=start))
    sim.wait_sim(start + 1.0)
    window = sim.between(start + 0.02, start + 0.98)
    assert len(window) > 40
    for sample in window:
        # cubic Hermite through samples every 0.1 s of a 1 Hz sine: within 1e-3 rad of it
        np.testing.assert_allclose(sim.ref(sample.t), CROUCH + amp * math.sin(w * (sample.t - start)), atol=1e-3)
    assert max(sim.tracking_errors(window)) < 0.05


NAMES = list(JOINT_NAMES)
Q = list(CROUCH)
BAD = {
    "unknown joint": (trajectory([(1.0, Q, [])], names=[*NAMES[:5], "left_toe"]), "unknown joint(s) left_toe"),
    "missing joint": (trajectory([(1.0, Q[:5], [])], names=NAMES[:5]), "missing joint(s) right_ankle"),
    "time not increasing": (trajectory([(1.0, Q, []), (1.0, Q, [])]), "strictly increasing"),
    "size mismatch": (trajectory([(1.0, Q[:4], [])]), "positions has 4 values"),
    "nan position": (trajectory([(1.0, [math.nan, *Q[1:]], [])]), "positions contains NaN"),
    "inf velocity": (trajectory([(1.0, Q, [math.inf, *[0.0] * 5])]), "velocities contains NaN or inf"),
}


@pytest.mark.parametrize("kind", list(BAD))
def test_bad_trajectory_is_rejected_and_the_robot_holds(sim: Listener, kind: str) -> None:
    msg, expected = BAD[kind]
    go_to(sim, CROUCH)
    t0 = send(sim, trajectory([(2.0, SQUAT, [])]))  # a slow squat...
    sim.wait_sim(t0 + 0.8)
    with sim.cv:
        n_err = len(sim.errors)
    t_bad = send(sim, msg)  # ...interrupted by a bad command
    sim.wait(lambda: len(sim.errors) > n_err, f"the rejection of {kind!r} on /rosout")
    with sim.cv:
        err = sim.errors[-1]
    assert "rejected trajectory command" in err and expected in err and "holding position" in err
    held = sim.at(t_bad + 0.2).q
    sim.wait_sim(t_bad + 1.7)
    late = sim.at(t_bad + 1.7)
    ref = sim.ref(late.t)
    assert np.abs(ref - held).max() < 0.05  # the reference stopped where the robot was
    assert np.abs(late.q - held).max() < 0.05  # and the robot stayed there...
    assert np.abs(late.q - SQUAT).max() > 0.15  # ...instead of finishing the squat (due at t0 + 2)


def test_gain_change_through_dynamic_reconfigure(sim: Listener) -> None:
    go_to(sim, CROUCH)
    client = Client("/biped_sim", timeout=TIMEOUT)
    try:
        default = client.get_configuration(timeout=TIMEOUT)
        assert default["hip_kp"] == 60.0 and default["knee_kd"] == 10.0  # paper Table II
        result = client.update_configuration({"hip_kp": 7.0, "hip_ki": 0.0, "hip_kd": 0.0})
        assert result["hip_kp"] == 7.0
        assert rospy.get_param("/biped_sim/hip_kp") == 7.0
        t = sim.now
        sim.wait_sim(t + 0.5)
        # pure P with kp = 7 on the hips, holding (qd_ref = 0): effort = 7 (q_ref - q) - b qd with b the motor's
        # back-EMF slope, from the next published state on (the torque is of the step before the published state)
        b = load_robot().back_emf_damping
        checked, hips = 0, [0, 3]
        for s in sim.between(t + 0.1, t + 0.5):
            expected = 7.0 * (sim.ref(s.t) - s.q) - b * s.qd
            np.testing.assert_allclose(s.effort[hips], expected[hips], atol=1e-4)
            checked += 1
        assert checked > 20
        assert np.abs(s.effort[hips]).max() > 5e-4  # a real error, well above the tolerance: not 0 = 0
    finally:
        client.update_configuration({"hip_kp": 60.0, "hip_ki": 10.0, "hip_kd": 20.0})
        client.close()


def test_biped_ros_gains_command(ros_env: dict[str, str], sim: Listener) -> None:
    """``biped ros gains`` shows and sets the live gains (Debian ships neither rqt_reconfigure nor a working
    dynparam, so this is the command-line tuner)."""
    env = {**os.environ, **ros_env}
    base = [sys.executable, "-m", "biped.cli.main", "ros", "gains"]
    out = subprocess.run([*base, "knee_kd=12.5"], env=env, capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 0, out.stderr
    assert "knee_kd=12.5" in out.stdout.split() and "hip_kp=60" in out.stdout.split()
    assert rospy.get_param("/biped_sim/knee_kd") == 12.5
    out = subprocess.run([*base, "knee_kd=10"], env=env, capture_output=True, text=True, timeout=60, check=False)
    assert "knee_kd=10" in out.stdout.split()


def test_publishes_the_waist_on_tf(sim: Listener) -> None:
    sim.wait(lambda: "waist" in sim.tf_children, "world -> waist on /tf")


def test_gait_publisher_walks_the_robot(sim: Listener, ros_env: dict[str, str]) -> None:
    """``biped ros gait`` streams the spline gait to the sim node, which walks it."""
    go_to(sim, CROUCH)
    t0 = sim.now
    cmd = [sys.executable, "-m", "biped.cli.main", "ros", "gait", "--duration", "3.82"]  # the shortest walk
    out = subprocess.run(cmd, env={**os.environ, **ros_env}, capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert "trajectory windows covering 3.82 s of gait" in out.stdout
    with sim.cv:
        walk = [(t, x, z) for t, x, z in sim.waist if t >= t0]
    assert walk[-1][1] - walk[0][1] > 0.15  # forward, by about one stride
    assert min(z for _, _, z in walk) > 0.5  # upright throughout


@pytest.mark.skipif(shutil.which("rosbag") is None, reason="rosbag not installed")
def test_rosbag_play_replays_a_written_bag(ros_env: dict[str, str], sim: Listener, robot: Any, tmp_path: Path) -> None:
    """ROS 1's own ``rosbag play`` republishes a bag from :func:`write_bag`, the latched URDF included; topics are
    remapped away from the live sim's."""
    from biped.robot.urdf import to_urdf
    from biped.ros.bag import write_bag
    from biped.sim.trajectory import Trajectory

    n = 30
    z = np.zeros((n, 6))
    traj = Trajectory(
        t=np.linspace(0.0, 0.29, n), q=z + CROUCH, qd=z, q_ref=z + CROUCH, qd_ref=z, torque=z,
        waist_pos=np.tile([0.0, 0.0, 0.6], (n, 1)), waist_quat=np.tile([1.0, 0, 0, 0], (n, 1)),
        com=np.tile([0.0, 0.0, 0.5], (n, 1)), com_vel=np.zeros((n, 3)), foot_force=np.full((n, 2), 19.0),
        contact=np.ones((n, 2), bool), sole_pos=np.zeros((n, 2, 3)),
    )  # fmt: skip
    bag = write_bag(traj, robot, tmp_path / "replay.bag")
    got: dict[str, list[Any]] = {"desc": [], "com": []}
    cv = threading.Condition()

    def keep(key: str) -> Callable[[Any], None]:
        def cb(msg: Any) -> None:
            with cv:
                got[key].append(msg)
                cv.notify_all()

        return cb

    from geometry_msgs.msg import PointStamped
    from std_msgs.msg import String

    subs = [
        rospy.Subscriber("/replay/robot_description", String, keep("desc")),
        rospy.Subscriber("/replay/com", PointStamped, keep("com")),
    ]
    play = ["rosbag", "play", "-q", "--wait-for-subscribers", str(bag), "--topics", "/robot_description", "/com"]
    out = subprocess.run(
        [*play, "/robot_description:=/replay/robot_description", "/com:=/replay/com"],
        env={**os.environ, **ros_env}, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "invalid time" not in out.stderr, out.stderr
    with cv:
        cv.wait_for(lambda: len(got["com"]) == n and got["desc"], timeout=TIMEOUT)
    for s in subs:
        s.unregister()
    assert got["desc"][0].data == to_urdf(robot)
    assert len(got["com"]) == n
    assert got["com"][0].header.stamp.to_sec() == 0.0 and got["com"][-1].point.z == 0.5


@pytest.mark.skipif(shutil.which("roslaunch") is None, reason="roslaunch not installed")
def test_launch_file_lists_its_nodes() -> None:
    """The launch file parses and starts the sim, the gait publisher and robot_state_publisher."""
    root = Path(__file__).resolve().parents[1] / "ros"
    env = {**os.environ, "ROS_PACKAGE_PATH": str(root)}
    out = subprocess.run(
        ["roslaunch", "--nodes", "biped_ros", "biped.launch"], env=env, capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    assert set(out.stdout.split()) == {"/biped_sim", "/biped_gait", "/robot_state_publisher"}
