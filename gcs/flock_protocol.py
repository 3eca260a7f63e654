"""The flock's MAVLink, GCS side: the wire names of its enums and the US_FLOCK_PARAMS exchange.

The fleet (gcs/fleet.py, flock_*) sends the rest, per vehicle with its own result:
start:   DO_SET_MODE FLOCK (each vehicle checks it may: armed, airborne, position, fresh data)
stop:    DO_SET_MODE HOLD
goal:    DO_REPOSITION to a vehicle in FLOCK: the flock's reference migrates there (one point
         for all: a reference, not a place each vehicle flies to, so no keep-out check; refused
         for a vehicle not in FLOCK, which would fly there itself)
offset:  MAV_CMD_US_FLOCK_OFFSET, each vehicle its own offset (a pattern gives them zero mean)
params:  US_FLOCK_PARAMS (here): read with REQUEST_MESSAGE, written whole (the vehicle answers
         with the values it holds; an answer that differs from what was sent is a refusal, and
         the vehicle's STATUSTEXT says why)

Typed against gcs/exchange.py, as the mission and parameter protocols are.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dialect import mavlink
from gcs.exchange import Exchange
from gcs.mavlink_units import float32
from gcs.results import VehicleResult, result_name

PARAM_FIELDS = (
    "separation_weight",
    "alignment_weight",
    "cohesion_weight",
    "offset_weight",
    "separation_radius",
    "neighbor_radius",
    "max_speed",
    "stale_timeout",
)
REFERENCES = {
    "centroid": mavlink.US_FLOCK_REFERENCE_CENTROID,
    "leader": mavlink.US_FLOCK_REFERENCE_LEADER,
}
YAW_POLICIES = {
    "hold": mavlink.US_FLOCK_YAW_POLICY_HOLD,
    "velocity": mavlink.US_FLOCK_YAW_POLICY_VELOCITY,
    "fixed": mavlink.US_FLOCK_YAW_POLICY_FIXED,
    "reference": mavlink.US_FLOCK_YAW_POLICY_REFERENCE,
}
STATE_NAMES = {
    mavlink.US_FLOCK_STATE_FLOCKING: "FLOCKING",
    mavlink.US_FLOCK_STATE_HOLD_STALE: "HOLD_STALE",
    mavlink.US_FLOCK_STATE_HOLD_NO_LEADER: "HOLD_NO_LEADER",
}


def _values_of(msg: Any) -> dict[str, float]:
    return {name: float(getattr(msg, name)) for name in PARAM_FIELDS}


def get_params(
    fleet: Exchange, sysid: int, *, timeout_s: float | None = None, retries: int | None = None
) -> VehicleResult:
    """The vehicle's US_FLOCK_PARAMS values (value: name -> float): REQUEST_MESSAGE, resent
    until the message comes; a COMMAND_ACK refusing the request ends it with that refusal."""
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    start_s = fleet.clock()
    compid = fleet.autopilot_compid(sysid)

    def answer(m: Any) -> bool:
        return m.get_type() == "US_FLOCK_PARAMS" or m.command == mavlink.MAV_CMD_REQUEST_MESSAGE

    with fleet.subscribe(sysid, ("US_FLOCK_PARAMS", "COMMAND_ACK")) as sub:
        for attempt in range(1, retries + 2):
            msg_id = float(mavlink.MAVLINK_MSG_ID_US_FLOCK_PARAMS)
            request = (msg_id, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            command = mavlink.MAV_CMD_REQUEST_MESSAGE
            sub.send(fleet.mav.command_long_encode(sysid, compid, command, attempt - 1, *request))
            deadline = fleet.clock() + timeout_s
            while (reply := sub.expect(answer, deadline - fleet.clock())) is not None:
                elapsed = fleet.clock() - start_s
                if reply.get_type() == "US_FLOCK_PARAMS":
                    values = _values_of(reply)
                    text = " ".join(f"{k}={v:g}" for k, v in values.items())
                    return VehicleResult(sysid, True, "ACCEPTED", attempt, elapsed, text, values)
                if reply.result != mavlink.MAV_RESULT_ACCEPTED:
                    status = result_name(reply.result)
                    return VehicleResult(sysid, False, status, attempt, elapsed, "REQUEST_MESSAGE")
    return VehicleResult(
        sysid, False, "TIMEOUT", retries + 1, fleet.clock() - start_s, "no US_FLOCK_PARAMS"
    )


def set_params(
    fleet: Exchange,
    sysid: int,
    values: Mapping[str, float],
    *,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    """Change some of the flock parameters: the rest are read first, then all are written in one
    US_FLOCK_PARAMS; ok when the vehicle answers with exactly the values sent."""
    unknown = sorted(set(values) - set(PARAM_FIELDS))
    if unknown:
        raise ValueError(f"unknown flock parameter(s) {unknown}; known: {', '.join(PARAM_FIELDS)}")
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    start_s = fleet.clock()
    current = get_params(fleet, sysid, timeout_s=timeout_s, retries=retries)
    if not current.ok:
        return current
    wanted = {**current.value, **{k: float(v) for k, v in values.items()}}
    compid = fleet.autopilot_compid(sysid)
    with fleet.subscribe(sysid, ("US_FLOCK_PARAMS",)) as sub:
        for attempt in range(1, retries + 2):
            sub.send(
                fleet.mav.us_flock_params_encode(
                    *(wanted[name] for name in PARAM_FIELDS), sysid, compid
                )
            )
            reply = sub.expect(lambda _m: True, timeout_s)
            if reply is None:
                continue
            got = _values_of(reply)
            elapsed = fleet.clock() - start_s
            if all(got[k] == float32(wanted[k]) for k in PARAM_FIELDS):
                return VehicleResult(sysid, True, "ACCEPTED", attempt, elapsed, "", got)
            changed = ", ".join(f"{k} {got[k]:g}" for k in values if got[k] != float32(wanted[k]))
            return VehicleResult(sysid, False, "REFUSED", attempt, elapsed, f"kept {changed}", got)
    return VehicleResult(
        sysid, False, "TIMEOUT", retries + 1, fleet.clock() - start_s, "no US_FLOCK_PARAMS answer"
    )
