"""Sim-to-sim: the spline + PID walk and each shipped policy on MuJoCo and on PyBullet, side by side in one run.

    .venv/bin/python benchmarks/bench_sim2sim.py [--duration 20] [--episodes 10] [--models models/walk.zip
        models/ddpg_paper.zip] [--out docs/data/sim2sim.json]

The spline walk runs ``--duration`` s on each engine (``biped walk --engine E``); each policy runs ``--episodes``
evaluation episodes on each engine with the same seeds (``biped eval MODEL --engine E [--speed V]``: friction drawn
per episode from the policy's range, a walking-task policy at 0, the spline gait's 0.23 and 0.5 m/s, and its
zero residual there too (``--spline-only``: the spline + PID walk alone under the same conditions), no other
randomization). Tracking RMSE, distance,
stride, touchdowns, falls, cost of transport and the largest torque are written to ``--out`` and printed as a
Markdown table (docs/sim2sim.md).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ENGINES = ("mujoco", "pybullet")


def _walk(engine: str, duration: float) -> dict[str, Any]:
    from biped.control.pid import load_gains
    from biped.eval.metrics import touchdowns
    from biped.eval.walk import run_walk
    from biped.gait.params import load_gait
    from biped.robot.config import load_robot

    t0 = time.perf_counter()
    r = run_walk(load_robot(), load_gait(), load_gains(), duration=duration, record_video=False, engine=engine)
    wall = time.perf_counter() - t0
    m = r.metrics
    return {
        "fell": m["fell"],
        "fall_time_s": m["fall_time_s"],
        "worst_rmse_rad": max(m["rmse_rad"].values()),
        "rmse_rad": m["rmse_rad"],
        "distance_m": m["distance_m"],
        "stride_m": m["stride_length_m"],
        "touchdowns": [len(t) for t in touchdowns(r.trajectory)],
        "cost_of_transport": m["cost_of_transport"],
        "peak_torque_nm": max(m["peak_torque_nm"].values()),
        "peak_joint_speed_rad_s": max(m["peak_joint_speed_rad_s"].values()),
        "torque_speed_excess_nm": m["torque_speed_excess_nm"],
        "physics_rate_hz": m["setup"]["physics_rate_hz"],
        "wall_s": wall,
    }


def _policy(model: Path, engine: str, episodes: int, speed: float | None, spline_only: bool) -> dict[str, Any]:
    from biped.rl.evaluate import evaluate

    t0 = time.perf_counter()
    summary, eps, _ = evaluate(
        model, episodes=episodes, film_first=False, engine=engine, speed=speed, spline_only=spline_only
    )
    wall = time.perf_counter() - t0
    gait = summary["gait"]
    out = {
        "episodes": episodes,
        "fall_rate": summary["fall_rate"],
        "mean_episode_length_s": summary["mean_episode_length_s"],
        "mean_distance_m": float(np.mean([e.metrics["distance_m"] for e in eps])),
        "mean_speed_mps": gait.get("mean_speed_mps"),
        "stride_m": gait.get("stride_length_m", {}).get("mean"),
        "wall_s": wall,
    }
    if "walking_speed_mps" in gait:
        out["walking_speed_mps"] = gait["walking_speed_mps"]
        out["command_mps"] = gait["command_mps"]
    return out


def _speeds(model: Path) -> list[float | None]:
    """The commands a walking-task policy is checked at (standing, the spline gait's, the fastest); the paper's
    policy has none."""
    from biped.gait.params import load_gait
    from biped.rl.evaluate import load_actor

    _, kwargs = load_actor(model)
    return [0.0, round(load_gait().speed, 4), 0.5] if "task" in kwargs else [None]


def _label(engine: str, speed: float | None, spline_only: bool) -> str:
    label = engine if speed is None else f"{engine} at {speed:g} m/s"
    return f"{label}, spline alone" if spline_only else label


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument(
        "--models", type=Path, nargs="*", default=[ROOT / "models/walk.zip", ROOT / "models/ddpg_paper.zip"]
    )
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "sim2sim.json")
    args = parser.parse_args()
    import pybullet  # noqa: F401  (fail here, not halfway)

    report: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
        "command": "benchmarks/bench_sim2sim.py "
        + " ".join([f"--duration {args.duration:g}", f"--episodes {args.episodes}"]),
        "spline_walk": {e: _walk(e, args.duration) for e in ENGINES},
        "policies": {str(m.relative_to(ROOT) if m.is_relative_to(ROOT) else m): {} for m in args.models},
    }
    for model, key in zip(args.models, report["policies"], strict=True):
        speeds = _speeds(model)
        runs = [(v, alone) for v in speeds for alone in ((False, True) if v is not None else (False,))]
        report["policies"][key] = {
            _label(e, v, alone): _policy(model, e, args.episodes, v, alone) for v, alone in runs for e in ENGINES
        }
    from biped.io import write_json

    write_json(args.out, report)

    def num(v: Any, fmt: str = ".3f") -> str:
        return "-" if v is None else format(v, fmt)

    w = report["spline_walk"]
    head = "fell | worst RMSE rad | distance m | stride m | touchdowns L/R | CoT | peak torque N·m"
    print(f"| spline + PID, {args.duration:g} s | {head} |")
    print("|---|---|---|---|---|---|---|---|")
    for e in ENGINES:
        r = w[e]
        fell = f"at {r['fall_time_s']:.2f} s" if r["fell"] else "no"
        print(
            f"| {e} ({r['physics_rate_hz']} Hz) | {fell} | "
            f"{r['worst_rmse_rad']:.4f} | {r['distance_m']:.3f} | {num(r['stride_m']['mean'])} ± "
            f"{num(r['stride_m']['std'])} | {r['touchdowns'][0]}/{r['touchdowns'][1]} | "
            f"{num(r['cost_of_transport'])} | {r['peak_torque_nm']:.2f} |"
        )
    print()
    print(f"| policy ({args.episodes} episodes) | engine | fall rate | episode s | distance m | speed m/s | stride m |")
    print("|---|---|---|---|---|---|---|")
    for key, per in report["policies"].items():
        for e, r in per.items():
            speed = r.get("walking_speed_mps", r["mean_speed_mps"])
            print(
                f"| {key} | {e} | {r['fall_rate']:.2f} | {r['mean_episode_length_s']:.1f} | "
                f"{r['mean_distance_m']:.2f} | {num(speed)} | {num(r['stride_m'])} |"
            )
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
