"""The walking task (``biped/BipedCommandWalk-v0``): the hybrid controller's zero residual is the spline walk, the
actor sees only sensors, every randomization stays in range and is reported, and its config errors are one line."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
import yaml

from biped.control.hybrid import OBS_SCALE
from biped.control.pid import load_gains
from biped.envs import WALK_ENV_ID, env_id_for
from biped.envs.command_walk import BipedCommandWalkEnv, command_levels, reference_gait
from biped.envs.perturbations import MassScaler, MotorStrength, Push, PushApplier, draw_pushes
from biped.envs.walk_config import (
    ACTOR_OBSERVATIONS,
    NO_RANDOMIZATION,
    WalkTaskConfig,
    evaluation_task,
)
from biped.envs.walk_rewards import WALK_TERM_KEYS, walk_total
from biped.errors import ConfigError
from biped.eval.walk import run_walk
from biped.gait.params import load_gait
from biped.paths import MODELS_DIR
from biped.rl.compare import env_kwargs_task
from biped.robot.config import RobotConfig, load_robot
from biped.sim.engines import Physics
from biped.sim.simulator import Simulator
from conftest import mj
from test_cli_rl import assert_one_line_error, run_cli

#: The spline walk's own speed (configs/gait.yaml: 0.3 m per 1.3 s).
V0 = load_gait().speed
#: Shortest episode that holds a planned walk (start, one cycle, stop), s.
SHORT = 4.5
#: Two command levels (a walk in place and the spline walk): each level is a gait planned at construction.
FEW_LEVELS = {"low": 0.0, "high": V0, "levels": 2}
ZERO = np.zeros(6, np.float32)


def nominal_task(**update: Any) -> WalkTaskConfig:
    """The default task with randomization and reset noise off (``update``: more fields)."""
    return WalkTaskConfig.model_validate(
        {
            **WalkTaskConfig().model_dump(),
            "command": FEW_LEVELS,
            "randomization": NO_RANDOMIZATION.model_dump(),
            "reset_noise": 0.0,
            **update,
        }
    )


def make(task: WalkTaskConfig | None = None, **kw: Any) -> BipedCommandWalkEnv:
    return BipedCommandWalkEnv(task=nominal_task() if task is None else task, episode_duration=SHORT, **kw)


@pytest.mark.parametrize("scale", [0.85, 1.0, 1.15])
def test_the_fast_gait_follows_legs_of_another_length(robot: RobotConfig, scale: float) -> None:
    """The top speed's stride is a share of the legs and its period the time that stride takes: 0.6 m in 1.2 s on
    the paper's legs; on legs 15 % shorter a fixed 0.6-m stride is out of reach, the relative one plans."""
    other = robot.with_legs_scaled(scale)
    task = WalkTaskConfig()
    gait = reference_gait(other, task, task.fast_gait.speed, SHORT)
    stride = task.fast_gait.stride_ratio * other.leg_length
    assert gait.params.stride_length == pytest.approx(stride)
    assert gait.period == pytest.approx(stride / 0.5)
    assert gait.params.hip_height(other) == pytest.approx(0.875 * other.leg_length)
    if scale == 1.0:
        assert (gait.params.stride_length, gait.period) == pytest.approx((0.6, 1.2))


def test_a_stored_fast_gait_period_reads_as_the_same_gait(robot: RobotConfig) -> None:
    """Models saved with the fast gait's period and hip height in absolute units (models/walk.zip) read as the
    shares of their robot's legs that give the same gait."""
    stored = env_kwargs_task(MODELS_DIR / "walk.zip").fast_gait
    assert stored.period_on(robot.leg_length) == pytest.approx(1.2)
    assert stored.hip_height_ratio * robot.leg_length == pytest.approx(0.56)


