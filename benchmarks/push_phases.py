"""Where in the gait cycle the pushes that fell a controller land (docs/RESULTS.md, "Where the pushes fell it"):
for each direction, falls out of pushes in each of ``--bins`` equal parts of the cycle (phase 0: the left foot lifts
off; the left leg swings in [0, 0.5), the right in [0.5, 1)).

    .venv/bin/python benchmarks/push_phases.py METRICS.json[,MORE.json] [...] [--bins 4] [--out FILE.json]

Each argument is one ``biped eval --push`` metrics file, or several joined by commas (an evaluation run in parts).
The phase is the gait clock's at the start of the control step the push began in (``push_phases``, recorded by
``biped eval``). Files written before ``biped eval`` recorded it hold only the push's time: their phase is then the
unpaced clock's, ``((t - start) / period) mod 1`` with ``configs/gait.yaml``'s start and period (the command must be
that gait's), and the output says so (``"clock": "unpaced"``). A policy that paces the clock (``action.timing``) drifts
from it: where a file has both, at that gait's command, the output gives the largest gap between the recorded and
the unpaced phase (``clock_drift_max``, in cycles).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def table(paths: str, bins: int) -> dict[str, Any]:
    """Falls and pushes per direction and phase bin over the episodes of ``paths`` (one push per episode)."""
    from biped.errors import ConfigError
    from biped.gait.params import load_gait
    from biped.rl.evaluate import read_episodes

    gait = load_gait()
    counts = {d: [[0, 0] for _ in range(bins)] for d in ("forward", "backward")}
    clock = "recorded"
    drift: list[float] = []
    for e in read_episodes(paths):
        pushes = e.get("pushes") or []
        if len(pushes) != 1:
            raise ConfigError(f"{paths}: episode {e.get('seed')} has {len(pushes)} pushes; one per episode is needed")
        t0, impulse = pushes[0]
        unpaced = None
        if abs(float(e.get("command_mps", gait.speed)) - gait.speed) <= 1e-3:
            unpaced = ((float(t0) - gait.start_duration) / gait.period) % 1.0
        phases = e.get("push_phases")
        if phases:
            phase = float(phases[0])
            if unpaced is not None:
                drift.append(abs((phase - unpaced + 0.5) % 1.0 - 0.5))
        elif unpaced is None:
            raise ConfigError(
                f"{paths}: no recorded push phase, and the command is not configs/gait.yaml's {gait.speed:.4f} m/s"
            )
        else:
            phase, clock = unpaced, "unpaced"
        cell = counts["forward" if impulse > 0 else "backward"][min(int(phase * bins), bins - 1)]
        cell[0] += 1
        cell[1] += bool(e["fell"])
    return {
        "files": paths,
        "clock": clock,
        "bins": bins,
        **{d: [{"pushes": n, "falls": f} for n, f in c] for d, c in counts.items()},
        "clock_drift_max": max(drift) if drift else None,
        "falls": sum(f for c in counts.values() for _, f in c),
        "pushes": sum(n for c in counts.values() for n, _ in c),
    }


def main() -> int:
    from biped.cli.common import int_in_range
    from biped.errors import BipedError

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("metrics", nargs="+", help="metrics.json of a pushed evaluation, or several joined by commas")
    p.add_argument("--bins", type=int_in_range("--bins", 1, 100), default=4)
    p.add_argument("--out", type=Path, default=None, help="also write the tables as JSON")
    args = p.parse_args()
    try:
        rows = [table(m, args.bins) for m in args.metrics]
    except BipedError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for r in rows:
        cells = {d: " ".join(f"{c['falls']}/{c['pushes']}" for c in r[d]) for d in ("forward", "backward")}
        print(
            f"{r['files']}: {r['falls']} falls in {r['pushes']} pushes ({r['clock']} clock); falls/pushes per "
            f"{1 / args.bins:.3g} of the cycle from left lift-off: forward {cells['forward']} | backward "
            f"{cells['backward']}"
            + ("" if r["clock_drift_max"] is None else f"; clock drift up to {r['clock_drift_max']:.3f} of a cycle")
        )
    if args.out is not None:
        from biped.io import atomic_write_text

        atomic_write_text(args.out, json.dumps(rows, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
