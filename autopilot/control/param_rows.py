"""Parameter values for the N rows of a batch controller or mixer.

One Mapping shared by every row (a fleet of vehicles with one tuning, or a single vehicle's
ParamRegistry), or one Mapping per row (N candidate gain sets, N vehicles' registries). Values
come out as (N,) float arrays and are re-read only when a mapping's `revision` changes (a
ParamRegistry counts its changes), on every call for mappings without one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

Params = Mapping[str, float] | Sequence[Mapping[str, float]]


class ParamRows:
    def __init__(self, params: Params, names: Sequence[str], n: int, owner: str) -> None:
        """params: one Mapping for all n rows, or a sequence of exactly n Mappings. ValueError
        (naming owner and the missing names) when a mapping lacks one of names."""
        sources = [params] if isinstance(params, Mapping) else list(params)
        if not sources:
            raise ValueError(f"{owner}: no parameters given")
        if len(sources) != 1 and len(sources) != n:
            raise ValueError(f"{owner}: {len(sources)} parameter sets for {n} rows")
        for source in sources:
            missing = [name for name in names if name not in source]
            if missing:
                raise ValueError(f"{owner}: parameters missing: {', '.join(missing)}")
        self.n = n
        self._sources = sources
        self._names = tuple(names)
        self._revisions: list[object] = [object()] * len(sources)
        self._values: dict[str, np.ndarray] = {}

    def refresh(self) -> bool:
        """Re-read the values if any mapping changed; True when they were re-read."""
        revisions = [getattr(s, "revision", None) for s in self._sources]
        if all(
            r is not None and r == old for r, old in zip(revisions, self._revisions, strict=True)
        ):
            return False
        self._revisions = [r if r is not None else object() for r in revisions]
        table = np.array([[float(s[name]) for name in self._names] for s in self._sources])
        table = np.broadcast_to(table, (self.n, len(self._names)))
        self._values = {name: table[:, j].copy() for j, name in enumerate(self._names)}
        return True

    def values(self) -> dict[str, np.ndarray]:
        """Every name's values, shape (N,), current (refreshed first)."""
        self.refresh()
        return self._values
