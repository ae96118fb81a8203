"""``biped sweep``: train one config over seeds and a grid on Ray; ``biped sweep-report``: curves and intervals."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped.cli.common import bounded_float, int_in_range


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="train a config over seeds and grid points on Ray (local, or a cluster with --address)",
        description="One trial per (grid point, seed), each a normal run folder in DIR. Rerunning the same command "
        "skips finished trials and resumes the others from their newest checkpoint.",
    )
    p.add_argument("config", type=Path, metavar="CONFIG", help="training config YAML (e.g. configs/walk.yaml)")
    p.add_argument("--seeds", default="0", metavar="LIST", help="seeds: 0-4, 0,2,5 or a mix (default: 0)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key for every trial "
        "(dotted, e.g. hyper.learning_rate=0.001; the value is YAML); repeatable",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="one trial per value (and per seed); several --grid make their product; repeatable",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="sweep folder (created, or resumed)")
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="an existing Ray cluster (HOST:PORT or auto); default: a local Ray here, "
        "one trial per core. DIR must be on a file system every node sees",
    )
    p.add_argument(
        "--cpus-per-trial",
        type=bounded_float("--cpus-per-trial", 0.0, 64.0),
        default=1.0,
        metavar="C",
        help="CPUs Ray reserves per trial, in (0, 64] (default 1: one trial per core)",
    )
    p.add_argument(
        "--retries",
        type=int_in_range("--retries", 0, 10),
        default=2,
        metavar="N",
        help="times Ray restarts a trial whose worker process died, in [0, 10] (default 2); it resumes from its "
        "checkpoint",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_sweep)

    r = sub.add_parser("sweep-report", help="learning curves over seeds, IQM with bootstrap intervals, per-trial table")
    r.add_argument("sweep", type=Path, metavar="DIR", help="a sweep folder (biped sweep --out DIR)")
    r.add_argument("--out", type=Path, metavar="DIR", help="where the report goes (default: DIR/report)")
    r.add_argument(
        "--reps",
        type=int_in_range("--reps", 100, 1_000_000),
        default=2000,
        metavar="N",
        help="bootstrap resamples, in [100, 1000000] (default 2000)",
    )
    r.add_argument("--title", help="figure title (default: the sweep's config file name)")
    r.set_defaults(handler=_report)


def _sweep(args: argparse.Namespace) -> int:
    from biped.sweep.runner import check_address, run_sweep
    from biped.sweep.spec import make_spec

    check_address(args.address)
    spec, trials = make_spec(args.config, args.seeds, args.set, args.grid)
    res = run_sweep(
        spec,
        trials,
        args.out,
        address=args.address,
        cpus_per_trial=args.cpus_per_trial,
        retries=args.retries,
        progress=not args.no_progress,
    )
    print(
        f"sweep {args.out}: {len(res.finished)} of {len(trials)} trials finished ({len(res.skipped)} before), "
        f"{len(res.failed)} failed, {len(res.interrupted)} interrupted; {res.wall_s:.0f} s"
    )
    for name, err in res.failed.items():
        print(f"  failed: {name}: {err}")
    if res.failed or res.interrupted:
        print("rerun the same command to resume them (finished trials are skipped)")
        return 1
    return 0


def _report(args: argparse.Namespace) -> int:
    from biped.sweep.report import sweep_report

    paths = sweep_report(args.sweep, args.out, reps=args.reps, title=args.title)
    for p in paths:
        print(f"wrote {p}")
    return 0
