"""US_FLOCK_PARAMS <-> the parameter registry: the message's eight fields are eight registry
parameters (the same values PARAM_SET reads and writes), set all at once or not at all."""

from __future__ import annotations

import math

from autopilot.guidance.flocking import flock_params_problem
from autopilot.params import ParamError, ParamRegistry
from dialect import mavlink

# message field -> registry parameter
FIELDS = (
    ("separation_weight", "FLK_W_SEP"),
    ("alignment_weight", "FLK_W_ALI"),
    ("cohesion_weight", "FLK_W_COH"),
    ("offset_weight", "FLK_W_OFF"),
    ("separation_radius", "FLK_SEP_RAD"),
    ("neighbor_radius", "FLK_NB_RAD"),
    ("max_speed", "FLK_SPEED_MAX"),
    ("stale_timeout", "SEP_STALE_T"),
)


def flock_params_message(
    mav: mavlink.MAVLink, params: ParamRegistry, target_system: int = 0, target_component: int = 0
) -> mavlink.MAVLink_message:
    """The registry's values as US_FLOCK_PARAMS (addressed back to whoever asked)."""
    v = [params[name] for _field, name in FIELDS]
    return mav.us_flock_params_encode(
        v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], target_system, target_component
    )


def apply_flock_params(params: ParamRegistry, msg: mavlink.MAVLink_message) -> dict[str, float]:
    """Set the registry from one US_FLOCK_PARAMS; the values that changed. Raises ParamError
    (and changes nothing) when any value is NaN, out of its range, or the set does not hold
    together (flock_params_problem)."""
    values = {}
    for field, name in FIELDS:
        value = float(getattr(msg, field))
        if math.isnan(value):
            raise ParamError(f"{field} NaN refused")
        values[name] = params.spec(name).check(value)
    merged = {name: params[name] for name in params}
    merged.update(values)
    if why := flock_params_problem(merged):
        raise ParamError(why)
    changed = {n: v for n, v in values.items() if params[n] != v}
    params.update(values)
    return changed
