"""URDF and MuJoCo models built from the one description, and config validation."""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from biped.errors import ConfigError
from biped.robot import names
from biped.robot.config import DEFAULT_ROBOT_FILE, RobotConfig, load_robot
from biped.robot.mjcf import build_model, to_mjcf
from biped.robot.urdf import to_urdf


def test_default_robot_matches_paper(robot: RobotConfig) -> None:
    d = robot.dimensions
    assert (d.waist_width, d.thigh_length, d.shank_length, d.foot_length, d.foot_width) == (
        0.1,
        0.3,
        0.3,
        0.15,
        0.08,
    )
    assert robot.total_mass == pytest.approx(3.9)


@pytest.mark.skipif(shutil.which("check_urdf") is None, reason="liburdfdom-tools not installed")
def test_urdf_passes_check_urdf(robot: RobotConfig, tmp_path: Path) -> None:
    path = tmp_path / "biped.urdf"
    path.write_text(to_urdf(robot))
    out = subprocess.run(["check_urdf", str(path)], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert "Successfully Parsed XML" in out.stdout
    assert "root Link: waist has 2 child(ren)" in out.stdout


def test_urdf_and_mujoco_agree(robot: RobotConfig, tmp_path: Path) -> None:
    urdf = to_urdf(robot)
    model = build_model(robot)
    root = ET.fromstring(urdf)
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))  # type: ignore[union-attr,arg-type]
        for link in root.findall("link")
        if link.find("inertial") is not None
    }
    for body, mass in masses.items():
        assert model.body(body).mass[0] == pytest.approx(mass)
    assert sum(masses.values()) == pytest.approx(model.body_subtreemass[model.body(names.WAIST).id])
    for joint in root.findall("joint[@type='revolute']"):
        name = joint.get("name")
        j = model.joint(name)
        axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])  # type: ignore[union-attr]
        np.testing.assert_allclose(j.axis, axis)
        lim = joint.find("limit")
        assert lim is not None
        np.testing.assert_allclose(j.range, [float(lim.get("lower")), float(lim.get("upper"))])  # type: ignore[arg-type]
        # URDF effort = the stall torque (the dcmotor's current limit), velocity = its no-load speed: the motor
        # constant K = V/no_load_speed and resistance R = K·V/stall put the voltage line's zero-speed torque
        # (K/R)·V at the stall torque and its zero-torque speed V/K at the no-load speed
        servo = model.actuator(name)
        effort, velocity = float(lim.get("effort")), float(lim.get("velocity"))  # type: ignore[arg-type]
        assert servo.forcerange[1] == pytest.approx(effort)
        resistance, k, vmax = servo.gainprm[0], servo.gainprm[1], servo.gainprm[7]
        assert k / resistance * vmax == pytest.approx(effort)
        assert vmax / k == pytest.approx(velocity)
    # MuJoCo's own URDF importer reads our file to the same leg inertias
    path = tmp_path / "biped.urdf"
    path.write_text(urdf)
    from_urdf = mujoco.MjModel.from_xml_path(str(path))
    for body in ("left_thigh", "right_foot"):
        # (the importer may reorder the principal axes; the principal moments and mass must agree)
        np.testing.assert_allclose(np.sort(from_urdf.body(body).inertia), np.sort(model.body(body).inertia), rtol=1e-6)
        assert from_urdf.body(body).mass[0] == pytest.approx(model.body(body).mass[0])


@pytest.mark.parametrize("mount", ["planar", "free"])
def test_mujoco_model_has_sensors_and_actuators(robot: RobotConfig, mount: str) -> None:
    model = build_model(robot, mount)  # type: ignore[arg-type]
    assert [model.actuator(i).name for i in range(model.nactuator)] == list(names.ACTUATOR_NAMES)  # one dcmotor each
    assert model.nu == 3 * names.N_JOINTS and model.na == names.N_JOINTS  # its integral state
    assert list(model.actuator_ctrlnum) == [3] * names.N_JOINTS  # q_ref, qd_ref, tau_ff
    assert model.nq == (9 if mount == "planar" else 13)
    for s in (
        names.IMU_QUAT,
        names.IMU_GYRO,
        names.IMU_ACCEL,
        names.COM_POS,
        *map(names.touch_sensor, names.SIDES),
    ):
        assert model.sensor(s).id >= 0
    # the MJCF round-trips through MuJoCo's XML parser
    again = mujoco.MjModel.from_xml_string(to_mjcf(robot, mount))  # type: ignore[arg-type]
    assert again.nbody == model.nbody and again.nsensor == model.nsensor and again.nu == model.nu
    np.testing.assert_allclose(again.actuator_gainprm, model.actuator_gainprm, rtol=1e-5)  # XML: 6 digits