@pytest.mark.parametrize(("timing", "engine"), [(0.0, "mujoco"), (0.5, "mujoco"), (0.0, "pybullet")])
def test_zero_residual_walks_exactly_like_biped_walk(robot: RobotConfig, timing: float, engine: str) -> None:
    """With or without the clock-rate action, an all-zero action is the spline walk, bit for bit, on either engine
    (on PyBullet's 1-kHz step too: the reference is sampled at the engine's rate)."""
    env = make(
        nominal_task(action={"mode": "residual", "bound": [0.3, 0.3, 0.3], "timing": timing}),
        friction_range=(0.8, 0.8),
        engine=engine,
    )
    q: list[np.ndarray] = []
    waist: list[np.ndarray] = []

    def hook(sim: Physics, q_ref: np.ndarray) -> None:
        q.append(sim.joint_pos())
        waist.append(sim.waist_pos())

    env.substep_hook = hook
    env.reset(seed=3, options={"speed": V0})
    done, n = False, 0
    zero = np.zeros(env.n_actions, np.float32)
    while not done:
        _, _, term, trunc, info = env.step(zero)
        done, n = term or trunc, n + 1
    walk = run_walk(robot, load_gait(), load_gains(), duration=SHORT, friction=0.8, record_video=False, engine=engine)
    assert walk.fall_time is None and not info["fell"] and n == env.max_steps
    # bit for bit, every physics step: the joints and the waist's path through the world
    np.testing.assert_array_equal(np.array(q), walk.trajectory.q[1:])
    np.testing.assert_array_equal(np.array(waist), walk.trajectory.waist_pos[1:])


def _block(env: BipedCommandWalkEnv, obs: np.ndarray, name: str) -> np.ndarray:
    i = 0
    for n in env.obs_names:
        if n == name:
            return obs[i : i + ACTOR_OBSERVATIONS[n]]
        i += ACTOR_OBSERVATIONS[n]
    raise KeyError(name)


def test_command_and_clock_are_in_the_observation_where_documented() -> None:
    env = make()
    obs, info = env.reset(seed=0, options={"speed": V0})
    assert env.observation_space.shape == (sum(ACTOR_OBSERVATIONS.values()),)
    assert _block(env, obs, "command")[0] == pytest.approx(V0 * OBS_SCALE["command"])
    phases = []
    for _ in range(40):
        obs, _, _, _, info = env.step(ZERO)
        s, c = _block(env, obs, "clock")
        assert s**2 + c**2 == pytest.approx(1.0, abs=1e-6)
        phi = 2 * math.pi * env.gait.phase(env.sim.time)
        assert (s, c) == pytest.approx((math.sin(phi), math.cos(phi)), abs=1e-6)
        phases.append(info["phase"])
    # the phase advances by one control step of the 1.3 s cycle per step
    steps = np.diff(phases) % 1.0
    np.testing.assert_allclose(steps, env.control_dt / load_gait().period, atol=1e-9)
    # another command is another observation
    obs2, _ = env.reset(seed=0, options={"speed": 0.0})
    assert _block(env, obs2, "command")[0] == 0.0


def test_the_actor_sees_no_world_frame_quantity() -> None:
    """The same robot state 1 m further along the floor gives the same observation: nothing in it is world x."""
    env = make()
    env.reset(seed=0, options={"speed": V0})
    for _ in range(60):
        env.step(ZERO)
    mj(env).forward()  # the accelerometer of this very state (after a step it describes the step taken)
    obs = env._observation()
    mj(env).data.qpos[0] += 1.0  # planar mount: qpos[0] is the waist's world x
    mj(env).forward()
    np.testing.assert_array_equal(env._observation(), obs)
    assert not set(env.obs_names) & {"com_pos", "com_vel"}
    for world in ("com_vel", "com_pos", "friction"):
        with pytest.raises(ValueError, match="world-frame quantity"):
            WalkTaskConfig(observation=("joint_pos", world))


