"""ROS bags of a run, read back with rosbags (and with ROS 1's own rosbag where it is installed)."""

from __future__ import annotations

import importlib
import importlib.util
import os
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability

from biped.control.pid import load_gains
from biped.control.servo import JointServos
from biped.kinematics.dh import sole_position
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.urdf import to_urdf
from biped.ros.bag import (
    LATCHED_TOPICS,
    TOPIC_COM,
    TOPIC_FOOT_CONTACTS,
    TOPIC_IMU,
    TOPIC_JOINT_REFERENCES,
    TOPIC_JOINT_STATES,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_TF,
    TOPIC_TF_STATIC,
    TOPICS,
    BagError,
    bag_format,
    downsample_indices,
    foot_wrench_topic,
    typestore_for,
    write_bag,
)
from biped.ros.frames import (
    WORLD_FRAME,
    FrameTransform,
    compose,
    joint_transforms,
    static_transforms,
)
from biped.sim.simulator import Simulator
from biped.sim.trajectory import Trajectory, TrajectoryRecorder

STAND = np.array([-0.25, 0.5, -0.25] * 2)  # a crouch with flat feet (hip + knee + ankle = 0)
SWAY = np.array([1.0, 0.0, 0.0, -1.0, 0.0, 0.0])  # the hips swing in anti-phase


@pytest.fixture(scope="module")
def run(robot: RobotConfig) -> Trajectory:
    """0.5 s of closed-loop servo tracking of a hip sway at the physics rate, every physics step recorded."""
    sim = Simulator(robot)
    sim.reset(STAND)
    servos = JointServos(sim, load_gains().arrays())
    rec = TrajectoryRecorder()
    w = 2 * np.pi * 2.0
    for _ in range(round(0.5 / sim.dt)):
        t = sim.time
        q_ref, qd_ref = STAND + 0.1 * np.sin(w * t) * SWAY, 0.1 * w * np.cos(w * t) * SWAY
        servos.track(q_ref, qd_ref)
        # mj_step leaves body and site poses at the pre-step qpos; refresh them so every recorded field is of one
        # instant and the tf check below can be exact.
        mujoco.mj_forward(sim.model, sim.data)
        rec.record(sim, q_ref, qd_ref)
    return rec.finish()