def test_standing_robot_rests_on_its_feet(robot: RobotConfig) -> None:
    model = build_model(robot)
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    touch = [data.sensor(names.touch_sensor(s)).data[0] for s in names.SIDES]
    assert sum(touch) == pytest.approx(robot.total_mass * 9.81, rel=0.05)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "robot.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("thigh_length: 0.30", "thigh_length: -0.3"),
            r"dimensions\.thigh_length = -0\.3: Input should be greater than 0",
        ),
        (("  foot_width: 0.08      # paper\n", ""), r"dimensions\.foot_width: required field is missing"),
        (("name: biped6", "name: biped6\ncolour: red"), r"colour: unknown field"),
        (
            ("lower: 0.0,  upper: 2.3", "lower: 2.5,  upper: 2.3"),
            r"joints\.knee.*lower \(2\.5\) must be < upper",
        ),
        (("thigh_length: 0.30", "thigh_length: .nan"), r"thigh_length.*finite"),
        (
            (
                "knee:  {lower: 0.0,  upper: 2.3, actuator: xm540_w150",
                "knee:  {lower: 0.0,  upper: 2.3, actuator: xm430",
            ),
            r"joints\.knee\.actuator 'xm430' is not in actuators \(defined: xm540_w150\)",
        ),
        (("stall_torque: 8.9", "stall_torque: -8.9"), r"actuators\.xm540_w150\.stall_torque = -8\.9: .*greater than 0"),
        (("timestep: 0.002", "timestep: 0.05"), r"simulation\.timestep = 0\.05: .*less than or equal to 0\.01"),
    ],
)
def test_malformed_robot_yaml(tmp_path: Path, edit: tuple[str, str], message: str) -> None:
    text = DEFAULT_ROBOT_FILE.read_text()
    assert edit[0] in text
    path = _write(tmp_path, text.replace(*edit))
    with pytest.raises(ConfigError, match=message):
        load_robot(path)


def test_cli_bad_robot_is_one_line_exit_2(tmp_path: Path) -> None:
    path = _write(tmp_path, DEFAULT_ROBOT_FILE.read_text().replace("thigh_length: 0.30", "thigh_length: -1"))
    out_file = tmp_path / "keep.urdf"
    out_file.write_text("precious")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "biped.cli.main",
            "model",
            "export",
            "--robot",
            str(path),
            "--urdf",
            str(out_file),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "dimensions.thigh_length" in proc.stderr
    assert out_file.read_text() == "precious"


def test_cli_model_commands(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "biped.cli.main", "model"]
    info = subprocess.run([*run, "info"], capture_output=True, text=True, check=True)
    assert "total mass 3.900 kg" in info.stdout and "left_knee" in info.stdout
    subprocess.run(
        [
            *run,
            "export",
            "--urdf",
            str(tmp_path / "a.urdf"),
            "--mjcf",
            str(tmp_path / "a.xml"),
            "--mount",
            "free",
        ],
        check=True,
        capture_output=True,
    )
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "a.xml")).nq == 13
    check = subprocess.run([*run, "check", "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    assert "symmetric sweep under the hip 0.370 m" in check.stdout
    assert (tmp_path / "workspace.png").stat().st_size > 10_000


@pytest.mark.parametrize("field", ["voltage", "stall_torque", "no_load_speed"])
def test_a_servo_that_gives_no_motion_is_one_line(
    tmp_path: Path, field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Zero volts, zero torque or zero speed: no motor constant or resistance to build the dcmotor from."""
    from biped.cli.main import main

    text = DEFAULT_ROBOT_FILE.read_text()
    line = next(x for x in text.splitlines() if x.strip().startswith(f"{field}:"))
    bad = tmp_path / "robot.yaml"
    bad.write_text(text.replace(line, line.split(":")[0] + ": 0.0"))
    with pytest.raises(ConfigError, match=rf"actuators\.xm540_w150\.{field}"):
        load_robot(bad)
    out = tmp_path / "export"
    with pytest.raises(SystemExit) as exit_:
        main(["model", "export", "--robot", str(bad), "--mjcf", str(out / "biped.xml")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"xm540_w150.{field}" in err and "greater than 0" in err
    assert not out.exists()  # nothing written
