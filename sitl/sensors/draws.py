"""Random draws made in blocks: many seeded streams, each handing out one sample per call.

A numpy Generator call costs about a microsecond whatever its size, so a world that drew every
vehicle's few numbers per frame one call at a time would spend most of its time there. Here each
stream draws BLOCK_SAMPLES samples at once and hands them out in order. Each stream draws one
kind of number only (standard normals or uniforms in [0, 1)), and for one kind numpy's
Generator yields the same numbers whether they are drawn one by one or as one array: what a
stream hands out does not depend on the block size, nor on which other streams share the table.
"""

from __future__ import annotations

import numpy as np

BLOCK_SAMPLES = 256
KINDS = ("normal", "uniform")


class BlockDraws:
    """A table of streams, width numbers per sample, all of one kind ("normal" or "uniform").

    add(rng) appends a stream and returns its slot; take(slots) the next sample of each of
    those streams, shape (len(slots), width), a fresh array. Slots in one take() must differ.
    """

    def __init__(self, width: int, kind: str, block: int = BLOCK_SAMPLES) -> None:
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        if not isinstance(width, int) or width < 1 or not isinstance(block, int) or block < 1:
            raise ValueError(f"width and block must be positive integers, got {width}, {block}")
        self.width = width
        self.kind = kind
        self.block = block
        self._rngs: list[np.random.Generator] = []
        self._buf = np.empty((0, block, width))
        self._k = np.zeros(0, dtype=np.intp)  # per stream: next sample in its block
        # While every stream is taken together they share one index (then _k is stale): the
        # hot path of a world whose sensors all sample in the same frames.
        self._common: int | None = None

    def __len__(self) -> int:
        return len(self._rngs)

    def add(self, rng: np.random.Generator) -> int:
        """A new stream (nothing is drawn until its first take); returns its slot."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        if self._common is not None:
            self._k[:] = self._common
            self._common = None
        self._rngs.append(rng)
        self._buf = np.concatenate([self._buf, np.empty((1, self.block, self.width))])
        self._k = np.append(self._k, self.block)  # empty: the first take draws a block
        return len(self._rngs) - 1

    def _take_all(self) -> np.ndarray:
        if self._common is None:
            if len(self._k) == 0 or (self._k != self._k[0]).any():
                return self.take(np.arange(len(self._rngs)))
            self._common = int(self._k[0])
        if self._common == self.block:
            for s in range(len(self._rngs)):
                self._refill(s)
            self._common = 0
        out = self._buf[:, self._common].copy()
        self._common += 1
        return out

    def _refill(self, slot: int) -> None:
        shape = (self.block, self.width)
        rng = self._rngs[slot]
        self._buf[slot] = rng.standard_normal(shape) if self.kind == "normal" else rng.random(shape)
        self._k[slot] = 0

    def take(self, slots: np.ndarray | None = None) -> np.ndarray:
        """The next sample of each stream in slots (distinct slot numbers; None: every stream,
        in slot order), shape (n, width)."""
        if slots is None:
            return self._take_all()
        if self._common is not None:  # leave lockstep: every stream at the shared index
            self._k[:] = self._common
            self._common = None
        k = self._k[slots]
        if (k == self.block).any():
            for s in np.asarray(slots)[k == self.block].tolist():
                self._refill(s)
            k = self._k[slots]
        out = self._buf[slots, k]
        self._k[slots] = k + 1
        return out


class UniformFeed:
    """One stream of uniforms in [0, 1) handed out one at a time, drawn block numbers at once:
    next() gives exactly what rng.random() would."""

    def __init__(self, rng: np.random.Generator, block: int = 4 * BLOCK_SAMPLES) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        self._rng = rng
        self._block = block
        self._values: list[float] = []
        self._i = 0

    def next(self) -> float:
        if self._i == len(self._values):
            self._values = self._rng.random(self._block).tolist()
            self._i = 0
        self._i += 1
        return self._values[self._i - 1]
