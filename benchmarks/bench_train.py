"""Training speed: environment steps per second while learning, for each algorithm x backend x envs x update setting.

    .venv/bin/python benchmarks/bench_train.py [--steps 1500] [--warmup 300] [--out docs/data/bench_train.json]

Each setting trains its algorithm with its default config's hyperparameters (configs/<algo>.yaml: 256-128 nets,
DDPG batch 64, TD3/SAC batch 256) on ``biped/BipedWalk-v0``: ``learning_starts`` random steps fill the buffer,
``--warmup`` learning steps compile SBX's JAX functions, then ``--steps`` learning steps are timed in 4 chunks, and
the best chunk is reported (others sharing the machine only slow chunks down; the JSON has the mean too). ``utd 1/1`` is
one gradient step per transition (train_freq = gradient_steps = 1), ``8/8`` the same ratio in blocks of 8
(train_freq = gradient_steps = 8); with N envs both count transitions (see ``biped.rl.algos.vec_train_freq``).
Two side measurements pick the defaults: random-action env steps/s of ``DummyVecEnv`` against ``SubprocVecEnv``,
and SBX with XLA's default threading against one thread (two child processes, as XLA reads its flags once).
PyTorch runs on one thread. Results: a Markdown table on stdout and JSON with the machine description.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from biped.rl.algos import XLA_ONE_THREAD, make_model, make_vec_env, seed_everything
from biped.rl.config import ALGOS, BACKENDS, ON_POLICY, TrainConfig, config_for

ROOT = Path(__file__).resolve().parents[1]
UTDS: dict[str, tuple[int, int]] = {"1/1": (1, 1), "8/8": (8, 8)}
#: The off-policy algorithms of the paper's task (PPO, the walking task's, is measured by bench_walk.py).
OFF_POLICY = tuple(a for a in ALGOS if a not in ON_POLICY)


def setting_config(algo: str, backend: str, n_envs: int, utd: str, learning_starts: int) -> TrainConfig:
    cfg = config_for(algo, None, backend=backend, n_envs=n_envs)
    train_freq, gradient_steps = UTDS[utd]
    hyper = cfg.hyper.model_copy(
        update={"learning_starts": learning_starts, "train_freq": train_freq, "gradient_steps": gradient_steps}
    )
    return cfg.model_copy(update={"hyper": hyper})


def bench_setting(
    algo: str, backend: str, n_envs: int, utd: str, steps: int, warmup: int, learning_starts: int, chunks: int = 4
) -> dict[str, Any]:
    """Env steps/s (transitions, all envs together) while learning, after the buffer is filled and JAX compiled:
    the best of ``chunks`` timings of ``steps / chunks`` steps each (and the mean over all)."""
    cfg = setting_config(algo, backend, n_envs, utd, learning_starts)
    seed_everything(0, 1)
    env = make_vec_env(cfg.env.env_kwargs(), n_envs, seed=0)
    model = make_model(cfg, env, tensorboard_log=None)
    model.learn(learning_starts + warmup)
    rates, total, wall = [], 0, 0.0
    for _ in range(chunks):  # the best chunk: other users of a shared machine only ever slow a chunk down
        before, t0 = model.num_timesteps, time.perf_counter()
        model.learn(steps // chunks, reset_num_timesteps=False)
        dt, n = time.perf_counter() - t0, model.num_timesteps - before  # n may exceed steps // chunks by < n_envs
        rates.append(n / dt)
        total, wall = total + n, wall + dt
    env.close()
    return {
        "algo": algo,
        "backend": backend,
        "n_envs": n_envs,
        "utd": utd,
        "batch_size": cfg.hyper.batch_size,
        "net_arch": cfg.hyper.net_arch,
        "steps": total,
        "steps_per_s": max(rates),
        "mean_steps_per_s": total / wall,
    }


def bench_vec(n_envs_list: list[int], steps: int) -> list[dict[str, Any]]:
    """Random-action transitions/s of the env in DummyVecEnv (this process) and SubprocVecEnv (one process each)."""
    cfg = config_for("ddpg", None)
    rows = []
    for n in n_envs_list:
        for kind in ("dummy", "subproc", "shm"):
            env = make_vec_env(cfg.env.env_kwargs(), n, seed=0, kind=kind)
            rng = np.random.default_rng(0)
            env.reset()
            t0 = time.perf_counter()
            for _ in range(steps // n):
                env.step(rng.uniform(-1, 1, (n, *env.action_space.shape)).astype(np.float32))  # type: ignore[misc]
            rate = (steps // n) * n / (time.perf_counter() - t0)
            env.close()
            rows.append({"n_envs": n, "vec_env": kind, "steps_per_s": rate})
    return rows


def bench_xla(steps: int, warmup: int, learning_starts: int) -> dict[str, list[dict[str, Any]]]:
    """The SBX settings (1 env, 1/1) in two child processes run one after the other, one with XLA on one thread and
    one with XLA's default threading (XLA reads its flags once, when JAX starts)."""
    out = {}
    for name, flags in (("one_thread", XLA_ONE_THREAD), ("default", "")):  # "" is set, so seed_everything keeps it
        args = [sys.executable, __file__, "--child", f"--steps={steps}", f"--warmup={warmup}"]
        args.append(f"--learning-starts={learning_starts}")
        env = {**os.environ, "XLA_FLAGS": flags}
        text = subprocess.run(args, env=env, check=True, capture_output=True, text=True).stdout
        out[name] = json.loads(text.strip().splitlines()[-1])
    return out


