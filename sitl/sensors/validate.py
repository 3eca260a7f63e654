"""Config checks shared by the sensor and mocap configs: a bad value raises ValueError naming the
field, so a wrong scenario file fails at load time rather than as a strange flight."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def positive(name: str, value: float) -> float:
    v = finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def non_negative(name: str, value: float) -> float:
    v = finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def probability(name: str, value: float) -> float:
    v = finite(name, value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
    return v


def vector(name: str, value: Sequence[float] | np.ndarray, length: int) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in value)
    except TypeError as exc:
        raise ValueError(f"{name} must be a sequence of {length} numbers, got {value!r}") from exc
    if len(values) != length or not all(math.isfinite(x) for x in values):
        raise ValueError(f"{name} must be {length} finite numbers, got {value!r}")
    return values


def integer(name: str, value: object, minimum: int = 0) -> int:
    """value as a plain int (numpy integers accepted; bools and floats are not: a float time or
    frame index is a unit mistake waiting to happen)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    return v
