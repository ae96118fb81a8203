"""Speed of the RL environment against raw MuJoCo, and training speed of DDPG, TD3 and SAC, side by side.

    .venv/bin/python benchmarks/bench_env.py [--part env|train|all] [--out docs/data/bench_env.json]

``env``: control steps per second of ``biped/BipedWalk-v0`` (20 physics steps of 1 ms each, the PID at every
physics step in position mode), against the same model stepped by ``mujoco.rollout`` (open loop, replaying the
torques the env applied, so the contacts are the same) and by a plain Python ``mj_step`` loop, all on one thread.
``train``: environment steps per second while learning (after ``learning_starts``) for each algorithm with its
config's hyperparameters, one after the other in the same process. Results are printed as a Markdown table and
written as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np
import torch

import biped  # noqa: F401  (registers the environment)
from biped.envs import ENV_ID
from biped.envs.biped_walk import BipedWalkEnv

ROOT = Path(__file__).resolve().parents[1]


def _env(**kw: Any) -> BipedWalkEnv:
    env = gym.make(ENV_ID, **kw).unwrapped
    assert isinstance(env, BipedWalkEnv)
    return env


def bench_env(steps: int, repeats: int) -> dict[str, Any]:
    """Env control steps/s (standing and random actions, both action modes) and the raw MuJoCo baselines."""
    out: dict[str, Any] = {"control_steps": steps, "repeats": repeats}
    rng = np.random.default_rng(0)
    for mode in ("position", "torque"):
        for kind in ("standing", "random"):
            env = _env(action_mode=mode)
            acts = np.zeros((steps, 6), np.float32) if kind == "standing" else rng.uniform(-0.3, 0.3, (steps, 6))
            best = 0.0
            for _ in range(repeats):
                env.reset(seed=0)
                t0 = time.perf_counter()
                for a in acts:
                    _, _, term, trunc, _ = env.step(a)
                    if term or trunc:
                        env.reset()
                best = max(best, steps / (time.perf_counter() - t0))
            out[f"env_{mode}_{kind}_steps_per_s"] = best

    # Raw MuJoCo on the same model, same 20 substeps per control step, replaying the env's torques.
    env = _env()
    env.reset(seed=0)
    torques: list[np.ndarray] = []
    env.substep_hook = lambda sim, _q: torques.append(sim.data.ctrl.copy())
    for _ in range(steps):
        env.step(np.zeros(6, np.float32))
    env.substep_hook = None
    ctrl = np.array(torques)[None]  # (1, nstep, nu)
    model, data = env.sim.model, mujoco.MjData(env.sim.model)
    env.reset(seed=0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, env.sim.data, state0, spec)
    nstep = ctrl.shape[1]
    best_rollout = best_loop = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        mujoco.rollout.rollout(model, data, state0[None], ctrl, nstep=nstep)
        best_rollout = max(best_rollout, nstep / (time.perf_counter() - t0))
        mujoco.mj_setState(model, data, state0, spec)
        t0 = time.perf_counter()
        for u in ctrl[0]:
            data.ctrl[:] = u
            mujoco.mj_step(model, data)
        best_loop = max(best_loop, nstep / (time.perf_counter() - t0))
    fs = env.frame_skip
    out["rollout_physics_steps_per_s"] = best_rollout
    out["rollout_control_steps_per_s"] = best_rollout / fs
    out["mj_step_loop_physics_steps_per_s"] = best_loop
    out["mj_step_loop_control_steps_per_s"] = best_loop / fs
    out["frame_skip"] = fs
    return out


def bench_train(steps: int, learning_starts: int) -> dict[str, Any]:
    """Env steps/s while learning for each algorithm (its default config: same env, its own hyperparameters)."""
    from biped.rl.algos import make_model, make_vec_env, seed_everything
    from biped.rl.config import ALGOS, config_for

    out: dict[str, Any] = {"steps": steps, "learning_starts": learning_starts}
    for algo in ALGOS:
        cfg = config_for(algo, None)
        cfg = cfg.model_copy(update={"hyper": cfg.hyper.model_copy(update={"learning_starts": learning_starts})})
        seed_everything(0, 1)
        model = make_model(cfg, make_vec_env(cfg.env.env_kwargs()), tensorboard_log=None)
        model.learn(learning_starts)  # fill the buffer first: the timing below is learning only
        t0 = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        out[f"{algo}_steps_per_s"] = steps / (time.perf_counter() - t0)
        out[f"{algo}_batch_size"] = cfg.hyper.batch_size
        out[f"{algo}_net_arch"] = cfg.hyper.net_arch
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("env", "train", "all"), default="all")
    parser.add_argument("--env-steps", type=int, default=2000, help="control steps per env timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--train-steps", type=int, default=3000, help="learning steps per algorithm")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_env.json")
    args = parser.parse_args()
    torch.set_num_threads(1)

    old: dict[str, Any] = json.loads(args.out.read_text()) if args.out.is_file() else {}
    result: dict[str, Any] = dict(old)
    result["machine"] = {
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "platform": platform.platform(),
        "torch_threads": torch.get_num_threads(),
        "mujoco": mujoco.__version__,
    }
    if args.part in ("env", "all"):
        result["env"] = bench_env(args.env_steps, args.repeats)
        e = result["env"]
        print("| what | control steps/s (0.02 s) | physics steps/s (1 ms) |\n|---|---|---|")
        for key, label in (
            ("env_position_standing_steps_per_s", "env, position mode (PID 1 kHz), standing"),
            ("env_position_random_steps_per_s", "env, position mode (PID 1 kHz), random actions"),
            ("env_torque_standing_steps_per_s", "env, torque mode, zero torque (falls, resets)"),
            ("env_torque_random_steps_per_s", "env, torque mode, random actions"),
            ("rollout_control_steps_per_s", "mujoco.rollout, same model and torques"),
            ("mj_step_loop_control_steps_per_s", "Python mj_step loop, same model and torques"),
        ):
            print(f"| {label} | {e[key]:.0f} | {e[key] * e['frame_skip']:.0f} |")
    if args.part in ("train", "all"):
        result["train"] = bench_train(args.train_steps, learning_starts=1000)
        t = result["train"]
        print("\n| algorithm | batch | net | training env steps/s |\n|---|---|---|---|")
        for algo in ("ddpg", "td3", "sac"):
            print(f"| {algo} | {t[f'{algo}_batch_size']} | {t[f'{algo}_net_arch']} | {t[f'{algo}_steps_per_s']:.0f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
