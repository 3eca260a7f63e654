"""Telemetry stream scheduling on the vehicle clock.

Each periodic message has an interval (us); `due(t_us)` returns the messages whose time has come.
Rates are adjustable with MAV_CMD_SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM. Because the clock
is the vehicle's (sim time in SITL), telemetry rates stay right at any speed-up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dialect import mavlink

# Default rates, Hz (docs/mavlink_contract.md "Sent by the vehicle").
DEFAULT_RATES_HZ: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 20.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 20.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 5.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: 5.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.2,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mavlink.MAVLINK_MSG_ID_CURRENT_MODE: 0.5,
    mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES_MONITOR: 0.3,
}

# Messages whose rate must not change: MAVSDK drops a system after 3 s without a heartbeat.
FIXED_RATE = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT})

# REQUEST_DATA_STREAM groups (MAV_DATA_STREAM) -> the messages ArduPilot puts in them.
DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: (mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR,),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mavlink.MAVLINK_MSG_ID_SYS_STATUS,
        mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
        mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    ),
    mavlink.MAV_DATA_STREAM_POSITION: (
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ),
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: (mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,),
    mavlink.MAV_DATA_STREAM_EXTRA1: (
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    ),
    mavlink.MAV_DATA_STREAM_EXTRA2: (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (
        mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
        mavlink.MAVLINK_MSG_ID_ODOMETRY,
    ),
}

MIN_INTERVAL_US = 5_000  # 200 Hz: faster than any consumer needs, and it keeps links sane
MAX_INTERVAL_US = 60_000_000


class StreamError(ValueError):
    """A stream request refused; nothing changed."""


@dataclass(slots=True)
class _Stream:
    interval_us: int  # 0: disabled
    next_us: int


class StreamScheduler:
    """Which periodic messages are due at a vehicle time."""

    def __init__(self) -> None:
        self._streams: dict[int, _Stream] = {
            msg_id: _Stream(self._interval_from_hz(hz), 0)
            for msg_id, hz in DEFAULT_RATES_HZ.items()
        }

    @staticmethod
    def _interval_from_hz(hz: float) -> int:
        return 0 if hz <= 0 else round(1e6 / hz)

    def streamable(self, msg_id: int) -> bool:
        return msg_id in self._streams

    def interval_us(self, msg_id: int) -> int:
        """Current interval; -1 when disabled (MESSAGE_INTERVAL's convention). StreamError when the
        message is not a stream of ours."""
        stream = self._streams.get(msg_id)
        if stream is None:
            raise StreamError(f"message {msg_id} is not streamed")
        return stream.interval_us if stream.interval_us > 0 else -1

    def set_interval(self, msg_id: int, interval_us: float, t_us: int) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 disables, 0 restores the default, else the
        interval in us."""
        if msg_id not in self._streams:
            raise StreamError(f"message {msg_id} is not streamed")
        if msg_id in FIXED_RATE:
            raise StreamError(f"message {msg_id} has a fixed rate")
        if not math.isfinite(interval_us):
            raise StreamError(f"interval {interval_us} is not finite")
        if interval_us == -1:
            new = 0
        elif interval_us == 0:
            new = self._interval_from_hz(DEFAULT_RATES_HZ[msg_id])
        elif MIN_INTERVAL_US <= interval_us <= MAX_INTERVAL_US:
            new = int(interval_us)
        else:
            raise StreamError(
                f"interval {interval_us:g} us outside {MIN_INTERVAL_US}..{MAX_INTERVAL_US}"
            )
        stream = self._streams[msg_id]
        stream.interval_us = new
        stream.next_us = t_us

    def set_group_rate(self, group: int, rate_hz: float, start: bool, t_us: int) -> None:
        """REQUEST_DATA_STREAM: a group (MAV_DATA_STREAM_ALL for every group) to rate_hz or off."""
        if group == mavlink.MAV_DATA_STREAM_ALL:
            ids = [i for g in DATA_STREAM_GROUPS.values() for i in g]
        elif group in DATA_STREAM_GROUPS:
            ids = list(DATA_STREAM_GROUPS[group])
        else:
            raise StreamError(f"data stream group {group} unknown")
        if not math.isfinite(rate_hz) or rate_hz < 0:
            raise StreamError(f"rate {rate_hz} Hz refused")
        for msg_id in ids:
            if not start or rate_hz == 0:
                self.set_interval(msg_id, -1, t_us)
            else:
                self.set_interval(
                    msg_id, min(max(1e6 / rate_hz, MIN_INTERVAL_US), MAX_INTERVAL_US), t_us
                )

    def trigger(self, msg_id: int, t_us: int) -> None:
        """Send this stream at the next `due` (on change), keeping its rate."""
        stream = self._streams.get(msg_id)
        if stream is not None and stream.interval_us > 0:
            stream.next_us = min(stream.next_us, t_us)

    def due(self, t_us: int) -> list[int]:
        """Message ids due at t_us, in a stable order; each advances by its interval. A stream that
        fell behind by more than one interval (a pause in the frames) restarts from t_us rather
        than bursting."""
        out = []
        for msg_id, stream in self._streams.items():
            if stream.interval_us > 0 and t_us >= stream.next_us:
                out.append(msg_id)
                stream.next_us += stream.interval_us
                if stream.next_us <= t_us:
                    stream.next_us = t_us + stream.interval_us
        return out