def test_randomization_stays_in_range_is_applied_and_reported() -> None:
    extra = {"payload": {"low": 0.5, "high": 1.0}, "incline": {"low": -6.0, "high": 6.0}}
    task = WalkTaskConfig.model_validate(
        {
            "command": FEW_LEVELS,
            "reset_noise": 0.0,
            "randomization": {**WalkTaskConfig().randomization.model_dump(), **extra},
        }
    )
    r = task.randomization
    env = BipedCommandWalkEnv(task=task, episode_duration=SHORT, friction_range=(0.5, 1.0))
    assert isinstance(env.masses, MassScaler) and isinstance(env.motors, MotorStrength)
    mass0 = env.masses.mass0.copy()
    waist = list(env.masses.ids).index(env.masses.waist)
    stall = env.robot.effort_limit
    seen_latency, pushes, inclines = set(), 0, []
    for seed in range(12):
        _, info = env.reset(seed=seed, options={"speed": V0})
        d = info["randomization"]
        assert 0.5 <= d["friction"] <= 1.0 and env.sim.friction == d["friction"]
        m = np.array(d["mass_scale"])
        assert np.all((r.mass_scale.low <= m) & (m <= r.mass_scale.high))
        assert 0.5 <= d["payload_kg"] <= 1.0
        added = np.zeros(len(m))
        added[waist] = d["payload_kg"]
        np.testing.assert_allclose(mj(env).model.body_mass[env.masses.ids], mass0 * m + added)
        assert -6.0 <= d["incline_deg"] <= 6.0
        inclines.append(d["incline_deg"])
        a = math.radians(d["incline_deg"])  # uphill: gravity pulls back along the floor
        np.testing.assert_allclose(mj(env).model.opt.gravity, [-9.81 * math.sin(a), 0.0, -9.81 * math.cos(a)])
        s = np.array(d["motor_strength"])
        assert np.all((r.motor_strength.low <= s) & (s <= r.motor_strength.high))
        np.testing.assert_allclose(mj(env).model.actuator_forcerange[env.motors.drive, 1], stall * s)
        assert r.latency.low <= d["latency_s"] <= r.latency.high + 1e-12
        seen_latency.add(d["latency_s"])
        assert len(d["pushes"]) == r.push.per_episode
        for t0, impulse in d["pushes"]:
            assert env.gait.t_start <= t0 <= env.gait.t_stop
            assert r.push.impulse.low <= abs(impulse) <= r.push.impulse.high
            pushes += 1
        assert d["command_mps"] == V0
    assert len(seen_latency) > 1 and pushes == 12 * r.push.per_episode
    assert min(inclines) < 0 < max(inclines)
    # training draws the command from the levels
    commands = {env.reset(seed=s)[1]["command_mps"] for s in range(30)}
    assert commands == {0.0, V0} == set(env.speeds)


def test_the_timing_action_paces_the_reference_clock() -> None:
    env = make(nominal_task(action={"mode": "residual", "bound": [0.3, 0.3, 0.3], "timing": 0.5}))
    assert env.action_space.shape == (7,)
    env.reset(seed=0, options={"speed": V0})
    for _ in range(30):  # into the periodic walk
        env.step(np.zeros(7, np.float32))
    phases = []
    for rate_action in (1.0, 1.0, -1.0, -1.0):
        _, _, _, _, info = env.step(np.array([0, 0, 0, 0, 0, 0, rate_action], np.float32))
        phases.append(info["phase"])
    per_step = env.control_dt / load_gait().period
    assert (phases[1] - phases[0]) % 1.0 == pytest.approx(1.5 * per_step)  # 1.5 times the pace
    assert (phases[3] - phases[2]) % 1.0 == pytest.approx(0.5 * per_step)  # half the pace
    assert env.reference_time < env.sim.time + 1e-9
    with pytest.raises(ValueError, match="timing needs"):
        WalkTaskConfig.model_validate({"action": {"mode": "pure", "timing": 0.3}})


def test_the_pace_penalty_prices_the_clock_pace_away_from_one() -> None:
    w = 4.0
    env = make(
        nominal_task(
            action={"mode": "residual", "bound": [0.3, 0.3, 0.3], "timing": 0.5},
            reward={"pace": w},
        )
    )
    env.reset(seed=0, options={"speed": V0})
    for rate_action, rate in ((0.0, 1.0), (1.0, 1.5), (-0.4, 0.8)):
        _, _, _, _, info = env.step(np.array([0, 0, 0, 0, 0, 0, rate_action], np.float32))
        assert info["clock_rate"] == pytest.approx(rate)
        assert info["reward_pace"] == pytest.approx(-w * (rate - 1.0) ** 2 * env.control_dt)


def test_the_power_penalty_prices_the_servos_mechanical_power() -> None:
    w = 0.5
    env, off = make(nominal_task(reward={"power": w})), make()
    env.reset(seed=0, options={"speed": V0})
    off.reset(seed=0, options={"speed": V0})
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-0.5, 0.5, 6).astype(np.float32)
        _, reward, _, _, info = env.step(a)
        _, reward_off, _, _, info_off = off.step(a)
        sim = mj(env)
        power = float(np.abs(sim.joint_torque() * sim.joint_vel()).sum())
        assert power > 0 and info["reward_power"] == pytest.approx(-w * power * env.control_dt)
        assert info_off["reward_power"] == 0.0 and reward == pytest.approx(reward_off + info["reward_power"])


