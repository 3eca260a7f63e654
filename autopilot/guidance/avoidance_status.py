"""What the separation core (separation.py) and the flocking rules (flocking.py) report each
step: plain values the commander's status carries (commander_api.CommanderStatus), kept apart from
the cores so that the API's types do not import them (the cores use the API's own types).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class SeparationStatus:
    """What the separation core did in the last step (telemetry, flight log, tests).

    nearest_sysid / nearest_m: the closest neighbour (0 / NaN: none); shaped: the setpoint was
    changed; blocked_by: the neighbour whose face limits the goal most (0: none); yielding_to /
    deadlock_with: deadlock state (0: none); boxed_in: the cell was empty (holding);
    stale: neighbours with stale data; shaped_s: total time the setpoint was shaped."""

    nearest_sysid: int = 0
    nearest_m: float = math.nan
    shaped: bool = False
    blocked_by: int = 0
    yielding_to: int = 0
    deadlock_with: int = 0
    boxed_in: bool = False
    stale: int = 0
    shaped_s: float = 0.0


@dataclass(frozen=True, slots=True)
class FlockOutput:
    """One step of the rules. state: FLOCKING or a HOLD_*; vel_ned_mps: the command (zero while
    holding); hold_ned_m: where to hold (degraded states only); yaw_rad: the heading wanted;
    reference_ned_m / target_ned_m: the reference and reference + offset (NaN: none);
    offset_error_m: distance to the target (NaN without an offset); heard: neighbours with fresh
    data; stale: those without; nearest_m: the nearest neighbour (NaN: none); data_age_s: the age
    of the oldest fresh neighbour's data (NaN: none)."""

    state: str
    vel_ned_mps: np.ndarray
    hold_ned_m: np.ndarray | None
    yaw_rad: float
    reference_ned_m: np.ndarray
    target_ned_m: np.ndarray
    offset_error_m: float
    heard: int
    stale: int
    nearest_m: float
    data_age_s: float
