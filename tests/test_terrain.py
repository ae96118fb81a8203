"""Terrains: each is where its parameters say (probed with MuJoCo rays), flat is today's model, bad input is one line;
the gait planned for slopes and stairs climbs where the flat gait falls, and an unwalkable step fails up front."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from biped.control.pid import load_gains
from biped.envs.biped_walk import BipedWalkEnv
from biped.envs.perturbations import MassScaler, Perturbation, Perturbed
from biped.errors import ConfigError, GaitError
from biped.eval.walk import run_walk
from biped.gait.params import load_gait
from biped.gait.terrain import terrain_gait
from biped.robot import names
from biped.robot.config import RobotConfig
from biped.robot.mjcf import to_mjcf
from biped.sim.simulator import Simulator
from biped.terrain import FLAT, Patches, Rough, Slope, Stairs, parse_terrain
from biped.terrain.spec import LENGTH, START
from test_cli_rl import assert_one_line_error, run_cli


def ray_height(sim: Simulator, x: float, y: float = 0.0) -> float:
    """Height of the first ground surface straight below (x, y, 5 m): a MuJoCo ray cast (the robot moved aside)."""
    sim.data.qpos[0] = -20.0  # root x on both mounts
    mujoco.mj_forward(sim.model, sim.data)
    geom = np.array([-1], dtype=np.int32)
    dist = mujoco.mj_ray(sim.model, sim.data, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
    assert dist >= 0 and sim.model.geom(int(geom[0])).name.startswith(names.FLOOR)
    return 5.0 - dist


def test_flat_is_todays_model(robot: RobotConfig) -> None:
    assert to_mjcf(robot, terrain=FLAT) == to_mjcf(robot)
    assert parse_terrain(None) is FLAT and parse_terrain("flat") == FLAT


@pytest.mark.parametrize("mount", ["planar", "free"])
def test_slope_and_stairs_are_where_their_parameters_say(robot: RobotConfig, mount: str) -> None:
    up = Simulator(robot, mount, terrain=parse_terrain("slope:5"))  # type: ignore[arg-type]
    for x in (0.0, 0.4, 1.5, 3.0):
        assert ray_height(up, x) == pytest.approx(math.tan(math.radians(5)) * max(0.0, x - START), abs=1e-6)
    down = Simulator(robot, mount, terrain=parse_terrain("slope:-8"))  # type: ignore[arg-type]
    assert ray_height(down, 2.5) == pytest.approx(-math.tan(math.radians(8)) * 2.0, abs=1e-6)
    stairs = Simulator(robot, mount, terrain=parse_terrain("stairs:0.03:0.25"))  # type: ignore[arg-type]
    # mid-tread probes: before the first edge, on tread 1, on tread 4
    for x, k in ((0.3, 0), (0.6, 1), (1.4, 4)):
        assert ray_height(stairs, x) == pytest.approx(0.03 * k, abs=1e-6)
    descent = Simulator(robot, mount, terrain=parse_terrain("stairs:-0.02:0.4"))  # type: ignore[arg-type]
    assert ray_height(descent, START + 2.5 * 0.4) == pytest.approx(-0.06, abs=1e-6)
    assert ray_height(stairs, START + LENGTH + 3.0) == pytest.approx(0.03 * Stairs(0.03, 0.25).n_steps, abs=1e-6)


def test_rough_floor_and_patches(robot: RobotConfig) -> None:
    rough = Rough(0.02, 0.2, seed=3)
    sim = Simulator(robot, "free", terrain=rough)
    rng = np.random.default_rng(0)
    xs, ys = rng.uniform(START + 0.3, START + 5.0, 20), rng.uniform(-0.3, 0.3, 20)
    measured = np.array([ray_height(sim, x, y) for x, y in zip(xs, ys, strict=True)])
    np.testing.assert_allclose(measured, rough.height(xs, ys), atol=1.5e-3)  # MuJoCo triangulates the grid
    assert rough.grid.z.min() >= 0.0 and rough.grid.z.max() == pytest.approx(0.02, rel=0.05)
    assert rough.height(START - 0.1) == 0.0 and measured.std() > 2e-3  # flat approach, bumps after it
    assert not np.array_equal(Rough(0.02, 0.2, seed=4).grid.z, rough.grid.z)  # the seed picks the bumps
    patches = Simulator(robot, terrain=Patches(0.3, 0.5))
    patches.set_friction(0.9)  # an episode's draw leaves the patches alone
    mu = {patches.model.geom(i).name: patches.model.geom_friction[i, 0] for i in patches.ground_ids}
    assert mu[names.FLOOR] == 0.9 and sorted({round(v, 6) for v in mu.values()}) == [0.3, 0.9]
    assert np.isnan(Patches(0.3, 0.5).friction_at(START + 0.7)) and Patches(0.3, 0.5).friction_at(START + 0.2) == 0.3


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("stairs:0.03:-0.25", "step_depth must be a number in [0.1, 1] m"),
        ("slope:60", "angle must be a number in [-20, 20] deg"),
        ("ice:1", "unknown terrain 'ice'"),
        ("rough:nan:0.2", "amplitude must be a number in [0, 0.05] m"),
        ("stairs:0.03", "stairs takes stairs:STEP_HEIGHT:STEP_DEPTH"),
    ],
)
def test_bad_terrain_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, field: str
) -> None:
    code, _, err = run_cli(["walk", "--terrain", text, "--no-video", "--out", str(tmp_path / "w")], capsys)
    assert_one_line_error(code, err, field)
    assert not (tmp_path / "w").exists()
    with pytest.raises(ConfigError, match="--terrain"):
        parse_terrain(text)


def test_terrain_kinds_are_listed(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["walk", "--terrain"], capsys)
    assert code == 0 and all(k in out for k in ("slope:ANGLE", "stairs:STEP_HEIGHT:STEP_DEPTH", "rough:", "patches:"))


def test_planned_gait_climbs_stairs_the_flat_gait_falls_on(robot: RobotConfig) -> None:
    gait, gains = load_gait(), load_gains()
    stairs = parse_terrain("stairs:0.03:0.25")
    planned = run_walk(robot, gait, gains, duration=8.0, terrain=stairs, record_video=False)
    assert not planned.metrics["fell"]
    # the feet end on a tread at least two steps up, and every planned foothold keeps clear of the edges
    assert planned.trajectory.sole_pos[-1, :, 2].min() > 0.06 - 0.005
    assert planned.gait.edge_margin >= 0.01  # type: ignore[union-attr]
    blind = run_walk(robot, gait, gains, duration=8.0, terrain=stairs, blind=True, record_video=False)
    assert blind.metrics["fell"]


def test_slope_gait_lays_the_soles_on_the_incline(robot: RobotConfig) -> None:
    g = terrain_gait(robot, load_gait(), 6.0, Slope(5.0))
    st = g.plan.world_state(np.array([5.5]))  # both feet on the incline, mid-walk
    assert st.foot_pitch is not None
    on_ground = st.foot_z[0] - g.plan.ground(st.foot_x[0])
    standing = np.abs(on_ground) < 1e-9
    assert standing.any()
    np.testing.assert_allclose(st.foot_pitch[0][standing], -math.radians(5.0))  # toes up, with the slope
    assert st.pitch[0] == load_gait().waist_pitch  # the waist stays level


def test_an_unwalkable_step_fails_before_simulating_and_names_the_limit(robot: RobotConfig) -> None:
    with pytest.raises(GaitError, match=r"stairs step_height reaches up to 0\.0\d+ m"):
        terrain_gait(robot, load_gait(), 6.0, Stairs(0.1, 0.25))


def test_a_push_changes_the_momentum_by_its_impulse() -> None:
    env = Perturbed(BipedWalkEnv(reset_noise_scale=0.0), Perturbation(push_impulse=2.0, push_window=(0.02, 0.04)))
    env.reset(seed=0)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    sim.data.qpos[1] += 0.5  # in the air: no contact force, so the push is the only horizontal force
    sim.forward()
    p0 = sim.total_mass * sim.com_vel()[0]
    for _ in range(8):  # 0.16 s (a fall of 0.13 m): the whole 0.1-s push from t = 0.02 s
        env.step(np.zeros(6, np.float32))
    assert sim.total_mass * sim.com_vel()[0] - p0 == pytest.approx(2.0, rel=1e-3)


def test_a_payload_adds_its_mass_and_moves_the_com_sensor(robot: RobotConfig) -> None:
    sim = Simulator(robot)
    MassScaler(sim.model, sim.data).apply(np.ones(len(names.LINK_NAMES)), payload_kg=1.5)
    sim.reset(np.zeros(6))
    assert sim.total_mass == pytest.approx(robot.total_mass + 1.5)
    m, x = sim.model.body_mass, sim.data.xipos
    np.testing.assert_allclose(sim.com_pos(), (m[:, None] * x).sum(0) / m.sum(), atol=1e-12)


def test_biped_eval_runs_a_policy_on_a_terrain(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from biped.paths import MODELS_DIR

    argv = ["eval", str(MODELS_DIR / "walk.zip"), "--terrain", "slope:3", "--speed", "0.23", "--episodes", "1"]
    code, _, err = run_cli([*argv, "--no-video", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["env"]["terrain"] == "slope:3"
    heights = np.load(tmp_path / "episode_0.npz")["sole_pos"][:, :, 2]
    assert heights.max() > 0.05  # it walked up the incline, about a metre of it (0.052 m per metre from x = 0.5 m)
