"""How should a pure policy's joint targets drive the servos? The reference gait replayed as targets, open loop, one
target per control step, in the pure walking task (``configs/walk_pure.yaml``, its training randomization on, no
pushes), three ways:

- ``held``: the reference's angles one control step ahead, held (the pure action: a position command, zero
  reference velocity). The Table II PID's D gain then brakes every motion: the joints lag the reference.
- ``held, led``: the reference's angles mid-step plus ``kd/kp`` times its velocities, held: through the P term this
  is the velocity feed-forward the spline walk gives the PID. The imitation warm start's labels
  (:meth:`biped.envs.walk_batch.BatchedCommandWalk.reference_action`).
- ``ramped``: a ramp to each target over the control step with its slope as the reference velocity (an interface the
  pure task does not use: the D gain turns target noise divided by the control step into torque).

For each, at 0, 0.23 and 0.5 m/s and with Gaussian noise of each ``--noise`` (rad) on the targets (a policy's
exploration): episodes fallen, distance walked and the worst joint RMSE against the reference.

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


def replay(env: BipedCommandWalkEnv, mode: str, speed: float, noise: float, seed: int) -> dict[str, Any]:
    """One 20-s episode of the reference replayed as targets in ``mode`` (module docstring)."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"speed": speed})
    c, sim, n = env.controller, env.sim, env.frame_skip
    g, lead, last = c.gait, env.servos.gains.kd / env.servos.gains.kp, len(c.gait.q) - 1
    x0, errors, fell, target = float(sim.com_pos()[0]), [], False, c.q_home.copy()
    for _ in range(env.max_steps):
        k_next, k_mid = min(c.rk + n, last), min(c.rk + n // 2, last)
        new = g.q[k_next] if mode != "held, led" else g.q[k_mid] + lead * g.qd[k_mid]
        new = np.clip(new + rng.normal(0.0, noise, 6), env.q_lower, env.q_upper)
        if mode == "ramped":
            ramp = target + np.arange(1, n + 1)[:, None] / n * (new - target)
            env.servos.track_each(ramp, np.tile((new - target) / env.control_dt, (n, 1)))
            c.rk += n
            fell = not env.is_healthy(sim.waist_rpy())
        else:
            _, _, fell, _, _ = env.step(((new - c.q_home) / c.bound).astype(np.float32))
        target = new
        errors.append(sim.joint_pos() - g.q[min(c.rk, last)])
        if fell:
            break
    rmse = np.sqrt(np.mean(np.square(errors), axis=0))
    return {"fell": bool(fell), "distance_m": float(sim.com_pos()[0]) - x0, "worst_rmse_rad": float(rmse.max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.01, 0.03])
    parser.add_argument("--out", type=Path, default=Path("docs/data/bench_pure_servo.json"))
    args = parser.parse_args()
    cfg = yaml.safe_load((CONFIG_DIR / "walk_pure.yaml").read_text())
    task = evaluation_task(WalkTaskConfig.model_validate(cfg["env"]["task"]), randomize=True)
    env = BipedCommandWalkEnv(task=task, episode_duration=cfg["env"]["episode_duration"])
    rows = []
    print("| targets | target noise, rad | command, m/s | fell | distance, m (mean) | worst joint RMSE, rad |")
    print("|---|---|---|---|---|---|")
    for mode in ("held", "held, led", "ramped"):
        for noise in args.noise:
            for speed in SPEEDS:
                eps = [replay(env, mode, speed, noise, seed) for seed in range(args.episodes)]
                row = {
                    "targets": mode,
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
