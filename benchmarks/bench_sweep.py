"""Does a 2-trial sweep run both trials at once? Wall time of ``biped sweep`` with one seed against the same sweep
with two seeds, side by side in one run, on a local Ray.

    .venv/bin/python benchmarks/bench_sweep.py [--config configs/ddpg_paper.yaml] [--timesteps 10000] [--repeats 5]
        [--set KEY=VALUE ...] [--out docs/data/bench_sweep.json]

Each repeat runs the 1-seed sweep and then the 2-seed sweep into fresh folders, the whole command timed (Ray's
start and stop, the workers' imports, training and evaluation included); the ratio of their medians is the figure
(target: at most 1.2 on this 2-core machine). It also reports how many cores one trial alone keeps busy (its
worker's CPU time over its wall time while it trains): above 1, two trials on two cores cannot both keep a lone
trial's pace. Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _sweep(config: Path, seeds: str, timesteps: int, sets: list[str], out: Path) -> dict[str, Any]:
    exe = Path(sys.executable).with_name("biped")
    argv = [str(exe), "sweep", str(config), "--seeds", seeds, "--set", f"timesteps={timesteps}", "--set"]
    argv += [f"eval_freq={timesteps}", "--out", str(out), "--no-progress"]
    for kv in sets:
        argv += ["--set", kv]
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:  # a bad --set is biped sweep's own one-line error (exit 2): pass it on
        lines = (done.stderr or done.stdout).strip().splitlines()
        print(lines[-1] if lines else f"biped sweep exited with {done.returncode}", file=sys.stderr)
        sys.exit(2 if done.returncode == 2 else 1)
    trials = json.loads((out / "sweep.json").read_text())["trials"]
    # each trial's own session: its wall time and the cores its Ray worker (all threads) kept busy while it trained
    runs = [json.loads((out / name / "run.json").read_text())["sessions"][-1] for name in trials]
    return {
        "command_s": round(wall, 1),
        "trial_wall_s": [r["wall_s"] for r in runs],
        "trial_cores_busy": [r["cores_busy"] for r in runs],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "ddpg_paper.yaml")
    parser.add_argument("--timesteps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "bench_sweep.json")
    args = parser.parse_args()
    runs: dict[str, list[dict[str, Any]]] = {"one": [], "two": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for key, seeds in (("one", "0"), ("two", "0-1")):
                res = _sweep(args.config, seeds, args.timesteps, args.set, Path(tmp) / f"{key}_{r}")
                runs[key].append(res)
                print(f"repeat {r}: {seeds:>3} seeds: {res['command_s']:.1f} s (trials {res['trial_wall_s']})")
    one = statistics.median(x["command_s"] for x in runs["one"])
    # how many cores one trial alone keeps busy: above 1, two trials on two cores cannot both keep its pace
    cores = statistics.median(x["trial_cores_busy"][0] for x in runs["one"])
    two = statistics.median(x["command_s"] for x in runs["two"])
    result = {
        "config": str(args.config.relative_to(ROOT) if args.config.is_relative_to(ROOT) else args.config),
        "timesteps": args.timesteps,
        "set": args.set,
        "repeats": args.repeats,
        "one_trial_command_s": one,
        "two_trial_command_s": two,
        "ratio": round(two / one, 3),
        "cores_per_trial_alone": round(cores, 2),
        "runs": runs,
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"1 trial {one:.1f} s, 2 trials {two:.1f} s: ratio {two / one:.2f} (target <= 1.2); one trial alone keeps")
    print(f"{cores:.2f} cores busy -> {args.out}")


if __name__ == "__main__":
    main()
