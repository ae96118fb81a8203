"""Domain randomization (paper §IV-B): the ground friction is drawn once per episode."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from biped.errors import ConfigError


@dataclass(frozen=True)
class FrictionRange:
    """Uniform range of the floor's sliding friction coefficient; ``low == high`` fixes it."""

    low: float = 0.5
    high: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and 0 < self.low <= self.high):
            raise ConfigError(f"friction range must satisfy 0 < low <= high (got {self.low}:{self.high})")

    def sample(self, rng: np.random.Generator) -> float:
        """One draw from U(low, high)."""
        if self.low == self.high:
            return self.low
        return float(rng.uniform(self.low, self.high))


PAPER_FRICTION = FrictionRange(0.5, 1.0)


def parse_friction(text: str) -> FrictionRange:
    """``"LO:HI"`` or a single ``"MU"`` → :class:`FrictionRange`."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"friction must be LO:HI or a number (got {text!r})") from None
    if len(values) == 1:
        values = values * 2
    if len(values) != 2:
        raise ConfigError(f"friction must be LO:HI or a number (got {text!r})")
    return FrictionRange(values[0], values[1])