def test_command_levels_hold_the_spline_gaits_speed() -> None:
    levels = command_levels(0.0, 0.5, 11, V0)
    assert levels[0] == 0.0 and levels[-1] == 0.5 and V0 in levels and len(levels) == 11
    assert command_levels(0.3, 0.3, 5, V0) == (0.3,)


def test_reward_terms_sum_to_the_reward() -> None:
    env = BipedCommandWalkEnv(task=WalkTaskConfig.model_validate({"command": FEW_LEVELS}), episode_duration=SHORT)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        assert reward == pytest.approx(walk_total(info))
        assert reward == pytest.approx(sum(info[k] for k in WALK_TERM_KEYS))
        assert info["reward_tracking"] >= 0 and info["reward_action_rate"] <= 0
        if term or trunc:
            break


def test_a_blow_up_ends_the_episode_cleanly() -> None:
    env = make()
    obs, _ = env.reset(seed=0, options={"speed": V0})
    bad = np.full(6, np.nan, np.float32)
    obs2, reward, term, trunc, info = env.step(bad)
    assert term and not trunc and info["nonfinite"] and reward == 0.0
    np.testing.assert_array_equal(obs2, obs)
    env.reset(seed=0)
    mj(env).data.qvel[:] = np.inf  # the physics itself blows up
    _, reward, term, _, info = env.step(ZERO)
    assert term and info["nonfinite"] and reward == 0.0 and all(info[k] == 0.0 for k in WALK_TERM_KEYS)


def test_a_push_is_the_configured_impulse(robot: RobotConfig) -> None:
    sim = Simulator(robot)
    pusher = PushApplier(sim)
    pusher.reset((Push(0.1, 0.1, 2.0),))
    dt, impulse = sim.dt, 0.0
    for k in range(200):
        pusher.update(k * dt)
        impulse += sim.data.xfrc_applied[sim.waist_id, 0] * dt
    assert impulse == pytest.approx(2.0)
    pushes = draw_pushes(np.random.default_rng(0), 50, (2.0, 10.0), (1.0, 2.0), 0.1)
    assert all(2.0 <= p.t0 <= 10.0 and 1.0 <= abs(p.impulse) <= 2.0 for p in pushes)
    assert {np.sign(p.impulse) for p in pushes} == {-1.0, 1.0}


def test_a_copied_env_steps_on_exactly_as_the_original() -> None:
    """``copy.deepcopy`` of a walking env mid-walk (a snapshot to plan from) and of its Simulator: the copy reads
    its own MjData from then on, and both go on bit for bit alike under the same actions, a push included."""
    task = nominal_task(randomization={**NO_RANDOMIZATION.model_dump(), "push": {"per_episode": 1}})
    env = make(task)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, (120, env.n_actions)).astype(np.float32)
    for a in actions[:40]:
        obs, *_ = env.step(a)
    twin = copy.deepcopy(env)
    at_copy = obs.copy()
    for a in actions[40:]:
        obs, reward, terminated, _, info = env.step(a)
        obs2, reward2, terminated2, _, info2 = twin.step(a)
        np.testing.assert_array_equal(obs2, obs)
        assert (reward2, terminated2, info2["x_position"]) == (reward, terminated, info["x_position"])
        if terminated:
            break
    assert not np.array_equal(obs, at_copy)  # the copy moved on: its readings are not those of the copy's time
    sim = mj(twin)
    np.testing.assert_array_equal(sim.joint_pos(), sim.data.qpos[sim.qadr])


@pytest.mark.parametrize("deg", [-5.0, 5.0])
def test_an_incline_tilts_gravity_and_the_imu_is_referred_to_it(deg: float) -> None:
    """On the inclined floor the standing robot's accelerometer, turned by the IMU orientation the actor sees, points
    straight up (as on a real slope); turned by MuJoCo's floor-frame orientation it leans by the incline."""
    from scipy.spatial.transform import Rotation

    task = nominal_task(randomization={**NO_RANDOMIZATION.model_dump(), "incline": {"low": deg, "high": deg}})
    env = make(task, friction_range=(1.0, 1.0))
    obs, info = env.reset(seed=0, options={"speed": V0})
    assert info["randomization"]["incline_deg"] == deg
    g = mj(env).model.opt.gravity
    assert math.degrees(math.atan2(-g[0], -g[2])) == pytest.approx(deg) and np.linalg.norm(g) == pytest.approx(9.81)
    quat = slice(12, 16)  # joint_pos, joint_vel, then imu_quat
    seen, floor = [], []
    for _ in range(25):  # 0.5 s of the standing start
        obs, *_ = env.step(ZERO)
        accel = env.sim.imu()["accel"]
        w, x, y, z = obs[quat]
        seen.append(Rotation.from_quat([x, y, z, w]).apply(accel))
        w, x, y, z = env.sim.imu()["quat"]
        floor.append(Rotation.from_quat([x, y, z, w]).apply(accel))
    lean = [math.degrees(math.atan2(v[0], v[2])) for v in (np.mean(seen, 0), np.mean(floor, 0))]
    assert abs(lean[0]) < 1.0  # referred to gravity: vertical
    assert lean[1] == pytest.approx(deg, abs=1.0)  # in the floor's frame: gravity leans by the incline


