"""A passive MAVLink listener for interop tests: what the vehicle reported, on its own clock.

The vehicle streams MAVLink to every configured GCS port. While a foreign tool (MAVSDK, MAVProxy)
drives the vehicle on one port, a `VehicleObserver` listens on another and records the reports
the tests judge by: LOCAL_POSITION_NED, HEARTBEAT (armed, mode), EXTENDED_SYS_STATE,
MISSION_ITEM_REACHED, STATUSTEXT, GPS_GLOBAL_ORIGIN, HOME_POSITION, ATTITUDE. It never sends
anything, so it cannot help the tool under test.

Vehicle time: `vehicle_time_s` is the latest `time_boot_ms` seen in any message, in
seconds of the vehicle's clock (simulated time in SITL). Heartbeats carry no time, so each recorded
heartbeat is stamped with the vehicle time last seen before it.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from dialect import mavlink, mavutil_connection

# An identity nobody else uses; it is never sent, but pymavlink needs one for its parser.
OBSERVER_SYSID = 249
OBSERVER_COMPID = 158

RECORDED = frozenset(
    {
        "HEARTBEAT",
        "LOCAL_POSITION_NED",
        "EXTENDED_SYS_STATE",
        "MISSION_ITEM_REACHED",
        "MISSION_CURRENT",
        "STATUSTEXT",
        "GPS_GLOBAL_ORIGIN",
        "HOME_POSITION",
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "COMMAND_ACK",
        "POSITION_TARGET_LOCAL_NED",
        "SYS_STATUS",
        "PARAM_VALUE",
    }
)


@dataclass(frozen=True, slots=True)
class Report:
    """One message as received: vehicle time (s) when it was seen, wall time (s, monotonic)."""

    vehicle_time_s: float
    wall_s: float
    msg: Any


@dataclass
class _Store:
    by_type: dict[str, list[Report]] = field(default_factory=dict)
    vehicle_time_s: float = float("nan")


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode in PX4's layout (docs/mavlink_contract.md "Identity")."""
    return main_mode << 16 | sub_mode << 24


class VehicleObserver:
    """Listens on udpin:127.0.0.1:<port> for one vehicle (`sysid`, component 1) in a thread.

    Use as a context manager. All accessors are thread-safe snapshots.
    """

    def __init__(self, port: int, sysid: int = 1) -> None:
        self.port = port
        self.sysid = sysid
        self._store = _Store()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._conn = mavutil_connection(
            f"udpin:127.0.0.1:{port}",
            source_system=OBSERVER_SYSID,
            source_component=OBSERVER_COMPID,
        )
        self._thread = threading.Thread(target=self._run, name=f"observer:{port}", daemon=True)

    def __enter__(self) -> VehicleObserver:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._conn.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != 1:
                continue
            mtype = msg.get_type()
            with self._lock:
                # Only time_boot_ms: time_usec fields mix boot time and Unix time by message.
                t_ms = getattr(msg, "time_boot_ms", None)
                if t_ms is not None:
                    self._store.vehicle_time_s = t_ms / 1000.0
                if mtype in RECORDED:
                    self._store.by_type.setdefault(mtype, []).append(
                        Report(self._store.vehicle_time_s, time.monotonic(), msg)
                    )

    # ----- snapshots -----

    @property
    def vehicle_time_s(self) -> float:
        with self._lock:
            return self._store.vehicle_time_s

    def reports(self, mtype: str, since_vehicle_s: float = float("-inf")) -> list[Report]:
        with self._lock:
            return [
                r for r in self._store.by_type.get(mtype, []) if r.vehicle_time_s >= since_vehicle_s
            ]

    def latest(self, mtype: str) -> Any | None:
        with self._lock:
            recs = self._store.by_type.get(mtype)
            return recs[-1].msg if recs else None

    def armed(self) -> bool | None:
        hb = self.latest("HEARTBEAT")
        if hb is None:
            return None
        return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def custom_mode(self) -> int | None:
        hb = self.latest("HEARTBEAT")
        return None if hb is None else int(hb.custom_mode)

    def landed_state(self) -> int | None:
        ess = self.latest("EXTENDED_SYS_STATE")
        return None if ess is None else int(ess.landed_state)

    def require(self, mtype: str) -> Any:
        """The latest message of `mtype`; AssertionError when none has arrived yet."""
        msg = self.latest(mtype)
        if msg is None:
            raise AssertionError(f"no {mtype} from the vehicle yet; {self.describe()}")
        return msg

    def position_ned_m(self) -> tuple[float, float, float]:
        """Latest LOCAL_POSITION_NED (x, y, z) in m; NaNs before the first, so that comparisons
        in wait predicates are simply False."""
        lp = self.latest("LOCAL_POSITION_NED")
        if lp is None:
            return (math.nan, math.nan, math.nan)
        return (float(lp.x), float(lp.y), float(lp.z))

    def reached_seqs(self, since_vehicle_s: float = float("-inf")) -> list[int]:
        return [int(r.msg.seq) for r in self.reports("MISSION_ITEM_REACHED", since_vehicle_s)]

    def status_texts(self) -> list[str]:
        return [str(r.msg.text) for r in self.reports("STATUSTEXT")]

    # ----- waiting -----

    def wait_for(
        self, what: str, predicate: Callable[[VehicleObserver], bool], timeout_wall_s: float
    ) -> None:
        """Poll `predicate(self)` until true; AssertionError naming `what` and the vehicle's last
        state after `timeout_wall_s` of wall time (a guard only: tests judge on vehicle time)."""
        deadline = time.monotonic() + timeout_wall_s
        while time.monotonic() < deadline:
            if predicate(self):
                return
            time.sleep(0.05)
        raise AssertionError(
            f"timed out ({timeout_wall_s:g} s wall) waiting for {what}; {self.describe()}"
        )

    def wait_vehicle_time(self, duration_s: float, timeout_wall_s: float) -> float:
        """Wait until the vehicle's clock has advanced by `duration_s`; returns the new time (s)."""
        start = self.vehicle_time_s
        self.wait_for(
            f"{duration_s:g} s of vehicle time",
            lambda o: o.vehicle_time_s >= start + duration_s,
            timeout_wall_s,
        )
        return self.vehicle_time_s

    def describe(self) -> str:
        """The vehicle's last reported state, for failure messages."""
        pos_s = "({:.2f}, {:.2f}, {:.2f}) m".format(*self.position_ned_m())
        texts = self.status_texts()[-6:]
        return (
            f"vehicle t={self.vehicle_time_s:.2f} s, armed={self.armed()}, "
            f"custom_mode={self.custom_mode()}, landed_state={self.landed_state()}, "
            f"LOCAL_POSITION_NED={pos_s}, reached={self.reached_seqs()}, last STATUSTEXT={texts}"
        )
