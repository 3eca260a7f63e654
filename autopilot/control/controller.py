"""The interface every flight controller of the autopilot implements.

A controller maps (setpoints, navigation states, dt) to the airframe-independent demands
(autopilot.control.demand) for N rows at once: the N vehicles of a fleet, or N candidate
controllers of a population (N gain sets, N genomes). A vehicle is the case N = 1. The
per-airframe mixer (autopilot.control.mixers) runs after it, and its clipping comes back in the
same step through `report_saturation` for the controller's anti-windup; autopilot.control.chain
wires the two. So the baseline cascaded PID and an evolved neural controller are
interchangeable behind this interface.

`ControllerBase` gives every implementation the single-vehicle call as a view of its batch call
(one code path): subclass it and write `update_batch`, `reset` and, if the controller has
integrators, `report_saturation`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from autopilot.control.batch import NavBatch, SetpointBatch
from autopilot.control.demand import ControlDemand, DemandBatch, Saturation
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint


@runtime_checkable
class Controller(Protocol):
    @property
    def n(self) -> int:
        """The number of rows this controller steps at once."""

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget the state (integrators, filters, held heading) of the rows where the (N,) bool
        mask is set, or of every row; called on arming, rotors standing still."""

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> DemandBatch:
        """The demands for nav.t_us, dt_s (> 0; scalar or (N,)) after the previous call.

        Rows whose setpoint is idle are reset and get collective 0 (the mixer stops their
        motors); their nav may be anything. ValueError, with nothing changed, for a dt_s that is
        not positive and finite or a non-finite / malformed nav of a row that is not idle.
        """

    def report_saturation(self, saturation: Saturation) -> None:
        """How the mixer clipped this step's demands (its anti-windup input)."""

    def update(self, setpoint: Setpoint, nav: NavState, dt_s: float) -> ControlDemand:
        """update_batch for one vehicle (N = 1)."""


class ControllerBase:
    """The single-vehicle calls of a batch controller, as views of its batch calls."""

    n: int

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> DemandBatch:
        raise NotImplementedError

    def report_saturation(self, saturation: Saturation) -> None:
        """No integrators: nothing to do (controllers with anti-windup override this)."""

    def update(self, setpoint: Setpoint, nav: NavState, dt_s: float) -> ControlDemand:
        if self.n != 1:
            raise ValueError(f"update() steps one vehicle; this controller has {self.n} rows")
        return self.update_batch(SetpointBatch.one(setpoint), NavBatch.one(nav), dt_s).row(0)