def test_weaker_motors_give_less_torque(robot: RobotConfig) -> None:
    from biped.control.servo import JointServos

    torques = []
    for s in (1.0, 0.5):
        sim = Simulator(robot)
        servos = JointServos(sim, load_gains().arrays())
        MotorStrength(sim.model).apply(np.full(6, s), servos.gains)
        sim.reset(np.zeros(6))
        servos.track(np.full(6, 0.05), None, 1)
        torques.append(sim.joint_torque())
    np.testing.assert_allclose(torques[1], 0.5 * torques[0], rtol=1e-9, atol=1e-12)


def test_latency_holds_the_old_action_for_its_steps() -> None:
    task = nominal_task(randomization={**NO_RANDOMIZATION.model_dump(), "latency": {"low": 0.01, "high": 0.01}})
    env = make(task)
    refs: list[np.ndarray] = []
    env.substep_hook = lambda sim, q_ref: refs.append(q_ref.copy())
    env.reset(seed=0, options={"speed": V0})
    env.step(np.ones(6, np.float32))
    delay = round(0.01 / env.sim.dt)
    offsets = np.array(refs) - env.gait.q[: env.frame_skip]
    np.testing.assert_allclose(offsets[:delay], 0.0, atol=1e-12)
    np.testing.assert_allclose(offsets[delay:], np.broadcast_to(env.residual_bound, (env.frame_skip - delay, 6)))


def test_evaluation_task_fixes_the_command_and_one_push() -> None:
    ev = evaluation_task(WalkTaskConfig(), speed=0.4, push=2.0)
    assert (ev.command.low, ev.command.high, ev.command.levels) == (0.4, 0.4, 1)
    assert ev.randomization.push.per_episode == 1 and ev.randomization.push.impulse.low == 2.0
    assert ev.randomization.mass_scale.high == 1.0 and ev.randomization.noise.joint_pos == 0.0
    with pytest.raises(ConfigError, match=r"command\.high"):
        evaluation_task(WalkTaskConfig(), speed=0.7)


def test_walk_env_id_comes_from_the_task_block() -> None:
    assert env_id_for({"task": WalkTaskConfig()}) == WALK_ENV_ID
    assert env_id_for({"mount": "planar"}) != WALK_ENV_ID


# ---------------------------------------------------------------------------------------------- training and CLI
def walk_config(tmp_path: Path, config: str = "walk", **task: Any) -> Path:
    """A tiny PPO run of the walking task (``configs/CONFIG.yaml``): 4-s episodes, two command levels."""
    data = yaml.safe_load((Path(__file__).parents[1] / "configs" / f"{config}.yaml").read_text())
    if data.get("warm_start"):
        data["warm_start"].update({"steps": 1000, "batch_size": 64, "epochs": 2})
    data.update({"n_envs": 2, "timesteps": 128, "checkpoint_freq": 64, "eval_freq": 64, "eval_episodes": 1})
    data["env"]["episode_duration"] = SHORT
    data["env"]["task"]["command"] = FEW_LEVELS
    for k, v in task.items():
        data["env"]["task"][k] = v
    data["hyper"].update({"batch_size": 32, "net_arch": [16, 16]})
    data["hyper"]["ppo"]["n_steps"] = 32
    path = tmp_path / "walk.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_batch_runs_episode_rows_sum_their_reward_terms(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """episodes.csv of a batched run (the shipped config's ``vec_env: batch``): a row per finished episode, whose
    reward-term columns (the batch's ``episode_terms``) add up to its return."""
    config = walk_config(tmp_path)
    data = yaml.safe_load(config.read_text())
    data.update({"timesteps": 640, "checkpoint_freq": 10**6, "eval_freq": 10**6})  # 6.4 s of each env's time
    config.write_text(yaml.safe_dump(data))
    run = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(config), "--out", str(run), "--no-progress"], capsys)
    assert code == 0, err
    header, *rows = (run / "episodes.csv").read_text().splitlines()
    assert len(rows) >= 2
    for line in rows:
        vals = dict(zip(header.split(","), map(float, line.split(",")), strict=True))
        assert vals["episode_return"] == pytest.approx(sum(vals[k] for k in WALK_TERM_KEYS), rel=1e-5, abs=1e-4)
        assert vals["reward_alive"] > 0


