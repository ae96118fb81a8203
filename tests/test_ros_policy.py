"""``roslaunch biped_ros policy.launch``: the shipped walking policy walks the simulated robot over ROS 1 (sim node
and policy node exchanging joint states, IMU, contacts and JointTrajectory commands), measured from the bag that
rosbag record writes."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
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
        ["roslaunch", "-p", str(port), "biped_ros", "policy.launch", f"bag:={bag}", "duration:=10",
         "realtime_factor:=0.5"],  # half real time: room for the two nodes on a loaded 2-core machine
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
    rosout = "\n".join(p.read_text() for p in (tmp_path / "ros" / "log").rglob("rosout.log"))
    done = re.search(r"walk done: (\d+) control steps acted, (\d+) on stale input", rosout)
    assert done is not None, rosout[-3000:]
    # 10 s of gait at 20 ms per step; the policy's clock-pace action makes it a few steps more or fewer
    assert 450 <= int(done[1]) <= 550 and done[2] == "0"
    assert len(commands) >= 450
    start, end = commands[0], commands[-1]  # the move to the standing pose (1.5 s) and the walk after it
    assert 9.5 <= end - start <= 12.5  # the policy kept pace with simulation time (50 Hz)
    walk = w[(w[:, 0] >= start) & (w[:, 0] <= end)]
    assert walk[-1, 1] - walk[0, 1] >= 1.0  # at least 1 m in the 10 s of gait
    assert walk[:, 2].min() > 0.5  # upright throughout: no fall
