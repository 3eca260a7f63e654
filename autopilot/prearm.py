"""Prearm checks: the reasons a vehicle may not arm, each a short STATUSTEXT ("PREARM: ...").

Pure: the checks see the latest estimate, the battery voltage and the failsafe state. Mode-specific
rules (which modes allow arming, manual sticks) are the commander's, since they depend on it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np

from autopilot.failsafe import FailsafeConfig, fence_breach
from autopilot.nav_state import NavState
from autopilot.params import ParamGroup, ParamSpec
from flightcore.finite import all_finite

PREARM_PARAMS = ParamGroup(
    ParamSpec("BAT_ARM_V", 3.7, 2.5, 4.3, "V", "Cell voltage needed to arm"),
    ParamSpec("COM_ARM_POS_SD", 0.1, 0.001, 5.0, "m", "Largest position std-dev to arm"),
)


def prearm_failures(
    nav: NavState | None,
    battery_voltage_v: float,
    active_failsafes: Iterable[str],
    p: Mapping[str, float],
    terminated: bool = False,
    fence: FailsafeConfig | None = None,
) -> tuple[str, ...]:
    """All reasons not to arm now, most basic first; () when arming is allowed.

    battery_voltage_v: pack voltage (NaN: not measured, refused while BAT_N_CELLS > 0).
    active_failsafes: names of failsafes in effect.
    fence: the failsafe configuration already built from p (saves building it again).
    """
    failures: list[str] = []
    if terminated:
        failures.append("PREARM: flight terminated")
    if nav is None:
        failures.append("PREARM: no estimate")
        return tuple(failures)
    health = nav.health
    if not (all_finite(nav.omega_frd_radps) and all_finite(nav.accel_ned_mps2)):
        failures.append("PREARM: IMU data missing")
    if not health.converged:
        failures.append("PREARM: estimator not converged")
    if not health.healthy:
        failures.append("PREARM: estimator unhealthy")
    if not health.mocap_age_s <= p["COM_MOCAP_LOSS_T"]:
        failures.append("PREARM: mocap stale")
    pos_var_m2 = np.asarray(nav.pos_var_m2, dtype=float)
    pos_sd = math.sqrt(float(pos_var_m2.max())) if all_finite(pos_var_m2) else math.inf
    if not pos_sd <= p["COM_ARM_POS_SD"]:
        failures.append("PREARM: position uncertain")
    cells = round(p["BAT_N_CELLS"])
    if cells > 0:
        if not math.isfinite(battery_voltage_v):
            failures.append("PREARM: battery not measured")
        elif battery_voltage_v / cells < p["BAT_ARM_V"]:
            failures.append(f"PREARM: battery low {battery_voltage_v:.2f}V")
    failures.extend(f"PREARM: failsafe {name}" for name in active_failsafes)
    if fence_breach(nav.pos_ned_m, fence or FailsafeConfig.from_params(p)):
        failures.append("PREARM: outside arena")
    return tuple(failures)