def read_bag(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message by topic: ``(bag time ns, message)``."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        for conn, ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((ns, reader.deserialize(raw, conn.msgtype)))
    return out


def stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def tf_list(msg: Any) -> list[FrameTransform]:
    out = []
    for ts in msg.transforms:
        tr, ro = ts.transform.translation, ts.transform.rotation
        out.append(
            FrameTransform(
                ts.header.frame_id, ts.child_frame_id, np.array([tr.x, tr.y, tr.z]), np.array([ro.x, ro.y, ro.z, ro.w])
            )
        )
    return out


@pytest.fixture(scope="module", params=["run.bag", "run.mcap"])
def bag(request: pytest.FixtureRequest, run: Trajectory, robot: RobotConfig, tmp_path_factory: Any) -> Path:
    return write_bag(run, robot, tmp_path_factory.mktemp("bag") / request.param)


def test_downsample_picks_one_sample_per_bin() -> None:
    t = np.arange(1, 1001) * 1e-3  # 1 kHz from 1 ms, as the recorder stamps after each step
    idx = downsample_indices(t, 100.0)
    assert len(idx) == 100
    np.testing.assert_allclose(np.diff(t[idx]), 0.01)
    np.testing.assert_array_equal(downsample_indices(t, None), np.arange(1000))
    slow = np.arange(10) * 0.05  # 20 Hz already: nothing dropped
    np.testing.assert_array_equal(downsample_indices(slow, 100.0), np.arange(10))


def test_format_from_name_or_flag(tmp_path: Path) -> None:
    assert bag_format("a/run.bag") == "ros1"
    assert bag_format("a/run.mcap") == "ros2"
    assert bag_format("a/run") == "ros2"
    assert bag_format("a/run.bag", "ros2") == "ros2"
    with pytest.raises(BagError, match=r"\.bag"):
        bag_format("run.txt")
    with pytest.raises(BagError, match="ros1, ros2"):
        bag_format("run.bag", "ros3")


def test_ros2_bag_is_a_directory_with_mcap(bag: Path) -> None:
    if bag.suffix == ".bag":
        assert bag.is_file()
        assert bag.read_bytes().startswith(b"#ROSBAG V2.0\n")
    else:
        assert bag.is_dir() and bag.name == "run"
        assert (bag / "metadata.yaml").is_file()
        assert (bag / "run.mcap").read_bytes()[1:5] == b"MCAP"


def test_topics_types_and_counts(bag: Path, run: Trajectory) -> None:
    n = len(downsample_indices(run.t, 100.0))
    assert n == 50
    with AnyReader([bag]) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert set(topics) == set(TOPICS)
        for topic, conn in topics.items():
            assert conn.msgtype == TOPICS[topic]
            assert conn.msgcount == (1 if topic in LATCHED_TOPICS else n), topic
            if bag.suffix == ".bag":
                assert conn.ext.latching == (1 if topic in LATCHED_TOPICS else None)  # type: ignore[union-attr]
            elif topic in LATCHED_TOPICS:
                (qos,) = conn.ext.offered_qos_profiles  # type: ignore[union-attr]
                assert qos.durability == QosDurability.TRANSIENT_LOCAL


def test_stamps_are_simulation_time_and_monotonic(bag: Path, run: Trajectory) -> None:
    msgs = read_bag(bag)
    idx = downsample_indices(run.t, 100.0)
    expected = np.round(run.t[idx] * 1e9).astype(np.int64)
    for topic in (TOPIC_JOINT_STATES, TOPIC_JOINT_REFERENCES, TOPIC_COM, *(foot_wrench_topic(s) for s in names.SIDES)):
        bag_ns = np.array([ns for ns, _ in msgs[topic]])
        head_ns = np.array([stamp_ns(m.header) for _, m in msgs[topic]])
        np.testing.assert_array_equal(bag_ns, expected, err_msg=topic)
        np.testing.assert_array_equal(head_ns, expected, err_msg=topic)
        assert np.all(np.diff(bag_ns) > 0)
    tf_ns = [{stamp_ns(t.header) for t in m.transforms} for _, m in msgs[TOPIC_TF]]
    assert [s.pop() for s in tf_ns] == list(expected)


def test_joint_states_and_references_match_run(bag: Path, run: Trajectory) -> None:
    msgs = read_bag(bag)
    idx = downsample_indices(run.t, 100.0)
    for k, (_, js) in enumerate(msgs[TOPIC_JOINT_STATES]):
        assert list(js.name) == list(names.JOINT_NAMES)
        np.testing.assert_array_equal(js.position, run.q[idx[k]])
        np.testing.assert_array_equal(js.velocity, run.qd[idx[k]])
        np.testing.assert_array_equal(js.effort, run.torque[idx[k]])
    for k, (_, ref) in enumerate(msgs[TOPIC_JOINT_REFERENCES]):
        assert list(ref.name) == list(names.JOINT_NAMES)
        np.testing.assert_array_equal(ref.position, run.q_ref[idx[k]])
        np.testing.assert_array_equal(ref.velocity, run.qd_ref[idx[k]])
        assert len(ref.effort) == 0
    # the run really moved: the sway is in the bag, not a constant
    hips = np.array([m.position[0] for _, m in msgs[TOPIC_JOINT_REFERENCES]])
    assert np.ptp(hips) > 0.15
    coms = np.array([[m.point.x, m.point.y, m.point.z] for _, m in msgs[TOPIC_COM]])
    np.testing.assert_array_equal(coms, run.com[idx])
    assert all(m.header.frame_id == WORLD_FRAME for _, m in msgs[TOPIC_COM])
    flags = np.array([list(m.data) for _, m in msgs[TOPIC_FOOT_CONTACTS]])
    np.testing.assert_array_equal(flags, run.contact[idx].astype(np.uint8))
    assert flags.any() and not flags.all()  # the sway rocks the robot from foot to foot


def test_imu_messages_are_the_waist_imu(bag: Path, run: Trajectory) -> None:
    """/imu carries the recorded waist IMU in the waist frame; standing and swaying, the accelerometer reads about
    g upwards (an accelerometer measures the reaction to gravity) and the orientation is the waist's."""
    msgs = read_bag(bag)[TOPIC_IMU]
    idx = downsample_indices(run.t, 100.0)
    assert len(msgs) == len(idx)
    quat = np.array([[m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z] for _, m in msgs])
    gyro = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for _, m in msgs])
    acc = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z] for _, m in msgs])
    np.testing.assert_array_equal(quat, run.imu_quat[idx])
    np.testing.assert_array_equal(gyro, run.imu_gyro[idx])
    np.testing.assert_array_equal(acc, run.imu_accel[idx])
    np.testing.assert_allclose(np.abs(quat), np.abs(run.waist_quat[idx]), atol=1e-9)  # the IMU sits unrotated
    assert 8.0 < float(np.median(acc[:, 2])) < 11.5
    assert all(m.header.frame_id == names.WAIST and m.orientation_covariance[0] == -1.0 for _, m in msgs)


