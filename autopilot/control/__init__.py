"""The autopilot's flight control (pure core), as stages for N rows at once (a vehicle is N = 1):
controller -> mixer -> actuators.

- autopilot.control.batch: the observation layout, NavBatch and SetpointBatch;
- autopilot.control.demand: the controller's output, ControlDemand / DemandBatch, and the
  mixer's Saturation flags that feed the controller's anti-windup;
- autopilot.control.controller: the Controller protocol and ControllerBase (single-vehicle
  calls as views of the batch calls);
- autopilot.control.cascaded_pid: the baseline CascadedPid;
- autopilot.control.mixers: one mixer per airframe (CoaxMixer, XCellMixer), chosen by
  CA_AIRFRAME;
- autopilot.control.chain: ControlChain (controller + mixer) and baseline_control().

    from autopilot.control import CONTROL_PARAMS, baseline_control
"""

from autopilot.control.batch import NavBatch, SetpointBatch
from autopilot.control.cascaded_pid import CASCADED_PID_PARAMS, CONTROL_PARAMS, CascadedPid
from autopilot.control.chain import ControlChain, baseline_control
from autopilot.control.controller import Controller, ControllerBase
from autopilot.control.demand import ControlDemand, DemandBatch, Saturation
from autopilot.control.mixers import (
    AIRFRAME_PARAMS,
    AIRFRAMES,
    COAX_MIXER_PARAMS,
    MIXER_PARAMS,
    XCELL_MIXER_PARAMS,
    CoaxMixer,
    MixBatch,
    Mixer,
    MixerResult,
    XCellMixer,
    make_mixer,
)

__all__ = [
    "AIRFRAMES",
    "AIRFRAME_PARAMS",
    "CASCADED_PID_PARAMS",
    "COAX_MIXER_PARAMS",
    "CONTROL_PARAMS",
    "MIXER_PARAMS",
    "XCELL_MIXER_PARAMS",
    "CascadedPid",
    "CoaxMixer",
    "ControlChain",
    "ControlDemand",
    "Controller",
    "ControllerBase",
    "DemandBatch",
    "MixBatch",
    "Mixer",
    "MixerResult",
    "NavBatch",
    "Saturation",
    "SetpointBatch",
    "XCellMixer",
    "baseline_control",
    "make_mixer",
]
