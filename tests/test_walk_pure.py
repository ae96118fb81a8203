"""The pure walking task (``configs/walk_pure.yaml``): the policy's action is the servos' joint targets, reached
along ramps; the reference gait only runs the clock and the imitation reward; the imitation warm start
(:mod:`biped.rl.imitation`) learns the reference by regression before PPO."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from biped.configio import merge, read_config
from biped.control.hybrid import HybridController
from biped.envs.walk_batch import BatchedCommandWalk
from biped.envs.walk_config import ACTOR_OBSERVATIONS, ActionConfig, WalkTaskConfig
from biped.paths import CONFIG_DIR
from biped.rl.config import TrainConfig, WarmStartConfig
from biped.rl.imitation import collect, fit
from conftest import mj
from test_cli_rl import assert_one_line_error, run_cli
from test_walk_task import SHORT, V0, make, nominal_task

PURE = {"mode": "pure", "bound": [1.2, 1.0, 1.2]}


def test_pure_targets_are_held_position_commands_after_the_latency() -> None:
    env = make(nominal_task(action=PURE))
    env.reset(seed=0, options={"speed": V0})
    c: HybridController = env.controller
    n = env.frame_skip
    a1, a2 = np.full(6, 0.2), np.full(6, -0.1)
    q1, qd1 = c.targets(a1)
    t1, t2 = c.q_home + a1 * c.bound, c.q_home + a2 * c.bound
    np.testing.assert_allclose(q1, np.tile(t1, (n, 1)))
    d = 3  # the last target for d physics steps, then the new one; never a reference velocity
    q2, qd2 = c.targets(a2, latency_steps=d)
    np.testing.assert_allclose(q2, np.vstack([np.tile(t1, (d, 1)), np.tile(t2, (n - d, 1))]))
    assert not qd1.any() and not qd2.any()
    assert c.rk == 2 * n  # the clock ran two control steps


def test_ramped_targets_move_linearly_to_each_action_after_the_latency() -> None:
    env = make(nominal_task(action={**PURE, "ramp": True}))
    env.reset(seed=0, options={"speed": V0})
    c: HybridController = env.controller
    n, dt = env.frame_skip, env.sim.dt
    t0 = c.q_home
    a1, a2, a3 = np.full(6, 0.2), np.full(6, -0.1), np.full(6, 0.05)
    t1, t2, t3 = (c.q_home + a * c.bound for a in (a1, a2, a3))
    frac = (np.arange(1, n + 1) / n)[:, None]
    q1, qd1 = c.targets(a1)  # from the home pose to t1 over the control step, the slope as the velocity
    np.testing.assert_allclose(q1, t0 + frac * (t1 - t0))
    np.testing.assert_allclose(qd1, np.tile((t1 - t0) / (n * dt), (n, 1)))
    np.testing.assert_allclose(q1[-1], t1)
    env.reset(seed=0, options={"speed": V0})
    d = 3  # an episode's latency delays every ramp by d physics steps: each starts where the last one ends
    q1, qd1 = c.targets(a1, latency_steps=d)
    np.testing.assert_allclose(q1[:d], np.tile(t0, (d, 1)))
    assert not qd1[:d].any()
    np.testing.assert_allclose(q1[d:], t0 + frac[: n - d] * (t1 - t0))
    q2, qd2 = c.targets(a2, latency_steps=d)  # the first d steps finish the ramp to t1, then t1 to t2 starts
    np.testing.assert_allclose(q2[:d], t0 + frac[n - d :] * (t1 - t0))
    np.testing.assert_allclose(q2[d - 1], t1)
    np.testing.assert_allclose(qd2[:d], np.tile((t1 - t0) / (n * dt), (d, 1)))
    np.testing.assert_allclose(q2[d:], t1 + frac[: n - d] * (t2 - t1))
    np.testing.assert_allclose(qd2[d:], np.tile((t2 - t1) / (n * dt), (n - d, 1)))
    q3, _ = c.targets(a3, latency_steps=d)
    np.testing.assert_allclose(q3[d - 1], t2)
    np.testing.assert_allclose(q3[d:], t2 + frac[: n - d] * (t3 - t2))
    with pytest.raises(ValueError, match="ramp needs"):
        ActionConfig.model_validate({"mode": "residual", "ramp": True})


def test_the_pure_clock_runs_and_the_imitation_reward_measures_the_pose() -> None:
    w, sigma = 2.0, 0.4
    env = make(nominal_task(action=PURE, reward={"imitation": w, "imitation_sigma": sigma}))
    obs, _ = env.reset(seed=0, options={"speed": V0})
    blocks = env.task.observation
    sizes = {**ACTOR_OBSERVATIONS, "prev_action": env.task.action.size}
    start = sum(sizes[b] for b in blocks[: blocks.index("clock")])  # the clock block's offset
    clocks = [obs[start : start + 2].copy()]
    for _ in range(10):
        obs, _, _, _, info = env.step(np.zeros(6, np.float32))
        clocks.append(obs[start : start + 2].copy())
        c = env.controller
        e = mj(env).joint_pos() - c.gait.q[c.rk]
        assert info["reward_imitation"] == pytest.approx(w * np.exp(-(e @ e) / sigma**2) * env.control_dt)
    phases = np.unwrap([np.arctan2(s, co) for s, co in clocks])
    np.testing.assert_allclose(np.diff(phases), 2 * np.pi * env.control_dt / env.gait.params.period, rtol=1e-5)
    assert env.reference_time == pytest.approx(10 * env.control_dt)


def _batch(n: int = 4, top: float = 0.5, **task: Any) -> BatchedCommandWalk:
    t = nominal_task(**{"action": PURE, **task}, command={"low": 0.0, "high": top, "levels": 3})
    return BatchedCommandWalk({"task": t, "episode_duration": SHORT}, n, nthread=1)


@pytest.mark.parametrize(
    ("ramp", "ahead", "led"),
    [({}, 0.5, True), ({"ramp": True, "feed_forward": 0.0}, 1.0, True), ({"ramp": True}, 1.0, False)],
    ids=["held", "ramped_led", "ramped_fed_forward"],
)
def test_the_reference_action_leads_the_reference_and_walks_it(ramp: dict[str, Any], ahead: float, led: bool) -> None:
    """The reference action's targets are the reference's angles mid-step (held) or where the ramp ends (ramped),
    led by kd/kp times its velocities unless the ramp feeds its slope forward (the spline walk's velocity
    feed-forward through the PID's P term, or through its D term): open loop, the robot walks the reference's
    way, its joints near the reference's (up to the spline walk's speed: faster, the led targets leave the joints'
    range and the policy has to learn more)."""
    batch = _batch(top=V0, action={**PURE, **ramp})
    batch.seed(0)
    batch.reset()
    gains = batch.template.servos.gains
    lead = gains.kd / gains.kp if led else 0.0
    worst = 0.0
    for _ in range(150):
        a = batch.reference_action()
        k = batch.rk + round(ahead * batch.frame_skip)
        target = batch.Q[batch.level, k] + lead * batch.QD[batch.level, k]
        inside = np.abs((target - batch.q_home) / batch.bound) < 1.0
        np.testing.assert_allclose((batch.q_home + a * batch.bound)[inside], target[inside], atol=1e-12)
        _, _, done, infos = batch.step(a.astype(np.float32))
        assert not done.any() and not batch.step_info["fell"].any() and all(i == {} for i in infos)
        e = batch.sim.joint_pos() - batch.Q[batch.level, batch.rk]
        worst = max(worst, float(np.abs(e).max()))
    assert worst < 0.07  # rad


def test_the_warm_start_fits_the_actor_to_the_reference_and_the_critic_to_the_returns() -> None:
    from biped.rl.algos import make_model

    batch = _batch(n=4)
    batch.seed(0)
    cfg = WarmStartConfig(steps=2_000, noise=0.01, epochs=30, learning_rate=3e-3, batch_size=256)
    demos = collect(batch, cfg, gamma=0.99, seed=0)
    assert demos.obs.shape == (2_000, batch.last_obs.shape[1])
    assert np.all(np.abs(demos.actions) <= 1.0) and demos.value_mask.any()
    train = TrainConfig.model_validate(
        {"algo": "ppo", "backend": "sbx", "n_envs": 4, "vec_env": "batch", "hyper": {"net_arch": [32, 32]}}
    )
    model = make_model(train, batch, tensorboard_log=None)
    report = fit(model, demos, cfg, seed=0)
    assert report["actor_mse_after"] < 0.2 * report["actor_mse_before"]
    assert report["critic_mse_after"] < 0.2 * report["critic_mse_before"]
    mean, _ = model.predict(demos.obs, deterministic=True)  # the policy acts with the fitted actor
    # (predict clips to the action box, which can only bring a mean nearer its label)
    assert np.mean((mean - demos.actions) ** 2) == pytest.approx(report["actor_mse_after"], rel=0.05)


@pytest.mark.parametrize(
    ("update", "field"),
    [
        ({"algo": "ddpg"}, "warm_start needs algo: ppo"),
        ({"env": {"task": {"action": {"mode": "residual", "ramp": False}}}}, "env.task.action.mode: pure"),
        ({"warm_start": {"steps": 10}}, "warm_start.steps"),
        ({"warm_start": {"noise": 2.0}}, "warm_start.noise"),
        ({"env": {"task": {"reward": {"imitation_sigma": 0.0}}}}, "imitation_sigma"),
        ({"env": {"task": {"action": {"feed_forward": 1.5}}}}, "feed_forward"),
        ({"env": {"task": {"action": {"mode": "residual", "ramp": True}}}}, "ramp needs"),
    ],
)
def test_a_bad_warm_start_is_one_line_and_writes_nothing(
    tmp_path: Path, update: dict[str, Any], field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = merge(read_config(CONFIG_DIR / "walk_pure.yaml"), update)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    code, _, err = run_cli(["train", "--config", str(path), "--out", str(out)], capsys)
    assert_one_line_error(code, err, field)
    assert not out.exists()


def test_action_mode_pure_has_no_clock_pacing() -> None:
    with pytest.raises(ValueError, match="timing needs"):
        ActionConfig.model_validate({"mode": "pure", "timing": 0.2})
    WalkTaskConfig.model_validate({"action": PURE})