def test_robot_description_is_the_urdf(bag: Path, robot: RobotConfig) -> None:
    ((_, msg),) = read_bag(bag)[TOPIC_ROBOT_DESCRIPTION]
    assert msg.data == to_urdf(robot)


def test_tf_tree_puts_the_soles_where_mujoco_does(bag: Path, run: Trajectory, robot: RobotConfig) -> None:
    """Chaining the bag's /tf and /tf_static reproduces the simulator's sole sites: the frames agree with MuJoCo."""
    msgs = read_bag(bag)
    ((_, static),) = msgs[TOPIC_TF_STATIC]
    statics = tf_list(static)
    assert {t.child for t in statics} == {names.sole_site(s) for s in names.SIDES}
    idx = downsample_indices(run.t, 100.0)
    links = set(names.LINK_NAMES)
    for k, (_, msg) in enumerate(msgs[TOPIC_TF]):
        tree = tf_list(msg) + statics
        assert {t.child for t in tree} == links | {names.sole_site(s) for s in names.SIDES}
        for j, side in enumerate(names.SIDES):
            p = compose(tree, WORLD_FRAME, names.sole_site(side))[:3, 3]
            np.testing.assert_allclose(p, run.sole_pos[idx[k], j], atol=1e-9)
        # the wrench's force, back in the world: its vertical part is the touch sensor's normal force (flat floor)
        for j, side in enumerate(names.SIDES):
            f = msgs[foot_wrench_topic(side)][k][1].wrench.force
            R = compose(tree, WORLD_FRAME, names.sole_site(side))[:3, :3]
            fz = (R @ [f.x, f.y, f.z])[2]
            assert fz == pytest.approx(run.foot_force[idx[k], j], rel=1e-6, abs=1e-9)


def test_link_frames_match_dh_kinematics(robot: RobotConfig) -> None:
    """The URDF-joint transforms and the DH chain put the sole at the same point in the waist frame."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(robot.joint_lower, robot.joint_upper)
        tree = joint_transforms(robot, q) + static_transforms(robot)
        for i, side in enumerate(names.SIDES):
            p = compose(tree, names.WAIST, names.sole_site(side))[:3, 3]
            np.testing.assert_allclose(p, sole_position(robot, side, q[3 * i : 3 * i + 3]), atol=1e-12)


def test_a_run_from_time_zero_is_filed_at_one_nanosecond(run: Trajectory, robot: RobotConfig, tmp_path: Path) -> None:
    """ROS 1's rosbag refuses index time 0: the first messages go in at 1 ns, their stamps stay 0."""
    from_zero = Trajectory(**{**run.__dict__, "t": run.t - run.t[0]})
    for name in ("zero.bag", "zero"):
        msgs = read_bag(write_bag(from_zero, robot, tmp_path / name))
        for topic in (TOPIC_ROBOT_DESCRIPTION, TOPIC_TF_STATIC, TOPIC_JOINT_STATES):
            assert msgs[topic][0][0] == 1, topic
        assert stamp_ns(msgs[TOPIC_JOINT_STATES][0][1].header) == 0
        assert msgs[TOPIC_JOINT_STATES][1][0] == 10_000_000


