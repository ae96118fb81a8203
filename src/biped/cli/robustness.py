"""``biped robustness``: every controller on the fixed, seeded grid of conditions; table, heat map, breaking levels."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped.cli.common import bounded_float, int_in_range, positive_int
from biped.errors import ConfigError
from biped.paths import MODELS_DIR

SPLINE = "spline"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robustness",
        help="score controllers on pushes, slopes, stairs, rough floor, low friction, payload, weak motors",
        description="Run every controller on one fixed, seeded grid of conditions (one process per core) and write "
        "robustness.csv, robustness.json, robustness.md and robustness.png into --out.",
    )
    p.add_argument(
        "--controller",
        action="append",
        metavar="spline|MODEL|RUN",
        help="'spline' (the spline + PID walk alone), a policy zip (named after its file) or a run folder (its best "
        "model, named after the folder); repeatable (default: spline and every shipped policy in models/)",
    )
    p.add_argument("--episodes", type=positive_int("--episodes"), default=6, metavar="N", help="per cell")
    p.add_argument("--families", metavar="A,B", help="only these families (default: all)")
    p.add_argument("--duration", type=bounded_float("--duration", 0.0, 120.0), default=20.0, metavar="S")
    p.add_argument("--seed", type=int_in_range("--seed", 0), default=0, metavar="S")
    p.add_argument(
        "--workers", type=int_in_range("--workers", 1, 64), default=None, metavar="N", help="default: one per core"
    )
    p.add_argument("--out", type=Path, default=Path("runs/robustness"), metavar="DIR")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(handler=_robustness)


def _controllers(given: list[str] | None) -> list[str]:
    from biped.rl.algos import read_model_info
    from biped.robustness.runner import controller_name, policy_file

    chosen = given or [SPLINE, *sorted(str(p) for p in MODELS_DIR.glob("*.zip"))]
    for c in chosen:
        if c != SPLINE:
            read_model_info(policy_file(c))  # a clear one-line error for a missing or foreign file, before any work
    if len(set(chosen)) != len(chosen):
        raise ConfigError("--controller: each controller once")
    names = [controller_name(c) for c in chosen]
    for name in names:
        if names.count(name) > 1:
            raise ConfigError(
                f"--controller: two controllers would be named {name!r} (a run folder is named after itself, a zip "
                "after its file): rename one"
            )
    return chosen


def _robustness(args: argparse.Namespace) -> int:
    import os
    import platform
    import sys
    import time

    from biped.io import atomic_write_text, write_json
    from biped.robustness.conditions import grid
    from biped.robustness.report import markdown, plot_heatmap, write_csv
    from biped.robustness.runner import Task, controller_name, policy_file, run_grid, summarize_cell

    controllers = _controllers(args.controller)
    conditions = grid(args.families.split(",") if args.families else None)
    # a cell is seeded by its index in the whole grid, so a subset of families plays the same episodes as the suite
    cell_of = {cond.label: i for i, cond in enumerate(grid())}
    tasks = [
        Task(c, cond, cell_of[cond.label], args.episodes, args.seed, args.duration)
        for c in controllers
        for cond in conditions
    ]
    workers = args.workers or os.cpu_count() or 1
    t0 = time.time()
    results: dict[tuple[str, int], list] = {}
    from tqdm import tqdm

    with tqdm(total=len(tasks), desc="cells", unit="cell", file=sys.stderr, disable=args.no_progress) as bar:
        for task, episodes in run_grid(tasks, workers, progress=bar.update):
            results[(task.controller, task.cell)] = episodes
    wall = time.time() - t0
    names = [controller_name(c) for c in controllers]
    cells = []
    for c, name in zip(controllers, names, strict=True):
        for cond in conditions:
            eps = results[(c, cell_of[cond.label])]
            cells.append(
                {
                    "controller": name,
                    "family": cond.family,
                    "level": cond.level,
                    "unit": cond.unit.strip(),
                    "condition": cond.label,
                    **summarize_cell(eps),
                    "per_episode": eps,
                }
            )
    setup = {
        "controllers": {n: c if c == SPLINE else str(policy_file(c)) for n, c in zip(names, controllers, strict=True)},
        "episodes": args.episodes,
        "duration_s": args.duration,
        "seed": args.seed,
        "workers": workers,
        "wall_s": round(wall, 1),
        "machine": f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}",
        "command": " ".join(["biped", *sys.argv[1:]]),
    }
    out: Path = args.out
    table = markdown(cells, names, setup)
    written = [
        write_csv(cells, out / "robustness.csv"),
        write_json(out / "robustness.json", {"setup": setup, "cells": cells}),
        atomic_write_text(out / "robustness.md", table),
        plot_heatmap(cells, names, out / "robustness.png"),
    ]
    print(table, end="")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
