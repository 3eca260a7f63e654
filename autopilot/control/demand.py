"""The controller's output, the mixer's input: what the helicopter is asked to do, whatever its
airframe, and how the mixer had to clip it.

Four demands (the four control axes of a helicopter):
- collective: thrust over hover thrust (1 = hover, > 0);
- yaw: yaw control, -1..1, > 0 turns the nose right (the coax's rotor differential, the single
  rotor's tail collective about its torque-cancelling trim);
- roll_cyclic, pitch_cyclic: cyclic as fractions of full tilt, -1..1; > 0 asks for a positive
  (right side down) rolling moment, a positive (nose up) pitching moment, FRD.

A per-airframe mixer (autopilot.control.mixers) turns them into the HAL's actuator channels.
`DemandBatch` and `Saturation` hold N rows (vehicles or candidate controllers) as arrays of shape
(N,); `ControlDemand` is one row.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ControlDemand:
    """One helicopter's demands (see the module docstring for units and signs)."""

    collective: float
    yaw: float
    roll_cyclic: float
    pitch_cyclic: float


@dataclass(frozen=True, slots=True)
class DemandBatch:
    """N rows of demands, each field shape (N,) float."""

    collective: np.ndarray
    yaw: np.ndarray
    roll_cyclic: np.ndarray
    pitch_cyclic: np.ndarray

    @property
    def n(self) -> int:
        return int(self.collective.shape[0])

    def row(self, i: int) -> ControlDemand:
        return ControlDemand(
            float(self.collective[i]),
            float(self.yaw[i]),
            float(self.roll_cyclic[i]),
            float(self.pitch_cyclic[i]),
        )

    @classmethod
    def of(cls, demands: Sequence[ControlDemand]) -> DemandBatch:
        a = np.array(
            [(d.collective, d.yaw, d.roll_cyclic, d.pitch_cyclic) for d in demands], dtype=float
        ).reshape(-1, 4)
        return cls(a[:, 0], a[:, 1], a[:, 2], a[:, 3])

    @classmethod
    def from_array(cls, columns: np.ndarray) -> DemandBatch:
        """From an (N, 4) array with columns collective, yaw, roll_cyclic, pitch_cyclic (the
        order of a network's outputs)."""
        a = np.asarray(columns, dtype=float)
        if a.ndim != 2 or a.shape[1] != 4:
            raise ValueError(f"demand array must have shape (N, 4), got {a.shape}")
        return cls(a[:, 0], a[:, 1], a[:, 2], a[:, 3])


@dataclass(frozen=True, slots=True)
class Saturation:
    """How the mixer clipped each demand, per row: +1 high, -1 low, 0 not clipped; each field
    shape (N,) int8. Controllers feed it to their anti-windup in the same step."""

    collective: np.ndarray
    yaw: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