def test_full_rate_keeps_every_sample(run: Trajectory, robot: RobotConfig, tmp_path: Path) -> None:
    path = write_bag(run.slice(0, 40), robot, tmp_path / "full.bag", rate_hz=None)
    assert len(read_bag(path)[TOPIC_JOINT_STATES]) == 40


def test_failed_write_keeps_the_old_bag(run: Trajectory, robot: RobotConfig, tmp_path: Path) -> None:
    for name in ("old.bag", "old"):
        path = write_bag(run.slice(0, 30), robot, tmp_path / name)
        before = {p: p.read_bytes() for p in ([path] if path.is_file() else sorted(path.iterdir()))}
        bad = Trajectory(**{**run.slice(0, 30).__dict__, "t": run.t[:30][::-1].copy()})
        with pytest.raises(BagError, match="strictly increasing"):
            write_bag(bad, robot, tmp_path / name)
        assert {p: p.read_bytes() for p in before} == before
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left behind
        # a second good write replaces the bag
        write_bag(run.slice(0, 20), robot, tmp_path / name)
        assert len(read_bag(path)[TOPIC_JOINT_STATES]) == len(downsample_indices(run.slice(0, 20).t, 100.0)) < 20


def test_refuses_to_replace_a_directory_that_is_not_a_bag(run: Trajectory, robot: RobotConfig, tmp_path: Path) -> None:
    keep = tmp_path / "results"
    keep.mkdir()
    (keep / "notes.txt").write_text("mine")
    with pytest.raises(BagError, match="not a ROS 2 bag"):
        write_bag(run.slice(0, 10), robot, keep)
    assert (keep / "notes.txt").read_text() == "mine"


@pytest.mark.skipif(importlib.util.find_spec("rospy") is None, reason="Debian ROS 1 not installed")
def test_ros1_definitions_match_the_installed_ros() -> None:
    """The md5 sums the bag carries are those of the installed ROS 1 messages, so `rosbag play` accepts it."""
    ts = typestore_for("ros1")
    for msgtype in set(TOPICS.values()):
        pkg, _, name = msgtype.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        assert ts.generate_msgdef(msgtype)[1] == cls._md5sum, msgtype


@pytest.mark.skipif(importlib.util.find_spec("rosbag") is None, reason="ROS 1 rosbag not installed")
def test_ros1_rosbag_reads_it(run: Trajectory, robot: RobotConfig, tmp_path: Path) -> None:
    rosbag = importlib.import_module("rosbag")
    path = write_bag(run, robot, tmp_path / "run.bag")
    with rosbag.Bag(str(path)) as b:
        info = b.get_type_and_topic_info().topics
        assert {t: v.message_count for t, v in info.items()} == {t: (1 if t in LATCHED_TOPICS else 50) for t in TOPICS}
        (_, js, t), *_ = b.read_messages(topics=[TOPIC_JOINT_STATES])
        assert tuple(js.name) == names.JOINT_NAMES
        assert js.header.stamp.to_nsec() == t.to_nsec() == round(run.t[0] * 1e9)


