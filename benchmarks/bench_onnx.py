"""Single-thread latency of one actor call: the exported ONNX policy on onnxruntime against the trained policy's own
``predict`` (SBX/JAX or SB3/PyTorch), side by side in one run, on observations the policy met walking.

    .venv/bin/python benchmarks/bench_onnx.py [--models models/walk.zip models/ddpg_paper.zip] [--calls 2000]
        [--out docs/data/bench_onnx.json]

Each policy is exported to a temporary folder, both actors are warmed up (JAX compiles on its first call), then
called ``--calls`` times each on single observations, interleaved in blocks of 100 so that a noisy neighbour hits
both alike; the median and 99th percentile per call are reported, and the largest action difference.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _observations(model: Any, kwargs: dict[str, Any], n: int = 500) -> np.ndarray:
    from biped.envs import make_task_env

    env = make_task_env(kwargs)
    obs, _ = env.reset(seed=3)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, _, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
        if terminated or truncated:
            obs, _ = env.reset()
    return np.array(out, np.float32)


def bench(model_zip: Path, calls: int) -> dict[str, Any]:
    from biped.deploy.onnx_export import OnnxPolicy, export_onnx
    from biped.rl.algos import load_policy, read_model_info

    info = read_model_info(model_zip)
    model, kwargs = load_policy(model_zip)
    with tempfile.TemporaryDirectory() as tmp:
        onnx_path, _ = export_onnx(model_zip, Path(tmp) / "policy.onnx")
        onnx = OnnxPolicy(onnx_path)
        obs = _observations(model, kwargs)
        for o in obs[:20]:  # warm-up (JIT)
            model.predict(o, deterministic=True)
            onnx.predict(o)
        times: dict[str, list[float]] = {"native": [], "onnx": []}
        diff = 0.0
        for start in range(0, calls, 100):
            block = [obs[(start + i) % len(obs)] for i in range(100)]
            for name, fn in (("native", lambda o: model.predict(o, deterministic=True)[0]), ("onnx", onnx.predict)):
                for o in block:
                    t0 = time.perf_counter()
                    fn(o)
                    times[name].append(time.perf_counter() - t0)
            a = np.array([model.predict(o, deterministic=True)[0] for o in block[:5]])
            b = onnx.predict(np.array(block[:5]))[0]
            diff = max(diff, float(np.abs(a - b).max()))
    out: dict[str, Any] = {"model": str(model_zip), "algo": info.algo, "backend": info.backend, "calls": calls}
    for name, t in times.items():
        arr = np.array(t) * 1e6
        out[name] = {"median_us": round(float(np.median(arr)), 1), "p99_us": round(float(np.percentile(arr, 99)), 1)}
    out["max_abs_action_diff"] = diff
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--models", nargs="+", type=Path, default=[ROOT / "models/walk.zip", ROOT / "models/ddpg_paper.zip"]
    )
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_onnx.json")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    results = [bench(m, args.calls) for m in args.models]
    report = {
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
        "threads": 1,
        "results": results,
    }
    from biped.io import write_json

    write_json(args.out, report)
    print("| policy | native predict, median / p99 [µs] | ONNX (onnxruntime), median / p99 [µs] | max |Δa| |")
    print("|---|---|---|---|")
    for r in results:
        n, o = r["native"], r["onnx"]
        print(
            f"| {Path(r['model']).name} ({r['backend']} {r['algo']}) | {n['median_us']} / {n['p99_us']} | "
            f"{o['median_us']} / {o['p99_us']} | {r['max_abs_action_diff']:.1e} |"
        )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
