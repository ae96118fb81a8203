"""Loading typed YAML configs with errors that name the field and the allowed range in one line."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from biped.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base for every config: unknown fields are errors, NaN and inf are rejected everywhere."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line: ``source: field.path = value: reason`` for the first error (and a count of the rest)."""
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"]) or "<root>"
    msg = str(first["msg"]).removeprefix("Value error, ")
    if first["type"] == "missing":
        text = f"{source}: {loc}: required field is missing"
    elif first["type"] == "extra_forbidden":
        text = f"{source}: {loc}: unknown field"
    elif isinstance(first.get("input"), dict):  # a check across fields: its message names them, the input is a file
        text = f"{source}: {msg}" if loc == "<root>" else f"{source}: {loc}: {msg}"
    else:
        text = f"{source}: {loc} = {first.get('input')!r}: {msg}"
    if err.error_count() > 1:
        text += f" (and {err.error_count() - 1} more)"
    return text


def validate(model: type[M], data: Any, source: str) -> M:
    """Validate ``data`` into ``model`` or raise :class:`ConfigError` with a one-line message."""
    try:
        return model.model_validate(data if data is not None else {})
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source)) from None


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file or raise :class:`ConfigError` naming the file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such file")
    try:
        return yaml.safe_load(p.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}:{where} is not valid YAML") from None


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``: mappings merged key by key, every other value (a list, a number, null) replaced."""
    out = dict(base)
    for key, value in over.items():
        old = out.get(key)
        out[key] = merge(old, value) if isinstance(value, dict) and isinstance(old, dict) else value
    return out


def read_config(path: str | Path, _seen: tuple[Path, ...] = ()) -> Any:
    """A config file's mapping, with its ``base:`` (another config's file name, relative to this file's folder)
    read first and this file laid on it (:func:`merge`): a config states only what it changes."""
    p = Path(path)
    data = read_yaml(p)
    if not isinstance(data, dict) or "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f"{p}: base = {base!r}: must be a config's file name, relative to this file's folder")
    parent_path = (p.parent / base).resolve()
    seen = (*_seen, p.resolve())
    if parent_path in seen:
        chain = " -> ".join(s.name for s in (*seen, parent_path))
        raise ConfigError(f"{p}: base: {base} is already in this file's chain of bases ({chain})")
    if not parent_path.is_file():
        raise ConfigError(f"{p}: base: {base}: no such file (a path relative to {p.parent})")
    parent = read_config(parent_path, seen)
    if not isinstance(parent, dict):
        raise ConfigError(f"{p}: base: {base}: expected a mapping at the top level")
    return merge(parent, data)


def load_yaml(model: type[M], path: str | Path) -> M:
    """Read ``path`` (with its ``base:`` chain, :func:`read_config`) and validate it into ``model``."""
    data = read_config(path)
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return validate(model, data, str(path))