@pytest.mark.parametrize("name", ["walk", "walk_pure"])
def test_the_same_command_and_seed_train_the_same_weights(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """A shipped config's batched envs and SBX's PPO (and the pure task's imitation warm start before it): two runs
    of one command give equal weights."""
    import jax

    from biped.rl.algos import load_policy

    config = walk_config(tmp_path, name)
    assert yaml.safe_load(config.read_text())["vec_env"] == "batch"
    params = []
    for run in ("a", "b"):
        code, _, err = run_cli(
            ["train", "--config", str(config), "--out", str(tmp_path / run), "--no-progress"], capsys
        )
        assert code == 0, err
        policy = cast(Any, load_policy(tmp_path / run / "final_model.zip")[0].policy)
        params.append(
            [np.asarray(x) for x in jax.tree_util.tree_leaves((policy.actor_state.params, policy.vf_state.params))]
        )
    for a, b in zip(*params, strict=True):
        np.testing.assert_array_equal(a, b)


def test_walking_task_trains_saves_resumes_and_evaluates(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    code, out, err = run_cli(
        ["train", "--config", str(walk_config(tmp_path)), "--out", str(run), "--no-progress"], capsys
    )
    assert code == 0, err
    assert (run / "checkpoints" / "step_128.zip").is_file() and not list((run / "checkpoints").glob("*.pkl"))
    header = (run / "episodes.csv").read_text().splitlines()[0].split(",")
    assert [c for c in header if c.startswith("reward_")] == list(WALK_TERM_KEYS)  # the task's own terms
    code, out, err = run_cli(["train", "--resume", str(run), "--timesteps", "192", "--no-progress"], capsys)
    assert code == 0, err
    assert (run / "checkpoints" / "step_192.zip").is_file()
    assert json.loads((run / "run.json").read_text())["timesteps"] == 192
    ev = tmp_path / "ev"
    zip_ = str(run / "checkpoints" / "step_192.zip")
    argv = ["eval", zip_, "--episodes", "1", "--speed", "0.1", "--push", "1.0", "--no-video", "--out", str(ev)]
    code, out, err = run_cli(argv, capsys)
    assert code == 0, err
    m = json.loads((ev / "metrics.json").read_text())
    ep = m["per_episode"][0]
    assert ep["command_mps"] == 0.1 and len(ep["pushes"]) == 1 and abs(ep["pushes"][0][1]) == 1.0
    assert "walking phase" in out
    way = "forward" if ep["pushes"][0][1] > 0 else "backward"
    assert m["pushes_survived"][way] == [int(not ep["fell"]), 1]
    assert f"{way} {int(not ep['fell'])} of 1" in out
    # provenance: the zip says which command, commit, config, robot and gait made it, and biped eval prints it
    from biped.rl.algos import read_model_info
    from biped.rl.provenance import git_commit

    prov = read_model_info(zip_).provenance
    assert prov is not None and prov["command"].startswith("biped train --config ")
    assert prov["resumed"] == [f"biped train --resume {run} --timesteps 192 --no-progress"]
    assert prov["commit"] == git_commit() and prov["config"]["env"]["gait"] == load_gait().model_dump(mode="json")
    assert prov["config"]["env"]["robot"]["dimensions"]["thigh_length"] == 0.3
    assert f"trained by: {prov['command']}" in out and "hips at 0.9375 of the straight leg" in out
    assert f"resumed by: {prov['resumed'][0]}" in out
    # the spline + PID walk alone under the same conditions: the zero residual, whatever the policy would do
    argv = ["eval", zip_, "--episodes", "1", "--speed", "0.1", "--spline-only", "--no-video", "--out", str(ev)]
    code, out, err = run_cli(argv, capsys)
    assert code == 0, err
    spline = json.loads((ev / "metrics.json").read_text())
    assert spline["gait"]["saturated_action_share"] == 0.0 and spline["controller"].startswith("spline + PID")
    q = np.load(ev / "episode_0.npz")
    env = BipedCommandWalkEnv(task=nominal_task(), episode_duration=SHORT)
    env.reset(options={"speed": 0.1})
    np.testing.assert_array_equal(q["q_ref"][1 : env.frame_skip + 1], env.gait.q[: env.frame_skip])
    _fine_tune_starts_from_the_weights(tmp_path, Path(zip_), capsys)


def _fine_tune_starts_from_the_weights(tmp_path: Path, source: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``init_from``: a new run starts from a policy's weights; a policy of other spaces is refused up front."""
    from biped.rl.algos import copy_weights, load_policy, make_model, make_vec_env
    from biped.rl.config import config_for

    cfg = config_for(None, walk_config(tmp_path), init_from=str(source))
    env = make_vec_env(cfg.env.env_kwargs(), 2, seed=3)
    model, (src, _) = make_model(cfg, env, None), load_policy(source)
    obs: Any = env.reset()
    fresh = model.predict(obs, deterministic=True)[0]
    assert not np.allclose(fresh, src.predict(obs, deterministic=True)[0])
    copy_weights(model, source)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], src.predict(obs, deterministic=True)[0])
    data = yaml.safe_load(walk_config(tmp_path, observation=["joint_pos", "command", "clock"]).read_text())
    data["init_from"] = str(source)
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(data))
    run = tmp_path / "fine"
    code, _, err = run_cli(["train", "--config", str(tmp_path / "other.yaml"), "--out", str(run)], capsys)
    assert_one_line_error(code, err, "observation_space has shape")
    assert not run.exists()
    robot = load_robot().model_dump(mode="json")  # the same spaces on legs 10 % shorter: another robot
    robot["dimensions"]["thigh_length"] = robot["dimensions"]["shank_length"] = 0.27
    data = yaml.safe_load(walk_config(tmp_path).read_text())
    data["init_from"], data["env"]["robot"] = str(source), robot
    (tmp_path / "shorter.yaml").write_text(yaml.safe_dump(data))
    code, _, err = run_cli(["train", "--config", str(tmp_path / "shorter.yaml"), "--out", str(run)], capsys)
    assert_one_line_error(code, err, "trained on another robot")
    assert not run.exists()


