"""The interface every flight controller of the autopilot implements.

A controller maps (setpoint, navigation state, dt) to one actuator frame, so the baseline cascaded
PID and an evolved neural controller are interchangeable behind it.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from autopilot.hal.frames import ActuatorFrame
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint


@runtime_checkable
class Controller(Protocol):
    def reset(self) -> None:
        """Forget all internal state (integrators, filters); called on arming, rotors still."""

    def update(self, setpoint: Setpoint, nav: NavState, dt_s: float) -> ActuatorFrame:
        """The actuator frame for nav.t_us after dt_s seconds (> 0) since the previous call.

        The frame has t_us = nav.t_us and armed=True; Setpoint(idle=True) gives motors 0 and
        resets the integrators.
        """
