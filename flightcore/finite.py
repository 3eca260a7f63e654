"""Finiteness tests of the small vectors checked every control cycle."""

from __future__ import annotations

import math

import numpy as np


def all_finite(values: np.ndarray) -> bool:
    """Every element finite (no NaN, no infinity). Scalar tests of the values: for the 3- to
    15-element arrays the loop checks each frame, np.isfinite(a).all() costs several times more
    (its ufunc and reduction set-up, ~5 µs against ~1 µs)."""
    return all(map(math.isfinite, values.ravel().tolist()))
