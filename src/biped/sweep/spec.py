"""What a sweep is: one training config, overrides (``--set``), a grid (``--grid``) and seeds; one trial per
(grid point, seed), each a normal run folder.

Everything here is checked before Ray starts or anything is written, so a bad key or value is one line naming it.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from biped.configio import validate
from biped.errors import ConfigError
from biped.rl.config import TrainConfig, config_for, parse_sets, parse_value, set_key, split_assignment

#: Keys a sweep sets itself (``--seeds``) and so may not be given to ``--set``/``--grid``.
RESERVED_KEYS = {"seed": "the sweep sets the seed itself; use --seeds"}
#: At most this many seeds in one ``--seeds`` range.
MAX_SEEDS = 1000


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` → 0..4, ``"0,3,7"`` → those, ``"2"`` → (2,); any mix of ranges and numbers, separated by commas."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo_text, sep, hi_text = part.partition("-")
        try:
            lo = int(lo_text)
            hi = int(hi_text) if sep else lo
        except ValueError:
            raise ConfigError(f"--seeds: {text!r} is not a seed list (e.g. 0-4 or 0,2,5; seeds >= 0)") from None
        if lo < 0 or hi < lo:
            raise ConfigError(f"--seeds: {part!r} must be N or N-M with 0 <= N <= M")
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds: {text!r} names a seed twice")
    if len(seeds) > MAX_SEEDS:
        raise ConfigError(f"--seeds: {len(seeds)} seeds, at most {MAX_SEEDS}")
    return tuple(seeds)


def _split_top_level(text: str) -> list[str]:
    """Split at the commas that are not inside brackets: ``[64,64],[256,256]`` → two values."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return parts


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``--grid KEY=V1,V2`` items (commas inside brackets belong to the value: ``net_arch=[64,64],[256,256]``)."""
    out: dict[str, list[Any]] = {}
    for item in items:
        key, text = split_assignment(item, "--grid")
        if key in out:
            raise ConfigError(f"--grid: {key} is given twice")
        values = [parse_value(v, "--grid", key) for v in _split_top_level(text)]
        if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
            raise ConfigError(f"--grid {key}: a value is given twice")
        out[key] = values
    return out


def _value_name(value: Any) -> str:
    if isinstance(value, list | tuple):
        return "-".join(_value_name(v) for v in value)
    text = json.dumps(value) if isinstance(value, dict) else str(value)
    return "".join(ch if ch.isalnum() or ch in ".-+" else "_" for ch in text)


@dataclass(frozen=True)
class Trial:
    """One training run of a sweep."""

    name: str  # its folder's name in the sweep folder
    seed: int
    point: dict[str, Any]  # its grid values (empty without --grid)
    config: TrainConfig


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: base config (its path and its text's hash), overrides, grid and seeds."""

    config_path: str
    config_sha256: str
    sets: dict[str, Any]
    grid: dict[str, list[Any]]
    seeds: tuple[int, ...]

    @property
    def identity(self) -> dict[str, Any]:
        """What must not change between runs of the same sweep folder (the seeds may grow)."""
        return {"config_sha256": self.config_sha256, "set": self.sets, "grid": self.grid}

    def points(self) -> list[dict[str, Any]]:
        keys = list(self.grid)
        return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.grid.values())]

    def trials(self) -> list[Trial]:
        """Every trial, grid point by grid point, seed by seed; each config validated."""
        base = config_for(None, self.config_path).model_dump()
        for key, value in self.sets.items():
            set_key(base, key, value, "--set", RESERVED_KEYS)
        short = _short_names(list(self.grid))
        out = []
        for point in self.points():
            data = copy.deepcopy(base)
            for key, value in point.items():
                set_key(data, key, value, "--grid", RESERVED_KEYS)
            label = "_".join(f"{short[k]}={_value_name(v)}" for k, v in point.items())
            for seed in self.seeds:
                data["seed"] = seed
                flag = "--grid" if point else "--set"
                cfg = _validate(data, flag, self.config_path)
                out.append(Trial(f"{label}_seed={seed}" if label else f"seed={seed}", seed, point, cfg))
        return out

    def to_json(self) -> dict[str, Any]:
        return {"config": self.config_path, **self.identity, "seeds": list(self.seeds)}


def _validate(data: dict[str, Any], flag: str, source: str) -> TrainConfig:
    return validate(TrainConfig, data, f"{Path(source).name} with {flag}")


def _short_names(keys: list[str]) -> dict[str, str]:
    """Each grid key's last part, or the whole dotted key where two last parts collide."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last, strict=True)}


def make_spec(
    config: str | Path, seeds: str, sets: Sequence[str] = (), grid: Sequence[str] = ()
) -> tuple[SweepSpec, list[Trial]]:
    """Parse and check a sweep from its command-line pieces; returns the spec and its trials."""
    path = Path(config)
    if not path.is_file():
        raise ConfigError(f"CONFIG: {config}: no such file")
    text = path.read_bytes()
    spec = SweepSpec(
        config_path=str(path.resolve()),
        config_sha256=hashlib.sha256(text).hexdigest(),
        sets=parse_sets(sets),
        grid=parse_grid(grid),
        seeds=parse_seeds(seeds),
    )
    return spec, spec.trials()
