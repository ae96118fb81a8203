"""Speed of the RL environment against raw MuJoCo on the same model, and of batched environments on the cores.

    .venv/bin/python benchmarks/bench_env.py [--env-steps 3000] [--repeats 3] [--out docs/data/bench_env.json]

``single``: control steps per second of ``biped/BipedWalk-v0`` (one control step = ``frame_skip`` physics steps,
the servos' P and D inside MuJoCo's step), standing and with random actions, against ``mujoco.rollout`` on the same
model with the same substeps and actuators (open loop: it replays the controls the env wrote, so the physics is the
same) and against a plain Python ``mj_step`` loop, all on one thread, best of ``repeats``.
``batched``: total env steps per second of N environments stepped together: ``SharedMemoryVecEnv`` (ours: the envs
split over the cores, shared memory, spin-waiting), SB3's ``SubprocVecEnv`` (one process per env, pipes) and
``DummyVecEnv`` (one after the other), against ``DummyVecEnv`` with one env (what training used before), and
``mujoco.rollout`` with N threads as the raw-physics ceiling. Training speed is in ``benchmarks/bench_train.py``.
Results are printed as Markdown tables and written as JSON.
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
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import biped  # noqa: F401  (registers the environment)
from biped.envs import ENV_ID
from biped.envs.biped_walk import BipedWalkEnv
from biped.rl.vec_env import SharedMemoryVecEnv
from biped.sim.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]


def _env(**kw: Any) -> BipedWalkEnv:
    env = gym.make(ENV_ID, **kw).unwrapped
    assert isinstance(env, BipedWalkEnv)
    return env


def _actions(kind: str, steps: int, n_envs: int = 1) -> np.ndarray:
    if kind == "standing":
        return np.zeros((steps, n_envs, 6), np.float32)
    return np.random.default_rng(0).uniform(-0.3, 0.3, (steps, n_envs, 6)).astype(np.float32)


def _time_env(env: BipedWalkEnv, actions: np.ndarray, repeats: int) -> float:
    best = 0.0
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        best = max(best, len(actions) / (time.perf_counter() - t0))
    return best


def bench_single(steps: int, repeats: int) -> dict[str, Any]:
    """One env on one thread against raw MuJoCo on the same model, substeps and actuators."""
    out: dict[str, Any] = {"control_steps": steps, "repeats": repeats}
    for mode in ("position", "torque"):
        for kind in ("standing", "random"):
            if mode == "torque" and kind == "standing":
                continue  # zero PWM: the robot folds and falls, a benchmark of resets
            out[f"env_{mode}_{kind}_steps_per_s"] = _time_env(
                _env(action_mode=mode), _actions(kind, steps)[:, 0], repeats
            )

    # The controls the position-mode env wrote (one per control step, held over its substeps), replayed open loop.
    env = _env()
    fs = env.frame_skip
    env.reset(seed=0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    sim = env.sim
    assert isinstance(sim, Simulator)  # MuJoCo's own model and data
    model = sim.model
    state0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, sim.data, state0, spec)
    ctrls = []
    for a in _actions("random", steps)[:, 0]:
        env.step(a)
        ctrls.append(sim.data.ctrl.copy())
    ctrl = np.repeat(np.array(ctrls), fs, axis=0)[None]  # (1, steps * frame_skip, nu)
    data = mujoco.MjData(model)
    best_rollout = best_loop = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        mujoco.rollout.rollout(model, data, state0[None], ctrl)
        best_rollout = max(best_rollout, steps / (time.perf_counter() - t0))
        mujoco.mj_setState(model, data, state0, spec)
        t0 = time.perf_counter()
        for u in ctrl[0]:
            data.ctrl[:] = u
            mujoco.mj_step(model, data)
        best_loop = max(best_loop, steps / (time.perf_counter() - t0))
    out["rollout_control_steps_per_s"] = best_rollout
    out["mj_step_loop_control_steps_per_s"] = best_loop
    out["frame_skip"] = fs
    out["timestep_s"] = float(model.opt.timestep)
    out["env_over_rollout"] = out["env_position_random_steps_per_s"] / best_rollout
    return out


def _time_vec(venv: VecEnv, actions: np.ndarray, repeats: int) -> float:
    """Total env steps/s of a vec env (it resets finished episodes itself)."""
    best = 0.0
    venv.seed(0)
    venv.reset()
    venv.step(actions[0])  # workers warm
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        best = max(best, actions.shape[0] * actions.shape[1] / (time.perf_counter() - t0))
    return best


VEC_ENVS: dict[str, Any] = {"shm": SharedMemoryVecEnv, "subproc": SubprocVecEnv, "dummy": DummyVecEnv}


def bench_batched(steps: int, repeats: int, n_envs: int) -> dict[str, Any]:
    """N (and 2N) envs stepped together on the cores against one env, and the raw-physics ceiling."""
    out: dict[str, Any] = {"n_envs": n_envs, "control_steps_per_env": steps, "cpus": os.cpu_count()}
    one = DummyVecEnv([lambda: gym.make(ENV_ID)])
    base = out["dummy_1_env_steps_per_s"] = _time_vec(one, _actions("random", steps), repeats)
    one.close()
    for n in (n_envs, 2 * n_envs):
        for name, cls in VEC_ENVS.items():
            if name != "shm" and n != n_envs:
                continue
            venv = cls([lambda: gym.make(ENV_ID) for _ in range(n)])
            rate = out[f"{name}_{n}_env_steps_per_s"] = _time_vec(venv, _actions("random", steps // n, n), repeats)
            out[f"{name}_{n}_speedup"] = rate / base
            venv.close()

    # Raw MuJoCo: N independent standing robots, one rollout thread each.
    env = _env()
    env.reset(seed=0)
    sim = env.sim
    assert isinstance(sim, Simulator)
    model, fs = sim.model, env.frame_skip
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, sim.data, state0, spec)
    ctrl = np.repeat(sim.data.ctrl[None, None], steps * fs, axis=1)
    for threads in (1, n_envs):
        datas = [mujoco.MjData(model) for _ in range(threads)]
        best = 0.0
        with mujoco.rollout.Rollout(nthread=threads) as r:
            for _ in range(repeats):
                t0 = time.perf_counter()
                r.rollout([model] * threads, datas, np.repeat(state0[None], threads, 0), np.repeat(ctrl, threads, 0))
                best = max(best, threads * steps / (time.perf_counter() - t0))
        out[f"rollout_{threads}_thread_control_steps_per_s"] = best
    out["rollout_speedup"] = (
        out[f"rollout_{n_envs}_thread_control_steps_per_s"] / out["rollout_1_thread_control_steps_per_s"]
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env-steps", type=int, default=3000, help="control steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--envs", type=int, default=2, help="environments in the batched timing")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_env.json")
    args = parser.parse_args()

    old: dict[str, Any] = json.loads(args.out.read_text()) if args.out.is_file() else {}
    result: dict[str, Any] = {k: v for k, v in old.items() if k not in ("env", "single", "batched")}
    result["machine"] = {
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "platform": platform.platform(),
        "mujoco": mujoco.__version__,
    }
    s = result["single"] = bench_single(args.env_steps, args.repeats)
    fs, ms = s["frame_skip"], s["timestep_s"] * 1e3
    print(f"| one thread ({fs} × {ms:g} ms per control step) | control steps/s |\n|---|---|")
    for key, label in (
        ("env_position_standing_steps_per_s", "env, position mode, standing"),
        ("env_position_random_steps_per_s", "env, position mode, random actions"),
        ("env_torque_random_steps_per_s", "env, torque (PWM) mode, random actions"),
        ("rollout_control_steps_per_s", "mujoco.rollout, same model, substeps, actuators and controls"),
        ("mj_step_loop_control_steps_per_s", "Python mj_step loop, same"),
    ):
        print(f"| {label} | {s[key]:.0f} |")
    print(f"\nposition-mode env / mujoco.rollout = {s['env_over_rollout']:.2f}")
    b = result["batched"] = bench_batched(args.env_steps, args.repeats, args.envs)
    n = args.envs
    print(f"\n| batched, {b['cpus']} cores | env steps/s (all envs) | / one env |\n|---|---|---|")
    for key, label in (
        ("dummy_1_env_steps_per_s", "1 env (DummyVecEnv)"),
        (f"shm_{n}_env_steps_per_s", f"{n} envs, SharedMemoryVecEnv (parallel on the cores)"),
        (f"shm_{2 * n}_env_steps_per_s", f"{2 * n} envs, SharedMemoryVecEnv"),
        (f"subproc_{n}_env_steps_per_s", f"{n} envs, SubprocVecEnv (one process each, pipes)"),
        (f"dummy_{n}_env_steps_per_s", f"{n} envs, DummyVecEnv (one after the other)"),
        ("rollout_1_thread_control_steps_per_s", "raw MuJoCo, 1 rollout thread (standing)"),
        (f"rollout_{n}_thread_control_steps_per_s", f"raw MuJoCo, {n} rollout threads (standing)"),
    ):
        ratio = (
            b[key] / b["dummy_1_env_steps_per_s"]
            if "rollout" not in key
            else b[key] / b["rollout_1_thread_control_steps_per_s"]
        )
        print(f"| {label} | {b[key]:.0f} | {ratio:.2f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
