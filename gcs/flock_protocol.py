"""The flock's MAVLink, GCS side: start, stop, goal, offsets and parameters, per-vehicle results.

start:   DO_SET_MODE FLOCK (each vehicle checks it may: armed, airborne, position, fresh data)
stop:    DO_SET_MODE HOLD
goal:    DO_REPOSITION to a vehicle in FLOCK: the flock's reference migrates there (one point
         for all: a reference, not a place each vehicle flies to, so no keep-out check; refused
         here for a vehicle not in FLOCK, which would fly there itself)
offset:  MAV_CMD_US_FLOCK_OFFSET, each vehicle its own offset (a pattern gives them zero mean)
params:  US_FLOCK_PARAMS: read with REQUEST_MESSAGE, written whole (the vehicle answers with the
         values it holds; an answer that differs from what was sent is a refusal, and the
         vehicle's STATUSTEXT says why)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from dialect import mavlink
from gcs.fleet import float32
from gcs.results import VehicleResult

if TYPE_CHECKING:
    from gcs.fleet import Fleet, Target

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


def start(
    fleet: Fleet, target: Target, goal_ned_m: Sequence[float] | None = None
) -> dict[int, VehicleResult]:
    """FLOCK on every target; with a goal, then the goal for those that entered it."""
    results = fleet.set_mode(target, "FLOCK")
    if goal_ned_m is None:
        return results
    flocking = [i for i, r in results.items() if r.ok]
    moved = goal(fleet, flocking, goal_ned_m, wait_mode_s=fleet.timeout_s * 3) if flocking else {}
    return {**results, **moved}


def stop(fleet: Fleet, target: Target) -> dict[int, VehicleResult]:
    return fleet.set_mode(target, "HOLD")


def goal(
    fleet: Fleet, target: Target, goal_ned_m: Sequence[float], wait_mode_s: float = 0.0
) -> dict[int, VehicleResult]:
    """Move the flock's goal (DO_REPOSITION) on every target that flies FLOCK."""
    ids = fleet.resolve_targets(target)
    if wait_mode_s > 0.0:
        fleet.wait_until(ids, lambda st: st.mode_name == "FLOCK", wait_mode_s)
    states = fleet.states()
    not_flocking = {
        i: VehicleResult(i, False, "REFUSED", 0, 0.0, "not in FLOCK: it would fly there itself")
        for i in ids
        if i not in states or states[i].mode_name != "FLOCK"
    }
    ready = [i for i in ids if i not in not_flocking]
    moved = fleet.goto(ready, goal_ned_m, force=True) if ready else {}
    return dict(sorted({**not_flocking, **moved}.items()))


def offset(
    fleet: Fleet,
    offsets_ned_m: Mapping[int, Sequence[float]],
    reference: str = "centroid",
    leader_sysid: int = 0,
    yaw_policy: str = "hold",
    yaw_deg: float = 0.0,
    **kw: Any,
) -> dict[int, VehicleResult]:
    """MAV_CMD_US_FLOCK_OFFSET to each vehicle with its own offset (arena NED, m)."""
    if reference not in REFERENCES:
        raise ValueError(f"reference {reference!r}: use {' or '.join(REFERENCES)}")
    if yaw_policy not in YAW_POLICIES:
        raise ValueError(f"yaw policy {yaw_policy!r}: use one of {', '.join(YAW_POLICIES)}")
    for sysid, off in offsets_ned_m.items():
        if len(off) != 3 or not all(math.isfinite(float(v)) for v in off):
            raise ValueError(f"offset {tuple(off)} for vehicle {sysid} must be three numbers")
    ref = REFERENCES[reference]
    leader = float(leader_sysid) if ref == mavlink.US_FLOCK_REFERENCE_LEADER else 0.0
    policy = YAW_POLICIES[yaw_policy]

    def one(sysid: int) -> VehicleResult:
        n, e, d = (float(v) for v in offsets_ned_m[sysid])
        params = (float(ref), leader, float(policy), float(yaw_deg), n, e, d)

        def build(s: int, confirmation: int) -> Any:
            return fleet.mav.command_long_encode(
                s, fleet._autopilot_compid(s), mavlink.MAV_CMD_US_FLOCK_OFFSET, confirmation,
                *params,
            )  # fmt: skip

        return fleet._command(
            sysid, mavlink.MAV_CMD_US_FLOCK_OFFSET, build, kw.get("timeout_s"), kw.get("retries")
        )

    return fleet.for_each(sorted(offsets_ned_m), one)


def _values_of(msg: Any) -> dict[str, float]:
    return {name: float(getattr(msg, name)) for name in PARAM_FIELDS}


def get_params(
    fleet: Fleet, sysid: int, *, timeout_s: float | None = None, retries: int | None = None
) -> VehicleResult:
    """The vehicle's US_FLOCK_PARAMS values (value: name -> float)."""
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    start_s = fleet.clock()
    with fleet.subscribe(sysid, ("US_FLOCK_PARAMS",)) as sub:
        ask = fleet.command_long(
            sysid,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
            (mavlink.MAVLINK_MSG_ID_US_FLOCK_PARAMS,),
            timeout_s=timeout_s,
            retries=retries,
        )[sysid]
        if not ask.ok:
            return VehicleResult(sysid, False, ask.status, ask.attempts, ask.elapsed_s, ask.detail)
        reply = sub.expect(lambda _m: True, timeout_s)
    if reply is None:
        return VehicleResult(
            sysid, False, "TIMEOUT", ask.attempts, fleet.clock() - start_s, "no US_FLOCK_PARAMS"
        )
    values = _values_of(reply)
    text = " ".join(f"{k}={v:g}" for k, v in values.items())
    return VehicleResult(
        sysid, True, "ACCEPTED", ask.attempts, fleet.clock() - start_s, text, values
    )


def set_params(
    fleet: Fleet,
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
    compid = fleet._autopilot_compid(sysid)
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
