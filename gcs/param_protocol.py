"""The MAVLink parameter protocol, GCS side. Values are REAL32 (docs/mavlink_contract.md).

list: PARAM_REQUEST_LIST -> PARAM_VALUE x count; gaps re-read by index
get:  PARAM_REQUEST_READ (by name) -> PARAM_VALUE
set:  PARAM_SET -> PARAM_VALUE echo; an echo with a different value is a refusal
"""

from __future__ import annotations

import math
import re
from typing import Any

from dialect import mavlink
from gcs.exchange import Exchange
from gcs.mavlink_units import float32
from gcs.results import VehicleResult

_NAME_RE = re.compile(r"^[A-Za-z0-9_]{1,16}$")


def check_name(name: str) -> bytes:
    """The 16-byte param_id field's content; ValueError for names MAVLink cannot carry."""
    if not _NAME_RE.match(name):
        raise ValueError(f"bad parameter name {name!r} (1-16 of A-Z a-z 0-9 _)")
    return name.encode("ascii")


def _named(name: str) -> Any:
    return lambda m: m.param_id == name


def get(
    fleet: Exchange,
    sysid: int,
    name: str,
    *,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    """Read one parameter by name; value is the float the vehicle holds."""
    pid = check_name(name)
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    compid = fleet.autopilot_compid(sysid)
    start = fleet.clock()
    with fleet.subscribe(sysid, ("PARAM_VALUE",)) as sub:
        for attempt in range(1, retries + 2):
            sub.send(fleet.mav.param_request_read_encode(sysid, compid, pid, -1))
            reply = sub.expect(_named(name), timeout_s)
            if reply is not None:
                return VehicleResult(
                    sysid,
                    True,
                    "ACCEPTED",
                    attempt,
                    fleet.clock() - start,
                    f"{name} = {reply.param_value:g}",
                    reply.param_value,
                )
    return VehicleResult(
        sysid, False, "TIMEOUT", retries + 1, fleet.clock() - start, f"no PARAM_VALUE for {name}"
    )


def set_value(
    fleet: Exchange,
    sysid: int,
    name: str,
    value: float,
    *,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    """Set one parameter. ok only when the vehicle echoes the value it was sent (as float32)."""
    pid = check_name(name)
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"parameter {name}: value {value} is not finite")
    want = float32(value)
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    compid = fleet.autopilot_compid(sysid)
    start = fleet.clock()
    with fleet.subscribe(sysid, ("PARAM_VALUE",)) as sub:
        for attempt in range(1, retries + 2):
            sub.send(
                fleet.mav.param_set_encode(sysid, compid, pid, value, mavlink.MAV_PARAM_TYPE_REAL32)
            )
            reply = sub.expect(_named(name), timeout_s)
            if reply is None:
                continue
            elapsed = fleet.clock() - start
            if reply.param_value == want:
                return VehicleResult(
                    sysid, True, "ACCEPTED", attempt, elapsed, f"{name} = {want:g}", want
                )
            return VehicleResult(
                sysid,
                False,
                "REJECTED",
                attempt,
                elapsed,
                f"{name} kept {reply.param_value:g} (asked {want:g})",
                reply.param_value,
            )
    return VehicleResult(
        sysid, False, "TIMEOUT", retries + 1, fleet.clock() - start, f"no PARAM_VALUE for {name}"
    )


def set_many(
    fleet: Exchange,
    sysid: int,
    values: dict[str, float],
    *,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    """Set several parameters one after another; value maps name -> VehicleResult."""
    for name, v in values.items():
        check_name(name)
        if not math.isfinite(float(v)):
            raise ValueError(f"parameter {name}: value {v} is not finite")
    start = fleet.clock()
    each = {
        name: set_value(fleet, sysid, name, v, timeout_s=timeout_s, retries=retries)
        for name, v in values.items()
    }
    failed = [n for n, r in each.items() if not r.ok]
    attempts = sum(r.attempts for r in each.values())
    detail = f"{len(each) - len(failed)}/{len(each)} set" + (
        f"; failed: {', '.join(failed)}" if failed else ""
    )
    status = "ACCEPTED" if not failed else "PARTIAL"
    return VehicleResult(sysid, not failed, status, attempts, fleet.clock() - start, detail, each)


def fetch_all(
    fleet: Exchange, sysid: int, *, timeout_s: float | None = None, retries: int | None = None
) -> VehicleResult:
    """Every parameter of one vehicle; value maps name -> float, in index order."""
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    compid = fleet.autopilot_compid(sysid)
    start = fleet.clock()
    by_index: dict[int, tuple[str, float]] = {}
    count: int | None = None
    sends = 0
    with fleet.subscribe(sysid, ("PARAM_VALUE",)) as sub:
        sub.send(fleet.mav.param_request_list_encode(sysid, compid))
        sends += 1
        misses = 0
        while count is None or len(by_index) < count:
            msg = sub.get(timeout_s)
            if msg is not None:
                misses = 0
                count = msg.param_count
                if 0 <= msg.param_index < 0xFFFF:
                    by_index[msg.param_index] = (msg.param_id, msg.param_value)
                continue
            misses += 1
            if misses > retries:
                break
            if count is None:
                sub.send(fleet.mav.param_request_list_encode(sysid, compid))
                sends += 1
            else:
                # The stream went quiet with gaps: ask for the missing ones by index.
                for index in sorted(set(range(count)) - set(by_index)):
                    sub.send(fleet.mav.param_request_read_encode(sysid, compid, b"", index))
                    sends += 1
    elapsed = fleet.clock() - start
    values = {name: value for _, (name, value) in sorted(by_index.items())}
    if count is not None and len(by_index) >= count:
        return VehicleResult(sysid, True, "ACCEPTED", sends, elapsed, f"{count} parameters", values)
    status = "TIMEOUT" if count is None else "INCOMPLETE"
    return VehicleResult(
        sysid, False, status, sends, elapsed, f"{len(by_index)}/{count or '?'} parameters", values
    )
