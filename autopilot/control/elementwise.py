"""The arithmetic the control kernels are written in, for one row or for N rows at once.

The kernels of autopilot.control take their operands component by component, as Python floats
(one vehicle) or as (N,) numpy columns (a batch), and do their maths through an `ops` namespace
passed in: `SCALAR` (the math module, Python floats) or `ARRAY` (numpy ufuncs on whole columns).
So one source serves both, and each case runs at its own best speed: a numpy call costs about a
microsecond whatever its size, which a single vehicle would pay some three hundred times a step,
while for a batch it is shared by every row.

The two namespaces agree on IEEE semantics where the kernels rely on them: minimum / maximum
propagate NaN, where() selects, comparisons with NaN are False. Kernels never divide by zero or
take a root of a negative number (the scalar forms would raise where numpy returns inf / NaN).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

Value = Any  # a float (SCALAR) or an (N,) float / bool / int8 array (ARRAY)


class Ops(Protocol):
    """What the kernels may use (all elementwise, numpy's semantics)."""

    scalar: bool

    def sqrt(self, a: Value, /) -> Value: ...
    def sin(self, a: Value, /) -> Value: ...
    def cos(self, a: Value, /) -> Value: ...
    def exp(self, a: Value, /) -> Value: ...
    def arctan2(self, a: Value, b: Value, /) -> Value: ...
    def arcsin(self, a: Value, /) -> Value: ...
    def isfinite(self, a: Value, /) -> Value: ...
    def isnan(self, a: Value, /) -> Value: ...
    def minimum(self, a: Value, b: Value, /) -> Value: ...
    def maximum(self, a: Value, b: Value, /) -> Value: ...
    def where(self, cond: Value, a: Value, b: Value, /) -> Value: ...
    def logical_not(self, a: Value, /) -> Value: ...
    def sign(self, a: Value, /) -> Value: ...
    def round(self, a: Value, /) -> Value: ...
    def any(self, a: Value, /) -> bool: ...
    def all(self, a: Value, /) -> bool: ...


class ScalarOps:
    """Python floats and the math module."""

    scalar = True
    sqrt = staticmethod(math.sqrt)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    exp = staticmethod(math.exp)
    arctan2 = staticmethod(math.atan2)
    arcsin = staticmethod(math.asin)
    isfinite = staticmethod(math.isfinite)
    isnan = staticmethod(math.isnan)

    @staticmethod
    def minimum(a: float, b: float) -> float:
        if a != a:
            return a
        return a if a < b else b

    @staticmethod
    def maximum(a: float, b: float) -> float:
        if a != a:
            return a
        return a if a > b else b

    @staticmethod
    def where(cond: bool, a: float, b: float) -> float:
        return a if cond else b

    @staticmethod
    def logical_not(a: bool) -> bool:
        return not a

    @staticmethod
    def sign(a: float) -> int:
        """+1, -1 or 0 (an int: the saturation flags)."""
        return (a > 0.0) - (a < 0.0)

    @staticmethod
    def round(a: float) -> float:
        """Round half to even, as numpy's (NaN stays NaN)."""
        return round(a, 0)

    @staticmethod
    def any(a: bool) -> bool:
        return a

    @staticmethod
    def all(a: bool) -> bool:
        return a


class ArrayOps:
    """numpy on (N,) columns."""

    scalar = False
    sqrt = staticmethod(np.sqrt)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    exp = staticmethod(np.exp)
    arctan2 = staticmethod(np.arctan2)
    arcsin = staticmethod(np.arcsin)
    isfinite = staticmethod(np.isfinite)
    isnan = staticmethod(np.isnan)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    where = staticmethod(np.where)
    logical_not = staticmethod(np.logical_not)
    round = staticmethod(np.round)

    @staticmethod
    def sign(a: np.ndarray) -> np.ndarray:
        """+1, -1 or 0 as int8 (NaN: 0, as ScalarOps.sign)."""
        return (a > 0.0).view(np.int8) - (a < 0.0).view(np.int8)

    @staticmethod
    def any(a: np.ndarray) -> bool:
        return bool(a.any())

    @staticmethod
    def all(a: np.ndarray) -> bool:
        return bool(a.all())


SCALAR: Ops = ScalarOps()
ARRAY: Ops = ArrayOps()


def ops_for(n: int) -> Ops:
    """SCALAR for one row, ARRAY for a batch."""
    return SCALAR if n == 1 else ARRAY


def columns(a: np.ndarray, ops: Ops) -> list[Value]:
    """The components of rows a (N, K): K floats of the one row, or K columns (N,)."""
    return a[0].tolist() if ops.scalar else list(a.T)


def column(a: np.ndarray, ops: Ops) -> Value:
    """A per-row value a (N,): the one row's as a Python scalar, or the column itself."""
    return a[0].item() if ops.scalar else a


def as_column(value: Value, n: int, dtype: type = float) -> np.ndarray:
    """A per-row value back into an (N,) array."""
    if isinstance(value, np.ndarray):
        return value
    return np.array((value,) * n, dtype=dtype)


def store(a: np.ndarray, values: list[Value] | tuple[Value, ...], ops: Ops) -> None:
    """Write components back into rows a (N, K) in place."""
    if ops.scalar:
        a[0] = values
    else:
        for k, v in enumerate(values):
            a[:, k] = v
