"""The walking task's training target: from scratch, ``biped train --config configs/walk.yaml`` for each seed, timed,
then each run's best model evaluated against the targets of docs/RESULTS.md ("The shipped walking policy").

    .venv/bin/python benchmarks/bench_walk.py [--seeds 0 1 2] [--config configs/walk.yaml] [--runs runs]
        [--episodes 50] [--push-episodes 200] [--jobs 1] [--leg-scale S] [--eval-seed 2000000]
        [--push-seed 5000000] [--out docs/data/walk_training.json]

A seed whose run folder (``RUNS/walk_s<seed>``, or ``--prefix``) already holds a finished run is not trained again
(delete the folder to retrain). Training runs alone, one seed after the other, in a child process: the wall time is
the run's own (``run.json``). Each run is evaluated on its robot, unrandomized, with friction U(0.5, 1.0) at the
commands 0.23, 0.5 and 0 m/s (``--episodes`` each, seeds from ``biped eval``'s 2,000,000, or ``--eval-seed``) and at
0.23 m/s with one 2-N·s push (``--push-episodes``, seeds from 5,000,000, or ``--push-seed``: other fresh seeds, to
confirm a recipe chosen on the default ones); the spline walk alone (the zero residual) at 0.23 m/s gives
the cost of transport to compare with. ``--leg-scale S`` trains and evaluates on another robot, ``configs/robot.yaml``
with thighs and shanks S times as long (written to ``RUNS/legs_S.yaml``, run folders ``RUNS/walk_legsS_s<seed>``),
and evaluates its zero residual at 0.5 and 0 m/s too. The model evaluated is the run's best on its own evaluation
seeds (1,000,000 on, ``eval_seed``), which none of these figures uses. Writes JSON with the machine description and
prints a Markdown table; ``biped curve --wall-time`` draws the runs' evaluations.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from biped.gait.params import load_gait
from biped.io import write_json
from biped.paths import MODELS_DIR

ROOT = Path(__file__).resolve().parents[1]
PUSH_NS = 2.0
DEFAULT_PREFIX = "walk_s"
LEG_SCALE = (0.7, 1.3)  # --leg-scale: thighs and shanks this many times configs/robot.yaml's
PUSH_SEED = 5_000_000  # fresh push seeds: neither training (its own generators) nor selection (1,000,000 on) uses them
FRESH_SEEDS = (2_000_000, 2**31 - 10_000)  # --eval-seed, --push-seed: above the validation's 1,000,000 on


def train(config: Path, seed: int, out: Path, robot: Path | None = None) -> float | None:
    """Train one seed (on ``robot``'s file, else the config's); the command's whole wall time (start-up included),
    s, or None for a run kept."""
    run = out / "run.json"
    if run.is_file() and json.loads(run.read_text()).get("status") == "finished":
        print(f"{out}: finished run kept", flush=True)
        return None
    if out.exists():
        raise SystemExit(f"{out} holds an unfinished run: resume it (biped train --resume) or delete it")
    biped = str(Path(sys.executable).parent / "biped")
    cmd = [biped, "train", "--config", str(config), "--seed", str(seed), "--out", str(out)]
    if robot is not None:
        cmd += ["--robot", str(robot)]
    t0 = time.time()
    subprocess.run([*cmd, "--no-progress"], check=True, cwd=ROOT)
    return time.time() - t0


def evaluate_set(
    model: Path, speed: float, push: float | None, episodes: int, spline: bool, seed: int
) -> tuple[dict[str, Any], float]:
    """One evaluation set of :func:`evaluate_run` (its own process with ``--jobs``), episode i from ``seed`` + i: the
    row and its wall time, s."""
    from biped.rl.evaluate import evaluate

    t0 = time.time()
    summary, _, _ = evaluate(
        model,
        episodes=episodes,
        seed=seed,
        film_first=False,
        speed=speed,
        push=push,
        spline_only=spline,
    )
    g = summary["gait"]
    stride = g.get("stride_length_m") or {}
    row = {
        "episodes": episodes,
        "command_mps": speed,
        "fall_rate": summary["fall_rate"],
        "walking_speed_mps": g.get("walking_speed_mps"),
        "stride_mean_m": stride.get("mean"),
        "stride_std_m": stride.get("std"),
        "cost_of_transport": g.get("cost_of_transport"),
    }
    return row, time.time() - t0


def evaluate_run(
    out: Path,
    episodes: int,
    push_episodes: int,
    jobs: int = 1,
    spline_speeds: tuple[float, ...] = (),
    *,
    seeds: tuple[int, int],
) -> dict[str, Any]:
    """The run's best model on the five sets, ``jobs`` of them at a time (each in its own process), on the robot it
    was trained on; ``spline_speeds``: the zero residual at these commands too (sets ``spline_<v>``); ``seeds``: the
    first seed of the nominal sets and of the push set."""
    from biped.rl.compare import env_kwargs_task
    from biped.rl.train import best_model_in

    model = best_model_in(out)
    v0 = load_gait().speed
    res: dict[str, Any] = {"model": str(model)}
    # the spline walk under the same conditions: the model's own zero residual, or, for a pure policy (no spline
    # under it), the shipped hybrid policy's
    spline_model = model if env_kwargs_task(model).action.mode == "residual" else MODELS_DIR / "walk.zip"
    nominal, pushed = seeds
    sets = {  # the biggest first, so that two jobs share the work evenly
        "push_2": (model, v0, PUSH_NS, push_episodes, False, pushed),
        "speed_0.23": (model, v0, None, episodes, False, nominal),
        "speed_0.5": (model, 0.5, None, episodes, False, nominal),
        "speed_0": (model, 0.0, None, episodes, False, nominal),
        "spline_0.23": (spline_model, v0, None, episodes, True, nominal),
        **{f"spline_{v:g}": (spline_model, v, None, episodes, True, nominal) for v in spline_speeds},
    }
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {name: pool.submit(evaluate_set, *args) for name, args in sets.items()}
        first = ("speed_0.23", "speed_0.5", "speed_0", "push_2")
        for name in (*first, *(n for n in sets if n not in first)):
            res[name], wall = futures[name].result()
            print(f"{out.name} {name} ({wall:.0f} s): {res[name]}", flush=True)
    return res


def main() -> None:
    from biped.rl.evaluate import EVAL_SEED

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "walk.yaml")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs")
    parser.add_argument("--prefix", default=DEFAULT_PREFIX)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--push-episodes", type=int, default=200)
    parser.add_argument("--jobs", type=int, default=1, help="evaluation sets run at once, each in its own process")
    parser.add_argument(
        "--leg-scale",
        type=float,
        help=f"thighs and shanks this many times configs/robot.yaml's ({LEG_SCALE[0]} to {LEG_SCALE[1]}); "
        "the zero residual is then also evaluated at 0.5 and 0 m/s",
    )
    parser.add_argument("--eval-seed", type=int, default=EVAL_SEED, help="first seed of the nominal sets")
    parser.add_argument("--push-seed", type=int, default=PUSH_SEED, help="first seed of the push set")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "walk_training.json")
    args = parser.parse_args()
    if not 1 <= args.jobs <= 5:
        print(f"bench_walk.py: error: --jobs = {args.jobs}: 1 to 5 (the evaluation sets)", file=sys.stderr)
        sys.exit(2)
    for flag, value in (("--eval-seed", args.eval_seed), ("--push-seed", args.push_seed)):
        if not FRESH_SEEDS[0] <= value <= FRESH_SEEDS[1]:
            print(
                f"bench_walk.py: error: {flag} = {value}: {FRESH_SEEDS[0]:,} to {FRESH_SEEDS[1]:,} (below are the "
                "validation's seeds)",
                file=sys.stderr,
            )
            sys.exit(2)
    robot, prefix = None, args.prefix
    spline_speeds: tuple[float, ...] = ()
    if args.leg_scale is not None:
        if not LEG_SCALE[0] <= args.leg_scale <= LEG_SCALE[1]:
            print(
                f"bench_walk.py: error: --leg-scale = {args.leg_scale}: {LEG_SCALE[0]} to {LEG_SCALE[1]}",
                file=sys.stderr,
            )
            sys.exit(2)
        robot = scaled_robot(args.leg_scale, args.runs)
        prefix = f"walk_legs{args.leg_scale:g}_s" if args.prefix == DEFAULT_PREFIX else args.prefix
        spline_speeds = (0.5, 0.0)
    rows = []
    for seed in args.seeds:
        out = args.runs / f"{prefix}{seed}"
        command_s = train(args.config, seed, out, robot)
        run = json.loads((out / "run.json").read_text())
        row = {
            "seed": seed,
            "run": str(out),
            "wall_s": run.get("wall_s_total"),
            "command_wall_s": command_s,
            "timesteps": run.get("timesteps"),
        }
        seeds = (args.eval_seed, args.push_seed)
        row.update(evaluate_run(out, args.episodes, args.push_episodes, args.jobs, spline_speeds, seeds=seeds))
        rows.append(row)
        head = {
            "machine": _machine(),
            "config": str(args.config),
            "robot": None if robot is None else str(robot),
            "eval_seed": args.eval_seed,
            "push_seed": args.push_seed,
        }
        write_json(args.out, {**head, "leg_scale": args.leg_scale, "runs": rows})
    print(
        "| seed | steps | wall, min | falls (0.23, 0.5, 0) | speed 0.23 | stride 0.23 | speed 0.5 | speed 0 "
        "| CoT 0.23 (spline) | pushes survived |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        a, b, c, p, s = r["speed_0.23"], r["speed_0.5"], r["speed_0"], r["push_2"], r["spline_0.23"]
        falls = "/".join(str(round(x["fall_rate"] * x["episodes"])) for x in (a, b, c))
        print(
            f"| {r['seed']} | {r['timesteps']} | {r['wall_s'] / 60:.1f} | {falls} | {_f(a['walking_speed_mps'])} | "
            f"{_f(a['stride_mean_m'])} ± {_f(a['stride_std_m'])} | {_f(b['walking_speed_mps'])} | "
            f"{_f(c['walking_speed_mps'])} | {_f(a['cost_of_transport'])} ({_f(s['cost_of_transport'])}) | "
            f"{round((1 - p['fall_rate']) * p['episodes'])} of {p['episodes']} |"
        )
    for r in rows if spline_speeds else []:
        zero = ", ".join(
            f"{n[7:]} m/s {round(r[n]['fall_rate'] * r[n]['episodes'])} of {r[n]['episodes']}"
            for n in ("spline_0.23", "spline_0.5", "spline_0")
        )
        print(f"seed {r['seed']}: the zero residual fell at {zero}")
    print(f"wrote {args.out}")


def scaled_robot(scale: float, runs: Path) -> Path:
    """``configs/robot.yaml`` with thighs and shanks ``scale`` times as long, written to ``runs/legs_<scale>.yaml``."""
    import yaml

    from biped.io import atomic_write_text
    from biped.robot.config import load_robot

    path = runs / f"legs_{scale:g}.yaml"
    runs.mkdir(parents=True, exist_ok=True)
    robot = load_robot().with_legs_scaled(scale).model_dump(mode="json")
    atomic_write_text(path, yaml.safe_dump(robot, sort_keys=False))
    return path


def _f(value: float | None) -> str:
    """A figure of the table, or a dash where the evaluation has none (no step taken: no stride, no speed)."""
    return "-" if value is None else f"{value:.3f}"


def _machine() -> dict[str, Any]:
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "processor": platform.processor()}


if __name__ == "__main__":
    main()
