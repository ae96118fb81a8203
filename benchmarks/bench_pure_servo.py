"""How should a pure policy's joint targets reach the servos? The reference gait replayed as targets, open loop, one
target per control step, in the pure walking task (``configs/walk_pure.yaml``, its training randomization on):

- ``held``: each target held for the control step with a zero reference velocity (a plain position command);
- ``ramped``: the pure action's servo references, a ramp to each target with its slope as the reference velocity
  (:meth:`biped.control.hybrid.HybridController.targets`), the interface the pure task uses.

For each, at 0, 0.23 and 0.5 m/s and with Gaussian noise of each ``--noise`` on the action (a policy's exploration):
episodes fallen, distance walked and the worst joint RMSE against the reference.

    .venv/bin/python benchmarks/bench_pure_servo.py [--episodes 3] [--out docs/data/bench_pure_servo.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_config import WalkTaskConfig, evaluation_task
from biped.io import write_json
from biped.paths import CONFIG_DIR

SPEEDS = (0.0, 0.23, 0.5)


def replay(env: BipedCommandWalkEnv, ramped: bool, speed: float, noise: float, seed: int) -> dict[str, Any]:
    """One episode of the reference replayed as pure targets; the env's own step for ``ramped``, else the same
    targets held with a zero reference velocity through the env's servos."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"speed": speed})
    c, sim, n = env.controller, env.sim, env.frame_skip
    x0, errors, fell = float(sim.com_pos()[0]), [], False
    for _ in range(env.max_steps):
        k = min(c.rk + n, len(c.gait.q) - 1)
        a = np.clip((c.gait.q[k] - c.q_home) / c.bound + rng.normal(0.0, noise, 6), -1.0, 1.0)
        if ramped:
            _, _, fell, _, _ = env.step(a.astype(np.float32))
        else:
            target = c.action_offset(a)
            env.servos.track_each(np.tile(target, (n, 1)), np.zeros((n, 6)))
            c.rk += n
            fell = not env.is_healthy(sim.waist_rpy())
        errors.append(sim.joint_pos() - c.gait.q[min(c.rk, len(c.gait.q) - 1)])
        if fell:
            break
    rmse = np.sqrt(np.mean(np.square(errors), axis=0))
    return {"fell": bool(fell), "distance_m": float(sim.com_pos()[0]) - x0, "worst_rmse_rad": float(rmse.max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.01, 0.02])
    parser.add_argument("--out", type=Path, default=Path("docs/data/bench_pure_servo.json"))
    args = parser.parse_args()
    cfg = yaml.safe_load((CONFIG_DIR / "walk_pure.yaml").read_text())
    task = evaluation_task(WalkTaskConfig.model_validate(cfg["env"]["task"]), randomize=True)
    env = BipedCommandWalkEnv(task=task, episode_duration=cfg["env"]["episode_duration"])
    rows = []
    print("| targets | action noise | command, m/s | fell | distance, m (mean) | worst joint RMSE, rad |")
    print("|---|---|---|---|---|---|")
    for ramped in (False, True):
        for noise in args.noise:
            for speed in SPEEDS:
                eps = [replay(env, ramped, speed, noise, seed) for seed in range(args.episodes)]
                row = {
                    "targets": "ramped" if ramped else "held",
                    "noise": noise,
                    "command_mps": speed,
                    "fell": sum(e["fell"] for e in eps),
                    "episodes": args.episodes,
                    "distance_m": float(np.mean([e["distance_m"] for e in eps])),
                    "worst_rmse_rad": float(np.mean([e["worst_rmse_rad"] for e in eps])),
                }
                rows.append(row)
                print(
                    f"| {row['targets']} | {noise} | {speed} | {row['fell']} of {args.episodes} | "
                    f"{row['distance_m']:.2f} | {row['worst_rmse_rad']:.3f} |",
                    flush=True,
                )
    write_json(args.out, {"config": "configs/walk_pure.yaml", "randomized": True, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