@pytest.mark.parametrize(
    ("task", "field"),
    [
        ({"command": {"low": -0.1, "high": 0.5, "levels": 3}}, "command.low"),
        ({"action": {"mode": "residual", "bound": [0.3, 5.0, 0.3]}}, "bound of the knee"),
        ({"observation": ["joint_pos", "lidar"]}, "unknown observation 'lidar'"),
        ({"randomization": {"incline": {"low": -20.0, "high": 5.0}}}, "incline must lie in [-15, 15] degrees"),
        ({"randomization": {"payload": {"low": -1.0, "high": 1.0}}}, "payload must lie in [0, 5] kg"),
        ({"randomization": {"push": {"impulse": {"low": 1.0, "high": 100.0}}}}, "impulse must lie in [0, 20] N·s"),
        ({"randomization": {"push": {"impulse": {"low": -1.0, "high": 1.0}}}}, "impulse must lie in [0, 20] N·s"),
    ],
)
def test_bad_walking_config_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], task: dict[str, Any], field: str
) -> None:
    run = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(walk_config(tmp_path, **task)), "--out", str(run)], capsys)
    assert_one_line_error(code, err, field)
    assert not run.exists()  # refused before anything was written


def test_speed_and_push_need_a_walking_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from biped.paths import MODELS_DIR

    code, _, err = run_cli(
        ["eval", str(MODELS_DIR / "ddpg_paper.zip"), "--speed", "0.2", "--out", str(tmp_path)], capsys
    )
    assert_one_line_error(code, err, "--speed")
    code, _, err = run_cli(["eval", "--push", "-1", "--out", str(tmp_path)], capsys)
    assert_one_line_error(code, err, "--push")


