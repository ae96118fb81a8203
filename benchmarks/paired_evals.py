"""Two controllers on the same evaluation episodes: which survived in both, in one only, and the exact two-sided
sign test on the episodes where they differ (docs/RESULTS.md, "Pushes": "32 by both, 4 by it alone, ...").

    .venv/bin/python benchmarks/paired_evals.py NEW.json[,NEW2.json] BASE.json[,BASE2.json]

Each argument is one ``biped eval`` metrics file, or several joined by commas (an evaluation run in parts, such as
``--seed 5000000`` and ``--seed 5000050``); episodes are matched by their seed, and only the seeds in both count.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def survived(paths: str) -> dict[int, bool]:
    """Each episode's seed and whether it ended without a fall, over the comma-separated metrics files."""
    from biped.rl.evaluate import read_episodes

    return {int(e["seed"]): not e["fell"] for e in read_episodes(paths)}


def compare(new: dict[int, bool], base: dict[int, bool]) -> dict[str, Any]:
    from scipy.stats import binomtest

    seeds = sorted(set(new) & set(base))
    only_new = sum(new[s] and not base[s] for s in seeds)
    only_base = sum(base[s] and not new[s] for s in seeds)
    differ = only_new + only_base
    return {
        "episodes": len(seeds),
        "new_survives": sum(new[s] for s in seeds),
        "base_survives": sum(base[s] for s in seeds),
        "both": sum(new[s] and base[s] for s in seeds),
        "new_only": only_new,
        "base_only": only_base,
        "sign_test_p": round(float(binomtest(only_new, differ).pvalue), 3) if differ else 1.0,
    }


def main() -> int:
    from biped.errors import BipedError

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("new", help="metrics.json of the controller compared, or several joined by commas")
    p.add_argument("base", help="metrics.json of the baseline, or several joined by commas")
    args = p.parse_args()
    try:
        row = compare(survived(args.new), survived(args.base))
    except BipedError as err:
        print(f"paired_evals: error: {err}", file=sys.stderr)
        return 2
    if row["episodes"] == 0:
        print("paired_evals: error: the two evaluations share no episode seed", file=sys.stderr)
        return 2
    print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
