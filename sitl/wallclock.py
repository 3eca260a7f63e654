"""The SITL world's only contact with the wall clock: pacing a run at a chosen speed-up."""

from __future__ import annotations

import time


class Pacer:
    """Keeps simulated time at `speed` x wall time (None: as fast as possible)."""

    def __init__(self, speed: float | None) -> None:
        if speed is not None and not speed > 0:
            raise ValueError(f"speed {speed} must be positive (or None for as fast as possible)")
        self.speed = speed
        self._t0_wall = time.monotonic()
        self._t0_sim_us: int | None = None

    def wait(self, sim_t_us: int) -> None:
        if self.speed is None:
            return
        if self._t0_sim_us is None:
            self._t0_sim_us = sim_t_us
            self._t0_wall = time.monotonic()
            return
        due = self._t0_wall + (sim_t_us - self._t0_sim_us) / 1e6 / self.speed
        lag = due - time.monotonic()
        if lag > 0:
            time.sleep(lag)
        elif lag < -1.0:  # far behind (a slow machine): do not race to catch up
            self._t0_wall -= lag


def monotonic_s() -> float:
    return time.monotonic()