def test_wall_time_curves_of_several_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = []
    for i in range(2):
        run = tmp_path / f"walk_s{i}"
        (run / "eval").mkdir(parents=True)
        np.savez(
            run / "eval" / "evaluations.npz",
            timesteps=[100, 200],
            results=[[1.0, 2.0], [3.0, 5.0]],
            ep_lengths=[[10, 20], [30, 40]],
            wall_s=[60.0, 120.0 + i],
            fell=[[1.0, 0.0], [0.0, 0.0]],
        )
        runs.append(str(run))
    png, csv_path = tmp_path / "w.png", tmp_path / "w.csv"
    code, _, err = run_cli(["curve", *runs, "--out", str(png), "--csv", str(csv_path)], capsys)
    assert code == 0, err
    assert png.stat().st_size > 0
    rows = csv_path.read_text().splitlines()
    assert rows[0] == "run,wall_s,timesteps,mean_eval_return,eval_fall_rate"
    assert rows[1:3] == ["walk_s0,60.0,100,1.5,0.5", "walk_s0,120.0,200,4,0"]
    assert rows[4] == "walk_s1,121.0,200,4,0"
    np.savez(tmp_path / "walk_s0" / "eval" / "evaluations.npz", timesteps=[1], results=[[1.0]], ep_lengths=[[1]])
    code, _, err = run_cli(["curve", "--wall-time", runs[0], "--out", str(png)], capsys)
    assert_one_line_error(code, err, "no wall time")


def test_the_incline_experiment_is_the_walking_task_plus_payload_and_incline() -> None:
    """configs/walk_incline.yaml is configs/walk.yaml with a payload and an incline, on the walking task's earlier
    recipe (the one its documented figures were measured on): its values are that recipe's, and nothing else
    differs."""
    from biped.paths import CONFIG_DIR
    from biped.rl.config import load_train_config

    walk, incline = (load_train_config(CONFIG_DIR / f"{n}.yaml").model_dump() for n in ("walk", "walk_incline"))
    r0, r1 = walk["env"]["task"]["randomization"], incline["env"]["task"]["randomization"]
    zero = {"low": 0.0, "high": 0.0}
    assert (r0.pop("payload"), r0.pop("incline")) == (zero, zero)
    assert (r1.pop("payload"), r1.pop("incline")) == ({"low": 0.0, "high": 1.0}, {"low": -6.0, "high": 6.0})
    assert (walk.pop("vec_env"), incline.pop("vec_env")) == ("batch", "dummy")  # the batch has neither
    earlier = {  # the earlier recipe, where it differs from the shipped one
        ("n_envs",): 16,
        ("timesteps",): 2_000_000,
        ("env", "episode_duration"): 20.0,
        ("env", "task", "action", "bound"): (0.3, 0.3, 0.3),
        ("env", "task", "reward", "tracking_sigma"): 0.15,
        ("env", "task", "reward", "pace"): 0.0,
        ("env", "task", "reward", "power"): 0.0,
        ("env", "task", "randomization", "push", "per_episode"): 2,
        ("env", "task", "randomization", "push", "impulse"): {"low": 0.0, "high": 2.5},
        ("env", "task", "recovery"): None,
        ("hyper", "batch_size"): 512,
        ("hyper", "ppo", "n_steps"): 128,
        ("hyper", "ppo", "n_epochs"): 10,
        ("hyper", "ppo", "target_kl"): None,
        ("eval_freq",): 50_000,
        ("eval_episodes",): 5,  # one env after the other: fewer validation episodes than a batch runs at once
    }
    for path, value in earlier.items():
        a, b = walk, incline
        for key in path[:-1]:
            a, b = a[key], b[key]
        assert b.pop(path[-1]) == value and a.pop(path[-1]) != value, path
    assert incline == walk  # nothing else differs


def test_pushes_survived_counts_walks_by_the_direction_of_their_pushes() -> None:
    from biped.rl.evaluate import Episode, pushes_survived

    def ep(pushes: list[list[float]], fell: bool, nonfinite: bool = False) -> Episode:
        return Episode(0, 0.0, 1, fell, nonfinite, 1.0, None, np.zeros((0, 1)), {"pushes": pushes})  # type: ignore[arg-type]

    walks = [
        ep([[3.0, 2.0]], False),
        ep([[5.0, 1.5]], False),
        ep([[4.0, 2.0]], True),
        ep([[3.5, -2.0]], False),
        ep([[3.5, -2.0]], False, nonfinite=True),  # blown up: not survived
        ep([[3.5, -2.0], [6.0, 2.0]], False),  # both ways: neither count
        ep([], True),  # not pushed
    ]
    assert pushes_survived(walks) == {"forward": [2, 3], "backward": [1, 2]}
    assert pushes_survived([ep([], False)]) is None
