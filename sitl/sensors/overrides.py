"""Nested overrides of frozen config dataclasses from plain mappings (a scenario file's tables):

    apply_overrides(SensorConfig.preset("memsense"), {"sonar": {"dropout_prob": 0.1}})

An unknown field or a bad value raises ValueError naming the dotted field path; nothing is
half-applied because the configs are immutable and a new one is built only when all parts pass.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def _convert(value: Any) -> Any:
    """Lists from TOML/JSON become the tuples the configs hold (vectors, matrices)."""
    if isinstance(value, list):
        return tuple(_convert(v) for v in value)
    return value


def apply_overrides(config: T, overrides: Mapping[str, Any], path: str = "") -> T:
    """A copy of the dataclass config with overrides applied, recursing into nested configs."""
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise ValueError(f"{path or 'config'} is not a config dataclass")
    if not isinstance(overrides, Mapping):
        raise ValueError(f"{path or 'config'}: overrides must be a table, got {overrides!r}")
    fields = {f.name for f in dataclasses.fields(config)}
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in fields:
            raise ValueError(f"{where}: unknown field (known: {', '.join(sorted(fields))})")
        current = getattr(config, key)
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            changes[key] = apply_overrides(current, value, where)
        else:
            changes[key] = _convert(value)
    try:
        return dataclasses.replace(config, **changes)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path or 'config'}: {exc}") from exc
