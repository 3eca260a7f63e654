"""Flight control as stages: controller -> mixer -> actuators, for N rows at once.

The controller's demands go through the airframe's mixer, and the mixer's clipping goes back to
the controller's anti-windup in the same step. The single-vehicle `update` is the N = 1 view of
`update_batch`.

    chain = baseline_control(registry)              # CascadedPid + the CA_AIRFRAME mixer
    act = chain.update(setpoint, nav, dt_s)         # an ActuatorFrame for nav.t_us, armed
    batch = baseline_control(params, n=100).update_batch(setpoints, navs, dt_s)  # a MixBatch
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from autopilot.control.batch import NavBatch, SetpointBatch
from autopilot.control.controller import Controller
from autopilot.control.demand import DemandBatch
from autopilot.control.mixers import MixBatch, Mixer, make_mixer
from autopilot.hal.frames import ActuatorFrame
from autopilot.nav_state import NavState
from autopilot.setpoint import Setpoint


class ControlChain:
    """A controller and a mixer of the same number of rows."""

    def __init__(self, controller: Controller, mixer: Mixer) -> None:
        if controller.n != mixer.n:
            raise ValueError(f"controller of {controller.n} rows, mixer of {mixer.n}")
        self.controller = controller
        self.mixer = mixer
        self.demand: DemandBatch | None = None  # the controller's demands of the last step

    @property
    def n(self) -> int:
        return self.controller.n

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget the state of the masked rows (or all): called on arming, rotors at rest."""
        self.controller.reset(rows)
        self.mixer.reset(rows, rotors_stopped=True)

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> MixBatch:
        """One step of dt_s (> 0) for every row: actuator frames for nav.t_us. Idle rows get
        their airframe's idle outputs and start afresh."""
        demand = self.controller.update_batch(setpoints, nav, dt_s)
        mixed = self.mixer.mix_batch(nav.t_us, demand, dt_s, setpoints.idle)
        self.controller.report_saturation(mixed.saturation)
        self.demand = demand
        return mixed

    def update(self, setpoint: Setpoint, nav: NavState, dt_s: float) -> ActuatorFrame:
        """update_batch for one vehicle: its actuator frame (t_us = nav.t_us, armed)."""
        if self.n != 1:
            raise ValueError(f"update() steps one vehicle; this chain has {self.n} rows")
        return self.update_batch(SetpointBatch.one(setpoint), NavBatch.one(nav), dt_s).frame(0)


def baseline_control(params: Mapping[str, float], n: int = 1) -> ControlChain:
    """The baseline cascaded PID and the mixer CA_AIRFRAME selects, n rows sharing params
    (which must hold CONTROL_PARAMS' names)."""
    from autopilot.control.cascaded_pid import CascadedPid

    controller = CascadedPid(params, n)
    return ControlChain(controller, make_mixer(params, n))
