"""The autopilot's flight control (pure core): the Controller interface, the baseline cascaded PID
and the coaxial mixer.

    from autopilot.control import CONTROL_PARAMS, CascadedPid, Controller
"""

from autopilot.control.cascaded_pid import CONTROL_PARAMS, CascadedPid
from autopilot.control.controller import Controller
from autopilot.control.mixer import MIXER_PARAMS, CoaxMixer, MixerDemand, MixerResult

__all__ = [
    "CONTROL_PARAMS",
    "MIXER_PARAMS",
    "CascadedPid",
    "CoaxMixer",
    "Controller",
    "MixerDemand",
    "MixerResult",
]
