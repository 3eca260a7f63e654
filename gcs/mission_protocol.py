"""The MAVLink mission protocol, GCS side (MISSION_INT flavour, with legacy MISSION_REQUEST
answered too).

    upload:   MISSION_COUNT -> (MISSION_REQUEST_INT seq <- MISSION_ITEM_INT seq) x N -> MISSION_ACK
    download: MISSION_REQUEST_LIST -> MISSION_COUNT, (MISSION_REQUEST_INT -> MISSION_ITEM_INT) x N,
              MISSION_ACK
    clear:    MISSION_CLEAR_ALL -> MISSION_ACK

Each step waits `timeout_s` and resends its last message up to `retries` times, as the protocol
says. The vehicle drives the upload: a lost item is recovered on its own, by the vehicle asking
for it again (or by our resend of it), never by starting the transfer over; MISSION_COUNT is sent
again only while no item has been asked for yet. The result says how many items were asked for
again, beside the attempts (our own resends) and the time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from dialect import mavlink
from gcs.exchange import Exchange
from gcs.files.mission_item import MissionItem
from gcs.results import VehicleResult, result_name

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def _for_us(fleet: Exchange, mission_type: int):
    def check(m: Any) -> bool:
        return (
            getattr(m, "target_system", 0) in (0, fleet.sysid)
            and getattr(m, "mission_type", MISSION) == mission_type
        )

    return check


def _item_int(
    fleet: Exchange, sysid: int, compid: int, seq: int, it: MissionItem, mtype: int
) -> Any:
    x, y, z = it.to_int_fields()
    p1, p2, p3, p4 = it.params[:4]
    return fleet.mav.mission_item_int_encode(
        sysid,
        compid,
        seq,
        it.frame,
        it.command,
        int(it.current),
        int(it.autocontinue),
        p1,
        p2,
        p3,
        p4,
        x,
        y,
        z,
        mtype,
    )


def _item_float(
    fleet: Exchange, sysid: int, compid: int, seq: int, it: MissionItem, mtype: int
) -> Any:
    p = [0.0 if math.isnan(v) and i in (4, 5) else v for i, v in enumerate(it.params)]
    return fleet.mav.mission_item_encode(
        sysid, compid, seq, it.frame, it.command, int(it.current), int(it.autocontinue), *p, mtype
    )


def upload(
    fleet: Exchange,
    sysid: int,
    items: Sequence[MissionItem],
    *,
    mission_type: int = MISSION,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    """Upload items (seq = list position) to one vehicle. ok when the vehicle ACKs ACCEPTED after
    requesting every item."""
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    compid = fleet.autopilot_compid(sysid)
    n = len(items)
    start = fleet.clock()
    sends = 1  # attempts: the first try plus every resend after a timeout
    requested: set[int] = set()
    requests = 0  # MISSION_REQUEST(_INT)s answered, re-requests of lost items included
    mine = _for_us(fleet, mission_type)
    with fleet.subscribe(sysid, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")) as sub:
        last = fleet.mav.mission_count_encode(sysid, compid, n, mission_type)
        sub.send(last)
        misses = 0
        waiting_for = "the first MISSION_REQUEST_INT" if n else "MISSION_ACK"
        while True:
            msg = sub.expect(mine, timeout_s)
            elapsed = fleet.clock() - start
            if msg is None:
                misses += 1
                if misses > retries:
                    return VehicleResult(
                        sysid,
                        False,
                        "TIMEOUT",
                        sends,
                        elapsed,
                        f"no answer waiting for {waiting_for} ({len(requested)}/{n} items sent)",
                    )
                sub.send(last)
                sends += 1  # a resend after a timeout
                continue
            misses = 0
            if msg.get_type() == "MISSION_ACK":
                ok = msg.type == mavlink.MAV_MISSION_ACCEPTED
                if ok and len(requested) < n:
                    return VehicleResult(
                        sysid,
                        False,
                        "REJECTED",
                        sends,
                        elapsed,
                        f"ACCEPTED after only {len(requested)}/{n} items were requested",
                    )
                name = result_name(msg.type, "MAV_MISSION_RESULT")
                again = requests - len(requested)
                detail = f"{n} items" + (f", {again} asked for again" if again else "")
                return VehicleResult(sysid, ok, name, sends, elapsed, detail, n)
            seq = msg.seq
            if not 0 <= seq < n:
                return VehicleResult(
                    sysid, False, "ERROR", sends, elapsed, f"vehicle asked for item {seq} of {n}"
                )
            build = _item_int if msg.get_type() == "MISSION_REQUEST_INT" else _item_float
            last = build(fleet, sysid, compid, seq, items[seq], mission_type)
            requested.add(seq)
            requests += 1
            waiting_for = f"the request after item {seq}"
            sub.send(last)


def download(
    fleet: Exchange,
    sysid: int,
    *,
    mission_type: int = MISSION,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    """Download one vehicle's mission; value is the list of MissionItem."""
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    compid = fleet.autopilot_compid(sysid)
    start = fleet.clock()
    sends = 1  # attempts: the first try plus every resend after a timeout
    mine = _for_us(fleet, mission_type)
    with fleet.subscribe(sysid, ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK")) as sub:

        def ask(request: Any, accept: Any, what: str) -> Any:
            nonlocal sends
            for attempt in range(retries + 1):
                sub.send(request)
                sends += 1 if attempt else 0
                reply = sub.expect(
                    lambda m: mine(m) and (accept(m) or m.get_type() == "MISSION_ACK"), timeout_s
                )
                if reply is not None:
                    return reply
            raise TimeoutError(what)

        try:
            reply = ask(
                fleet.mav.mission_request_list_encode(sysid, compid, mission_type),
                lambda m: m.get_type() == "MISSION_COUNT",
                "MISSION_COUNT",
            )
            if reply.get_type() == "MISSION_ACK":
                return VehicleResult(
                    sysid,
                    False,
                    result_name(reply.type, "MAV_MISSION_RESULT"),
                    sends,
                    fleet.clock() - start,
                    "refused the download",
                )
            items = []
            for seq in range(reply.count):
                item = ask(
                    fleet.mav.mission_request_int_encode(sysid, compid, seq, mission_type),
                    lambda m, s=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == s,
                    f"MISSION_ITEM_INT {seq}",
                )
                if item.get_type() == "MISSION_ACK":
                    return VehicleResult(
                        sysid,
                        False,
                        result_name(item.type, "MAV_MISSION_RESULT"),
                        sends,
                        fleet.clock() - start,
                        f"aborted at item {seq}",
                    )
                items.append(
                    MissionItem.from_int_fields(
                        item.command,
                        item.frame,
                        (item.param1, item.param2, item.param3, item.param4),
                        item.x,
                        item.y,
                        item.z,
                        bool(item.autocontinue),
                        bool(item.current),
                    )
                )
        except TimeoutError as exc:
            return VehicleResult(
                sysid, False, "TIMEOUT", sends, fleet.clock() - start, f"no {exc} received"
            )
        sub.send(
            fleet.mav.mission_ack_encode(sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        )
        return VehicleResult(
            sysid, True, "ACCEPTED", sends, fleet.clock() - start, f"{len(items)} items", items
        )


def clear(
    fleet: Exchange,
    sysid: int,
    *,
    mission_type: int = MISSION,
    timeout_s: float | None = None,
    retries: int | None = None,
) -> VehicleResult:
    timeout_s = fleet.timeout_s if timeout_s is None else timeout_s
    retries = fleet.retries if retries is None else retries
    compid = fleet.autopilot_compid(sysid)
    start = fleet.clock()
    mine = _for_us(fleet, mission_type)
    with fleet.subscribe(sysid, ("MISSION_ACK",)) as sub:
        for attempt in range(1, retries + 2):
            sub.send(fleet.mav.mission_clear_all_encode(sysid, compid, mission_type))
            ack = sub.expect(mine, timeout_s)
            if ack is not None:
                return VehicleResult(
                    sysid,
                    ack.type == mavlink.MAV_MISSION_ACCEPTED,
                    result_name(ack.type, "MAV_MISSION_RESULT"),
                    attempt,
                    fleet.clock() - start,
                )
    return VehicleResult(
        sysid, False, "TIMEOUT", retries + 1, fleet.clock() - start, "no MISSION_ACK"
    )
