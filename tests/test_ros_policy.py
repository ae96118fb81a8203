"""``roslaunch biped_ros policy.launch``: the shipped walking policy walks the simulated robot over ROS 1 (sim node
and policy node exchanging joint states, IMU, contacts and JointTrajectory commands), measured from the bag that
rosbag record writes."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rospy", reason="Debian ROS 1 (python3-rospy) not importable")
pytestmark = pytest.mark.ros
from rosbags.highlevel import AnyReader  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.skipif(shutil.which("roslaunch") is None or not Path("/usr/lib/rosbag/record").exists(), reason="no ROS")
def test_the_policy_walks_the_robot_over_ros(tmp_path: Path) -> None:
    port, bag = free_port(), tmp_path / "walk.bag"
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": str(tmp_path / "ros"),
        "ROS_PACKAGE_PATH": str(ROOT / "ros"),
    }
    env.pop("ROS_HOSTNAME", None)
    out = subprocess.run(
        # half real time: room for the two nodes on a loaded 2-core machine; 60 s for a node to stop after SIGINT
        # (rospy's signal handler joins its connection threads, 5 s each, before the node's last line: on a loaded
        # machine more than roslaunch's default 15 s, and the simulator's summary was lost to its SIGKILL)
        ["roslaunch", "-p", str(port), "--sigint-timeout=60", "biped_ros", "policy.launch", f"bag:={bag}",
         "duration:=10", "realtime_factor:=0.5"],
        env=env, capture_output=True, text=True, timeout=420, check=False,
    )  # fmt: skip
    log = out.stdout + out.stderr
    assert "rejected 0" in log and "Traceback" not in log, log[-3000:]
    waist, commands = [], []
    with AnyReader([bag]) as reader:
        for conn, ns, raw in reader.messages():
            if conn.topic == "/tf":
                msg: Any = reader.deserialize(raw, conn.msgtype)
                for tf in msg.transforms:
                    if tf.child_frame_id == "waist":
                        s = tf.header.stamp
                        waist.append((s.sec + 1e-9 * s.nanosec, tf.transform.translation.x, tf.transform.translation.z))
            elif conn.topic == "/biped_sim/command":
                commands.append(ns * 1e-9)
    w = np.array(waist)
    # the node's own output (output="screen"): rosout.log may lose its last lines, since the launch stops the rosout
    # node as soon as the policy node (required) exits
    rosout = "\n".join(p.read_text() for p in (tmp_path / "ros" / "log").rglob("rosout.log"))
    done = re.search(r"walk done: (\d+) control steps acted, (\d+) on stale input", log)
    assert done is not None, log[-3000:] + rosout[-3000:]
    # 10 s of gait at 20 ms per step; the policy's clock-pace action makes it a few steps more or fewer
    assert 450 <= int(done[1]) <= 550 and done[2] == "0"
    assert len(commands) >= 450
    start, end = commands[0], commands[-1]  # the move to the standing pose (1.5 s) and the walk after it
    assert 9.5 <= end - start <= 12.5  # the policy kept pace with simulation time (50 Hz)
    walk = w[(w[:, 0] >= start) & (w[:, 0] <= end)]
    assert walk[-1, 1] - walk[0, 1] >= 1.0  # at least 1 m in the 10 s of gait
    assert walk[:, 2].min() > 0.5  # upright throughout: no fall


#: A stand-in for ``biped ros sim`` that publishes /clock, a standing robot's joint states, IMU and contacts at half
#: real time, leaves the joint states out during a gap, and records every command it receives.
FAKE_SIM = r"""
import json, sys, time
import rospy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import JointTrajectory
from biped.robot.names import JOINT_NAMES

q0, (gap0, gap1), t_end, out = json.loads(sys.argv[1]), json.loads(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
rospy.init_node("biped_sim", disable_signals=True)
clock = rospy.Publisher("/clock", Clock, queue_size=10)
joints = rospy.Publisher("/joint_states", JointState, queue_size=10)
imu = rospy.Publisher("/imu", Imu, queue_size=10)
touch = rospy.Publisher("/foot_contacts", UInt8MultiArray, queue_size=10)
t, got = 0.0, []
def on_command(m):
    got.append((t, len(m.points), list(m.points[-1].positions)))
rospy.Subscriber("/biped_sim/command", JointTrajectory, on_command)
deadline = time.monotonic() + 90.0
while joints.get_num_connections() == 0 and time.monotonic() < deadline:  # the policy node is up: time starts
    time.sleep(0.05)
time.sleep(0.5)
while t < t_end:
    stamp = rospy.Time.from_sec(t)
    clock.publish(Clock(clock=stamp))
    if not gap0 <= t < gap1:
        js = JointState(name=list(JOINT_NAMES), position=q0, velocity=[0.0] * 6)
        js.header.stamp = stamp
        joints.publish(js)
    m = Imu()
    m.header.stamp = stamp
    m.orientation.w, m.linear_acceleration.z = 1.0, 9.81
    imu.publish(m)
    touch.publish(UInt8MultiArray(data=[1, 1]))
    t += 0.005
    time.sleep(0.01)
json.dump(got, open(out, "w"))
"""


@pytest.mark.skipif(not Path("/usr/bin/rosmaster").exists(), reason="no rosmaster")
def test_stale_joint_states_over_ros_give_the_standing_pose(tmp_path: Path) -> None:
    """A live ROS graph: the joint states stop for 0.5 s of simulation time; 0.1 s after the last one the policy node
    sends the standing pose (one point) instead of acting, and acts again when they come back."""
    import json
    import sys

    from biped.ros.policy_loop import STALE_AFTER_S, PolicyCore

    stand = PolicyCore(ROOT / "models" / "walk.zip", duration=4.0).standing_pose
    port = free_port()
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": str(tmp_path / "ros"),
    }
    env.pop("ROS_HOSTNAME", None)
    master = subprocess.Popen(["/usr/bin/rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)  # fmt: skip
    exe = Path(sys.executable).with_name("biped")
    gap, got_file = (2.5, 3.0), tmp_path / "got.json"
    try:
        time.sleep(2.0)
        policy = subprocess.Popen([str(exe), "ros", "policy", str(ROOT / "models" / "walk.zip"), "--duration", "4"],
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
        sim = subprocess.run(
            [sys.executable, "-c", FAKE_SIM, json.dumps(stand.tolist()), json.dumps(gap), "8.0", str(got_file)],
            env=env, capture_output=True, text=True, timeout=120, check=False,
        )  # fmt: skip
        assert sim.returncode == 0, sim.stderr[-3000:]
        try:
            log, _ = policy.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            policy.kill()
            log = policy.communicate()[0]
            raise AssertionError(f"the policy node did not end: {log[-3000:]}") from None
    finally:
        master.terminate()
        master.wait(timeout=10)
    assert "Traceback" not in log, log[-3000:]
    got = json.loads(got_file.read_text())
    acting_before = [g for g in got if g[0] < gap[0] and g[1] > 1]
    stale = [g for g in got if gap[0] + STALE_AFTER_S + 0.05 <= g[0] < gap[1]]
    acting_after = [g for g in got if g[0] >= gap[1] + 0.05 and g[1] > 1]
    assert len(acting_before) >= 5 and len(acting_after) >= 5, got
    assert len(stale) >= 3 and all(n == 1 for _, n, _ in stale), stale
    for _, _, q in stale:
        np.testing.assert_allclose(q, stand, atol=1e-9)
    done = re.search(r"walk done: (\d+) control steps acted, (\d+) on stale input", log)
    assert done is not None and int(done[2]) >= 3, log[-3000:]
