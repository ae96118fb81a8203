"""The suite's outputs: the per-cell table (CSV, JSON), the survival heat map, and each controller's breaking level
per family (the mildest level at which it fell at least once)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from biped.io import atomic_write_text
from biped.robustness.conditions import FAMILIES

CSV_COLUMNS = (
    "controller",
    "family",
    "level",
    "unit",
    "condition",
    "episodes",
    "survived",
    "survival_rate",
    "distance_m",
    "speed_mps",
    "cost_of_transport",
)


def write_csv(cells: list[dict[str, Any]], path: Path) -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for c in cells:
        w.writerow({k: (f"{v:.4f}" if isinstance(v, float) and not math.isnan(v) else v) for k, v in c.items()})
    return atomic_write_text(path, buf.getvalue())


def breaking_levels(cells: list[dict[str, Any]], controllers: list[str]) -> dict[str, dict[str, str]]:
    """For each family and controller: the mildest level with a fall (``"none up to L"`` if it never fell)."""
    out: dict[str, dict[str, str]] = {}
    for fam in FAMILIES:
        row = {}
        for ctrl in controllers:
            mine = [c for c in cells if c["controller"] == ctrl and c["family"] == fam.name]
            if not mine:
                continue
            fell = [c for c in mine if c["survived"] < c["episodes"]]
            last = mine[-1]
            row[ctrl] = (
                f"{fell[0]['level']:g}{fam.unit} ({fell[0]['survived']}/{fell[0]['episodes']} survived)"
                if fell
                else f"none up to {last['level']:g}{fam.unit}"
            )
        if row:
            out[fam.name] = row
    return out


def markdown(cells: list[dict[str, Any]], controllers: list[str], setup: dict[str, Any]) -> str:
    """The breaking levels, then survival per condition and controller, as Markdown."""
    lines = ["### Where each controller starts to fall", ""]
    lines.append("| family | " + " | ".join(controllers) + " |")
    lines.append("|---|" + "---|" * len(controllers))
    for fam, row in breaking_levels(cells, controllers).items():
        lines.append(f"| {fam} | " + " | ".join(row.get(c, "") for c in controllers) + " |")
    lines += ["", "### Survival, mean speed (m/s) and cost of transport per cell", ""]
    lines.append("| condition | " + " | ".join(controllers) + " |")
    lines.append("|---|" + "---|" * len(controllers))
    conditions = list(dict.fromkeys(c["condition"] for c in cells))
    by_key = {(c["controller"], c["condition"]): c for c in cells}
    for cond in conditions:
        entries = []
        for ctrl in controllers:
            c = by_key.get((ctrl, cond))
            if c is None:
                entries.append("")
                continue
            cot = "-" if math.isnan(c["cost_of_transport"]) else f"{c['cost_of_transport']:.2f}"
            entries.append(f"{c['survived']}/{c['episodes']}, {c['speed_mps']:.2f}, {cot}")
        lines.append(f"| {cond} | " + " | ".join(entries) + " |")
    lines += [
        "",
        f"{setup['episodes']} episodes of {setup['duration_s']:g} s per cell, seed {setup['seed']}; "
        f"{setup['wall_s']:.0f} s on {setup['workers']} processes ({setup['machine']}).",
        "",
    ]
    return "\n".join(lines)


def plot_heatmap(cells: list[dict[str, Any]], controllers: list[str], path: Path) -> Path:
    """Survival rate per condition (rows) and controller (columns)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    conditions = list(dict.fromkeys(c["condition"] for c in cells))
    by_key = {(c["controller"], c["condition"]): c["survival_rate"] for c in cells}
    grid = np.array([[by_key.get((ctrl, cond), np.nan) for ctrl in controllers] for cond in conditions])
    fig, ax = plt.subplots(figsize=(2.0 + 1.6 * len(controllers), 0.9 + 0.32 * len(conditions)))
    im = ax.imshow(grid, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            if not np.isnan(grid[i, j]):
                ax.text(j, i, f"{100 * grid[i, j]:.0f}%", ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(controllers)), controllers)
    ax.set_yticks(range(len(conditions)), conditions, fontsize=8)
    ax.xaxis.tick_top()
    fig.colorbar(im, ax=ax, label="survival (20-s episodes without a fall)", shrink=0.6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