def test_a_failed_swap_puts_the_old_ros2_bag_back(
    run: Trajectory, robot: RobotConfig, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import biped.ros.bag as bagmod

    path = write_bag(run.slice(0, 30), robot, tmp_path / "keep")
    before = {p.name: p.read_bytes() for p in path.iterdir()}
    real = os.replace

    def flaky(src: Any, dst: Any) -> None:
        if Path(dst) == path and Path(src).name == "keep":  # the new bag (staging/keep) moving into place
            raise OSError("disk full")
        real(src, dst)

    monkeypatch.setattr(bagmod.os, "replace", flaky)
    with pytest.raises(OSError, match="disk full"):
        write_bag(run.slice(0, 20), robot, path)
    assert {p.name: p.read_bytes() for p in path.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.fixture(scope="module")
def standing(robot: RobotConfig) -> tuple[Simulator, Trajectory]:
    """Standing still in the crouch (1.5 s to settle), then 0.1 s recorded, the feet's wrenches with it."""
    sim = Simulator(robot)
    sim.reset(STAND)
    servos = JointServos(sim, load_gains().arrays())
    zero = np.zeros(names.N_JOINTS)
    servos.track(STAND, n=round(1.5 / sim.dt))
    rec = TrajectoryRecorder()
    for _ in range(100):
        servos.track(STAND)
        rec.record(sim, STAND, zero)
    return sim, rec.finish()


def _floor_cop(wrench: NDArray[np.float64], about: NDArray[np.float64]) -> NDArray[np.float64]:
    """Where on the floor (z = 0) a world-frame wrench taken about ``about`` is a pure force: its centre of pressure."""
    f, tau = wrench[:3], wrench[3:]
    dz = 0.0 - about[2]
    return np.array([about[0] + (dz * f[0] - tau[1]) / f[2], about[1] + (dz * f[1] + tau[0]) / f[2]])


def test_standing_foot_wrenches_carry_the_weight_about_the_contacts(
    standing: tuple[Simulator, Trajectory], robot: RobotConfig
) -> None:
    """Standing still: the feet's vertical forces sum to the weight, each foot's torque is r x f of its contacts
    (its centre of pressure is the force-weighted mean contact point), and together they hold the CoM up: the
    centre of pressure of both feet lies under the CoM. (Averaged over the 0.1 s: the contact forces may chatter
    from one physics step to the next.)"""
    sim, traj = standing
    wrenches = traj.foot_wrench
    assert wrenches.shape == (len(traj), 2, 6)
    weight = robot.total_mass * 9.81
    assert wrenches[:, :, 2].sum(axis=1).mean() == pytest.approx(weight, rel=0.02)
    # the contact points and normal forces themselves, at the last recorded state, forwarded in place
    mujoco.mj_forward(sim.model, sim.data)
    w = sim.foot_wrenches()
    np.testing.assert_allclose(w, wrenches[-1], atol=1e-6 * weight)  # the scratch copy saw the run's own state
    f6 = np.zeros(6)
    for k, geom in enumerate(sim.foot_geom_ids):
        points, normal = [], []
        for i in range(sim.data.ncon):
            c = sim.data.contact[i]
            if {c.geom1, c.geom2} == {sim.floor_id, geom}:
                mujoco.mj_contactForce(sim.model, sim.data, i, f6)
                points.append(c.pos[:2].copy())
                normal.append(f6[0])
        assert len(points) >= 3  # a flat foot: the plate's corners
        assert w[k, 2] == pytest.approx(sum(normal))  # the floor pushes the foot up (sign of geom1/geom2)
        mean_point = np.average(points, axis=0, weights=normal)
        sole = sim.data.site_xpos[sim.sole_site_ids[k]]
        np.testing.assert_allclose(_floor_cop(w[k], sole), mean_point, atol=1e-3)
    # static balance: both feet's centre of pressure under the CoM, which is not above the sole points
    pairs = zip(wrenches, traj.sole_pos, strict=True)
    cops = np.array([[_floor_cop(wr[k], sp[k])[0] for k in range(2)] for wr, sp in pairs])
    both = np.average(cops, weights=wrenches[:, :, 2])
    assert both == pytest.approx(traj.com[:, 0].mean(), abs=2e-3)
    assert abs(traj.com[-1, 0] - traj.sole_pos[-1, 0, 0]) > 0.01  # so the torque about the sole is not ~0


def test_foot_wrenches_leave_the_run_untouched(robot: RobotConfig) -> None:
    """Reading the wrenches after a step (contacts rebuilt, their forces stale) changes nothing the run uses next:
    two runs, one of which reads them every step, stay bit-identical."""
    sims = [Simulator(robot) for _ in range(2)]
    for sim in sims:
        sim.reset(STAND)
    servos = [JointServos(sim, load_gains().arrays()) for sim in sims]
    for _ in range(200):
        for servo in servos:
            servo.track(STAND)
        sims[1].foot_wrenches()
    a, b = (sim.data for sim in sims)
    for name in ("qpos", "qvel", "qacc", "qacc_warmstart", "sensordata", "efc_force", "qfrc_actuator"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_bag_publishes_the_net_foot_wrench_in_the_sole_frame(
    standing: tuple[Simulator, Trajectory], robot: RobotConfig, tmp_path: Path
) -> None:
    _, traj = standing
    wrenches = traj.foot_wrench
    for name in ("stand.bag", "stand"):
        msgs = read_bag(write_bag(traj, robot, tmp_path / name, rate_hz=None))
        statics = tf_list(msgs[TOPIC_TF_STATIC][0][1])
        for k, (_, msg) in enumerate(msgs[TOPIC_TF]):
            tree = tf_list(msg) + statics
            for j, side in enumerate(names.SIDES):
                wm = msgs[foot_wrench_topic(side)][k][1]
                assert wm.header.frame_id == names.sole_site(side)
                f, t = wm.wrench.force, wm.wrench.torque
                got = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
                R = compose(tree, WORLD_FRAME, names.sole_site(side))[:3, :3]
                np.testing.assert_allclose(R @ got[:3], wrenches[k, j, :3], atol=1e-9)
                np.testing.assert_allclose(R @ got[3:], wrenches[k, j, 3:], atol=1e-9)
                assert abs(got[4]) > 0.01 * got[2]  # a real pitch torque (CoP > 1 cm off the sole point), not 0
    bad = Trajectory(**{**traj.__dict__, "foot_wrench": wrenches[:, :1]})
    with pytest.raises(BagError, match=r"foot_wrench must have shape"):
        write_bag(bad, robot, tmp_path / "bad.bag")
    nan = wrenches.copy()
    nan[3, 1, 4] = np.nan
    with pytest.raises(BagError, match=r"foot_wrench must be finite"):
        write_bag(Trajectory(**{**traj.__dict__, "foot_wrench": nan}), robot, tmp_path / "nan.bag")


def test_a_trajectory_saved_before_wrenches_loads_with_the_normal_force(
    standing: tuple[Simulator, Trajectory], tmp_path: Path
) -> None:
    """An ``.npz`` without ``foot_wrench`` (written before it was recorded) loads with the normal force along world
    z and zero torque; a current one round-trips its wrenches exactly, slices included."""
    _, traj = standing
    old = {k: v for k, v in traj.__dict__.items() if k != "foot_wrench"}
    np.savez_compressed(tmp_path / "old.npz", **old)
    loaded = Trajectory.load(tmp_path / "old.npz")
    expected = np.zeros((len(traj), 2, 6))
    expected[:, :, 2] = traj.foot_force
    np.testing.assert_array_equal(loaded.foot_wrench, expected)
    np.testing.assert_array_equal(loaded.foot_force, traj.foot_force)
    again = Trajectory.load(traj.save(tmp_path / "new.npz"))
    np.testing.assert_array_equal(again.foot_wrench, traj.foot_wrench)
    assert np.abs(again.foot_wrench[:, :, 3:]).max() > 0.01  # the real wrench, not the fallback
    np.testing.assert_array_equal(again.slice(10, 20).foot_wrench, traj.foot_wrench[10:20])


def test_walk_bag_publishes_sole_torques(robot: RobotConfig, tmp_path: Path) -> None:
    """``biped walk --bag`` publishes the recorded wrench, torque included (not the normal force alone)."""
    from biped.cli.main import main

    bag = tmp_path / "walk.bag"
    with pytest.raises(SystemExit) as done:  # the shortest walk the gait allows
        main(["walk", "--duration", "4", "--no-video", "--out", str(tmp_path / "walk"), "--bag", str(bag)])
    assert done.value.code == 0
    msgs = read_bag(bag)
    for side in names.SIDES:
        torques = np.array(
            [[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for _, m in msgs[foot_wrench_topic(side)]]
        )
        forces = np.array([m.wrench.force.z for _, m in msgs[foot_wrench_topic(side)]])
        assert forces.max() > 1.0, side  # the foot stood on the floor at some point
        assert np.abs(torques).max() > 0.01, side  # and the floor held it with a torque about the sole
