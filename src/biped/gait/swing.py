"""Phase maths of a step: swing-foot progress and height curves, and the ZMP hand-over in double support.

Each function maps a phase ``s`` in ``[0, 1]`` (clipped) to a value and is vectorised. The swing curves have zero
first and second derivatives at both ends, so a foot leaves and meets the ground without a velocity or acceleration
jump; the ZMP blend has zero slope at both ends.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _phase(s: ArrayLike) -> NDArray[np.float64]:
    return np.clip(np.asarray(s, dtype=float), 0.0, 1.0)


def swing_progress(s: ArrayLike) -> NDArray[np.float64]:
    """Fraction of the horizontal swing covered at phase ``s``: the minimum-jerk profile 10s³ - 15s⁴ + 6s⁵."""
    p = _phase(s)
    out: NDArray[np.float64] = p**3 * (10.0 + p * (-15.0 + 6.0 * p))
    return out


def swing_height(s: ArrayLike, height: float) -> NDArray[np.float64]:
    """Sole height at phase ``s``: ``height · 64 s³ (1 - s)³``, peaking at ``height`` at mid-swing."""
    p = _phase(s)
    out: NDArray[np.float64] = height * 64.0 * p**3 * (1.0 - p) ** 3
    return out


def blend(s: ArrayLike) -> NDArray[np.float64]:
    """Smooth 0 → 1 hand-over (``3s² - 2s³``) used to move the planned ZMP from the rear foot to the front foot."""
    p = _phase(s)
    out: NDArray[np.float64] = p * p * (3.0 - 2.0 * p)
    return out
