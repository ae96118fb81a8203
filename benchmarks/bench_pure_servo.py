"""How should a pure policy's joint targets drive the servos? The reference gait replayed as targets, open loop, one
target per control step, in the pure walking task (``configs/walk_pure.yaml``'s task, its training randomization
on, no pushes, 20-s episodes), four ways (``action.ramp``, ``action.feed_forward``):

- ``held``: the reference's angles one control step ahead, held with a zero reference velocity (a position
  command). The Table II PID's D gain then brakes every motion: the joints lag the reference.
- ``held, led``: the reference's angles mid-step plus ``kd/kp`` times its velocities, held: through the P term this
  is the velocity feed-forward the spline walk gives the PID.
- ``ramped, fed forward``: the targets move linearly to the reference's angles one step ahead over the control
  step, the ramp's slope the servos' reference velocity (``feed_forward: 1``): the D gain turns target noise
  divided by the control step into torque.
- ``ramped, led``: the same ramp with a zero reference velocity (``feed_forward: 0``), to the angles one step ahead
  led by ``kd/kp`` times their velocities: no step in the targets for the PID, the lead through the P term.

``held, led`` and ``ramped, led`` are the imitation warm start's labels for their action
(:meth:`biped.envs.walk_batch.BatchedCommandWalk.reference_action`). For each, at 0, 0.23 and 0.5 m/s and with
Gaussian noise of each ``--noise`` (rad) on the targets (a policy's exploration): episodes fallen, distance walked
and the worst joint RMSE against the reference.

    .venv/bin/python benchmarks/bench_pure_servo.py [--episodes 3] [--config configs/walk_pure.yaml]
        [--out docs/data/bench_pure_servo.json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_config import evaluation_task
from biped.errors import BipedError
from biped.io import write_json
from biped.rl.config import load_train_config

SPEEDS = (0.0, 0.23, 0.5)
EPISODE_S = 20.0
#: Each way: (action.ramp, action.feed_forward, lead the reference by kd/kp times its velocity, look-ahead in
#: control steps: 1 = the angles where the step ends, 0.5 = mid-step).
MODES: dict[str, tuple[bool, float, bool, float]] = {
    "held": (False, 1.0, False, 1.0),
    "held, led": (False, 1.0, True, 0.5),
    "ramped, fed forward": (True, 1.0, False, 1.0),
    "ramped, led": (True, 0.0, True, 1.0),
}


def replay(env: BipedCommandWalkEnv, mode: str, speed: float, noise: float, seed: int) -> dict[str, Any]:
    """One episode of the reference replayed as targets in ``mode`` (module docstring)."""
    _, _, led, ahead = MODES[mode]
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"speed": speed})
    c, sim = env.controller, env.sim
    g, last = c.gait, len(c.gait.q) - 1
    lead = env.servos.gains.kd / env.servos.gains.kp if led else 0.0
    x0, errors, fell = float(sim.com_pos()[0]), [], False
    for _ in range(env.max_steps):
        k = min(c.rk + round(ahead * env.frame_skip), last)
        new = np.clip(g.q[k] + lead * g.qd[k] + rng.normal(0.0, noise, 6), env.q_lower, env.q_upper)
        _, _, fell, _, _ = env.step(((new - c.q_home) / c.bound).astype(np.float32))
        errors.append(sim.joint_pos() - g.q[min(c.rk, last)])
        if fell:
            break
    rmse = np.sqrt(np.mean(np.square(errors), axis=0))
    return {"fell": bool(fell), "distance_m": float(sim.com_pos()[0]) - x0, "worst_rmse_rad": float(rmse.max())}


def _bad_config(config: Path, problem: str) -> NoReturn:
    print(f"bench_pure_servo.py: error: --config {config}: {problem}", file=sys.stderr)
    sys.exit(2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.01, 0.03])
    parser.add_argument("--config", type=Path, default=Path("configs/walk_pure.yaml"), help="a pure-task config")
    parser.add_argument("--out", type=Path, default=Path("docs/data/bench_pure_servo.json"))
    args = parser.parse_args()
    try:
        pure = load_train_config(args.config).env.task
    except BipedError as err:
        _bad_config(args.config, str(err))
    if pure is None or pure.action.mode != "pure":
        _bad_config(args.config, "not a pure walking task")
    task = evaluation_task(pure, randomize=True)
    rows = []
    print("| targets | target noise, rad | command, m/s | fell | distance, m (mean) | worst joint RMSE, rad |")
    print("|---|---|---|---|---|---|")
    for mode, (ramp, feed_forward, _, _) in MODES.items():
        action = task.action.model_copy(update={"ramp": ramp, "feed_forward": feed_forward})
        env = BipedCommandWalkEnv(task=task.model_copy(update={"action": action}), episode_duration=EPISODE_S)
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
    write_json(args.out, {"config": str(args.config), "randomized": True, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