def _machine() -> dict[str, Any]:
    import jax
    import sbx
    import stable_baselines3

    return {
        "cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "stable_baselines3": stable_baselines3.__version__,
        "sbx": sbx.__version__,
        "jax": jax.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500, help="timed learning steps per setting")
    parser.add_argument("--warmup", type=int, default=300, help="untimed learning steps first (JAX compiles)")
    parser.add_argument("--learning-starts", type=int, default=1000, help="random steps filling the buffer first")
    parser.add_argument("--algos", nargs="+", choices=OFF_POLICY, default=list(OFF_POLICY))
    parser.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    parser.add_argument("--envs", nargs="+", type=int, default=[1, 2], help="n_envs values")
    parser.add_argument("--utds", nargs="+", choices=list(UTDS), default=list(UTDS))
    parser.add_argument("--vec-steps", type=int, default=2000, help="transitions per DummyVecEnv/SubprocVecEnv timing")
    parser.add_argument("--no-side", action="store_true", help="skip the vec-env and XLA-threads measurements")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_train.json")
    args = parser.parse_args()
    seed_everything(0, 1)  # one PyTorch thread; one XLA thread unless XLA_FLAGS is set (before JAX is imported)

    if args.child:  # SBX, one env, 1/1, with the XLA_FLAGS it was given: JSON rows on the last stdout line
        rows = [bench_setting(a, "sbx", 1, "1/1", args.steps, args.warmup, args.learning_starts) for a in OFF_POLICY]
        print(json.dumps(rows))
        return

    result: dict[str, Any] = {"machine": _machine(), "steps": args.steps, "warmup": args.warmup}
    result["learning_starts"] = args.learning_starts
    rows = []
    for n in args.envs:
        for utd in args.utds:
            for algo in args.algos:
                for backend in args.backends:
                    rows.append(bench_setting(algo, backend, n, utd, args.steps, args.warmup, args.learning_starts))
                    r = rows[-1]
                    print(f"  {algo} {backend} envs={n} utd={utd}: {r['steps_per_s']:.0f} steps/s", file=sys.stderr)
    result["train"] = rows

    print("| algorithm | batch | envs | updates/transitions | SB3 (PyTorch) steps/s | SBX (JAX) steps/s |")
    print("|---|---|---|---|---|---|")
    by = {(r["algo"], r["backend"], r["n_envs"], r["utd"]): r for r in rows}
    for n in args.envs:
        for utd in args.utds:
            for algo in args.algos:
                cells = [
                    f"{by[(algo, b, n, utd)]['steps_per_s']:.0f}" if (algo, b, n, utd) in by else "-" for b in BACKENDS
                ]
                batch = config_for(algo, None).hyper.batch_size
                print(f"| {algo} | {batch} | {n} | {utd} | {cells[0]} | {cells[1]} |")

    if not args.no_side:
        result["vec_env"] = bench_vec(sorted({1, 2, *args.envs}), args.vec_steps)
        print(
            "\n| envs | DummyVecEnv steps/s | SubprocVecEnv steps/s | SharedMemoryVecEnv steps/s |"
            "  (random actions, no learning)\n|---|---|---|---|"
        )
        vec = {(r["n_envs"], r["vec_env"]): r["steps_per_s"] for r in result["vec_env"]}
        for n in sorted({r["n_envs"] for r in result["vec_env"]}):
            print(f"| {n} | {vec[(n, 'dummy')]:.0f} | {vec[(n, 'subproc')]:.0f} | {vec[(n, 'shm')]:.0f} |")
        if "sbx" in args.backends:
            xla = result["xla_threads"] = bench_xla(args.steps, args.warmup, args.learning_starts)
            print("\n| SBX, 1 env, 1/1 | XLA one thread steps/s | XLA default threads steps/s |\n|---|---|---|")
            for one, default in zip(xla["one_thread"], xla["default"], strict=True):
                print(f"| {one['algo']} | {one['steps_per_s']:.0f} | {default['steps_per_s']:.0f} |")

    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
