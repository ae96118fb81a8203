"""Figures, always written to files (never shown); :func:`save_figure` is the one way they reach disk."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def save_figure(fig: Any, path: str | Path, dpi: int = 120, **savefig_kw: Any) -> Path:
    """Save a matplotlib figure atomically (a temporary file beside ``path``, then a rename) and close it, so an
    error mid-write never leaves a truncated PNG in place of a good one."""
    import matplotlib.pyplot as plt

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    try:
        fig.savefig(tmp, dpi=dpi, **savefig_kw)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    return out
