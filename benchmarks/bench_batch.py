"""Training at the physics limit? The walking task's env and training against MuJoCo's batch alone, side by side.

    .venv/bin/python benchmarks/bench_batch.py [--envs N] [--steps 200] [--repeats 3] [--train-rollouts 4]
        [--out docs/data/bench_batch.json] [--figure docs/figures/bench_batch.png]

All on the shipped walking config (``configs/walk.yaml``), ``--envs`` simulations (default: the config's
``n_envs``), every core:

- ``one simulation, one thread``: a plain ``mj_step`` loop, for what the cores could give at best;
- ``physics limit``: ``mujoco.batch`` stepping the same model, substeps and number of simulations on every core,
  one call per control step, reading positions, velocities and sensors after each and doing nothing else;
- the same with one call per physics step (what the task needs: its spline reference changes at the physics rate);
- ``batched env``: :class:`biped.envs.walk_batch.BatchedCommandWalk` with random actions (``vec_env: batch``);
- ``DummyVecEnv``: the single envs one after the other (``vec_env: dummy``, what training used before);
- training: ``biped train`` (the config's learner, SBX's PPO, with the run's callbacks; no validation in the
  window) on either, in steady state (two rollouts and updates first, to compile), env steps per second over
  ``--train-rollouts`` rollouts and updates; and the pure walking task's (``configs/walk_pure.yaml``: the same
  model, 128-128 networks, its own 16 envs x 512 steps) on the batch.

Env steps per second, best of ``--repeats`` (the machine is shared: other load only slows a repeat down). The
machine's speed also drifts over minutes, so every row is measured between two measurements of the physics limit
and given as a fraction of the higher. Writes JSON and a bar figure (each row's limit as an outline).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import mujoco.batch
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from biped.envs.walk_batch import BatchedCommandWalk
from biped.rl.algos import make_vec_env
from biped.rl.config import load_train_config
from biped.rl.train import train
from biped.robot.config import load_robot
from biped.robot.mjcf import build_model, servo_ctrl_slices

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "walk.yaml"
PURE_CONFIG = ROOT / "configs" / "walk_pure.yaml"


def physics_limit(n_envs: int, steps: int, repeats: int, per_substep: bool) -> float:
    """Env steps/s of ``mujoco.batch`` alone on the walking task's model: standing references, ``frame_skip``
    substeps per control step, positions, velocities and sensors read after each."""
    robot = load_robot()
    model = build_model(robot)
    frame_skip = round(0.02 / model.opt.timestep)
    batch = mujoco.batch.Batch(model, n_envs, os.cpu_count() or 1, persistent=True)
    qpos, qvel, ctrl, sensordata = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl"), batch.bind("sensordata")
    pos = servo_ctrl_slices(model)[0]
    best = 0.0
    for _ in range(repeats):
        batch.reset()
        ctrl[:, pos] = qpos[:, [model.joint(j).qposadr[0] for j in range(3, model.njnt)]]
        t0 = time.perf_counter()
        for _ in range(steps):
            if per_substep:
                for _ in range(frame_skip):
                    batch.step(nstep=1, stage=mujoco.mjtStage.mjSTAGE_VEL)
            else:
                batch.step(nstep=frame_skip, stage=mujoco.mjtStage.mjSTAGE_VEL)
            _ = qpos.copy(), qvel.copy(), sensordata.copy()
        best = max(best, steps * n_envs / (time.perf_counter() - t0))
    return best


def single_thread_rate(steps: int, repeats: int) -> float:
    """Env steps/s of one simulation in a plain ``mj_step`` loop on one thread (the same model and substeps)."""
    model = build_model(load_robot())
    data = mujoco.MjData(model)
    frame_skip = round(0.02 / model.opt.timestep)
    best = 0.0
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data, nstep=frame_skip)
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def vec_env_rate(venv: VecEnv, steps: int, repeats: int) -> float:
    """Env steps/s of a vector env under random actions (small residuals: it walks, with the resets it meets)."""
    rng = np.random.default_rng(0)
    venv.seed(0)
    venv.reset()
    best = 0.0
    for _ in range(repeats):
        actions = rng.uniform(-0.3, 0.3, (steps, venv.num_envs, venv.action_space.shape[0])).astype(np.float32)  # type: ignore[index]
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        best = max(best, steps * venv.num_envs / (time.perf_counter() - t0))
    return best


class _RolloutClock(BaseCallback):
    """The time and step count at the start of every rollout, and the time at its end (the update follows)."""

    def __init__(self) -> None:
        super().__init__()
        self.marks: list[tuple[float, int]] = []
        self.ends: list[float] = []

    def _on_rollout_start(self) -> None:
        self.marks.append((time.perf_counter(), self.num_timesteps))

    def _on_rollout_end(self) -> None:
        self.ends.append(time.perf_counter())

    def _on_step(self) -> bool:
        return True


def train_rate(config: Path, kind: str, n_envs: int, rollouts: int) -> dict[str, float]:
    """``biped train`` of ``config`` on ``kind`` envs, its callbacks included (episode statistics, checkpoints, the
    progress of a run) but no validation in the window: steady-state env steps/s over ``rollouts`` rollouts and
    updates, after two to compile, and the window's time split into the rollouts (env and policy) and the PPO
    updates; ``steps_per_s_update_only`` is the rate if the rollouts took no time at all, the most this learner
    with these hyper-parameters can train at on this machine."""
    cfg = load_train_config(config)
    per = cfg.hyper.ppo.n_steps * n_envs
    update: dict[str, Any] = {
        "n_envs": n_envs,
        "vec_env": kind,
        "timesteps": per * (rollouts + 3),  # the window: from the third rollout's start to the last's
        "eval_freq": 10**9,
        "checkpoint_freq": 10**9,
    }
    if cfg.warm_start is not None:  # fitted on one rollout's worth of steps: its cost is not the trainer's
        update["warm_start"] = cfg.warm_start.model_copy(update={"steps": per})
    clock = _RolloutClock()
    with tempfile.TemporaryDirectory() as tmp:
        train(cfg.model_copy(update=update), Path(tmp) / "run", progress=False, callbacks=[clock])
    (t0, s0), (t1, s1) = clock.marks[2], clock.marks[-1]
    window = range(2, len(clock.marks) - 1)  # rollout j and the update after it, within the window
    rollout_s = sum(clock.ends[j] - clock.marks[j][0] for j in window)
    update_s = sum(clock.marks[j + 1][0] - clock.ends[j] for j in window)
    return {
        "steps_per_s": (s1 - s0) / (t1 - t0),
        "steps": s1 - s0,
        "wall_s": t1 - t0,
        "rollout_s": rollout_s,
        "update_s": update_s,
        "steps_per_s_update_only": (s1 - s0) / update_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=None, help="default: configs/walk.yaml's n_envs")
    parser.add_argument("--steps", type=int, default=200, help="control steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--train-rollouts", type=int, default=4)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_batch.json")
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "bench_batch.png")
    args = parser.parse_args()
    walk = load_train_config(CONFIG)
    n = walk.n_envs if args.envs is None else args.envs
    env_kwargs = walk.env.env_kwargs()
    rows: dict[str, float] = {}
    beside: dict[str, float] = {}  # the physics limit measured just before and just after each row (the higher)

    def limit() -> float:
        return physics_limit(n, args.steps, args.repeats, False)

    def measure(name: str, rate: Callable[[], float]) -> None:
        before = limit()
        rows[name] = rate()
        beside[name] = max(before, limit())

    measure("physics limit (one batch call per control step)", limit)
    measure("physics, one batch call per physics step", lambda: physics_limit(n, args.steps, args.repeats, True))
    measure(
        "physics, one simulation, one thread (mj_step loop)", lambda: single_thread_rate(args.steps * 4, args.repeats)
    )
    batched = BatchedCommandWalk(env_kwargs, n)
    measure("batched env (vec_env: batch), random actions", lambda: vec_env_rate(batched, args.steps, args.repeats))
    batched.close()
    dummy = make_vec_env(env_kwargs, n, seed=0, kind="dummy")
    measure("DummyVecEnv of single envs, random actions", lambda: vec_env_rate(dummy, args.steps, args.repeats))
    dummy.close()
    train: dict[str, dict[str, float]] = {}

    def trained(key: str, config: Path, kind: str, envs: int) -> float:
        train[key] = train_rate(config, kind, envs, args.train_rollouts)
        return train[key]["steps_per_s"]

    pure_envs = load_train_config(PURE_CONFIG).n_envs
    measure("PPO training (biped train) on the batched env", partial(trained, "batch", CONFIG, "batch", n))
    measure("PPO training on DummyVecEnv", partial(trained, "dummy", CONFIG, "dummy", n))
    measure(
        "PPO training, the pure task (128-128 networks)",
        partial(trained, "batch, configs/walk_pure.yaml", PURE_CONFIG, "batch", pure_envs),
    )
    rows["PPO updates alone (the batched run's rollouts taking no time)"] = train["batch"]["steps_per_s_update_only"]
    beside["PPO updates alone (the batched run's rollouts taking no time)"] = beside[
        "PPO training (biped train) on the batched env"
    ]
    print(f"| {n} envs, shipped walking config | env steps/s | the physics limit beside it | of that limit |")
    print("|---|---|---|---|")
    for name, rate in rows.items():
        print(f"| {name} | {rate:,.0f} | {beside[name]:,.0f} | {rate / beside[name]:.2f} |")
    for kind, r in train.items():
        print(f"training, {kind}: rollouts {r['rollout_s']:.2f} s, PPO updates {r['update_s']:.2f} s")
    result: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
        "mujoco": mujoco.__version__,
        "n_envs": n,
        "steps_per_s": rows,
        "physics_limit_beside": beside,
        "fraction_of_physics_limit": {k: v / beside[k] for k, v in rows.items()},
        "training": train,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    fig, ax = plt.subplots(figsize=(8, 3.6))
    names = list(rows)[::-1]
    ax.barh(names, [rows[k] for k in names], color=["C1" if "PPO" in k else "C0" for k in names])
    ax.barh(names, [beside[k] for k in names], color="none", edgecolor="k", lw=0.6)  # the limit beside each
    ax.set_xlabel(f"env steps per second ({n} envs, {os.cpu_count()} cores)")
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120)
    print(f"\nwrote {args.out} and {args.figure}")


if __name__ == "__main__":
    main()
