"""The GCS's one place for MAVLink's scaled integer units (mm, cm/s, 1e7 deg, cdeg, mV, cA ...).

Everything else in gcs/ works in SI units and calls these.
"""

from __future__ import annotations

import math
import struct

DEGE7_PER_DEG = 1e7
LOCAL_INT_PER_M = 1e4  # MISSION_ITEM_INT / COMMAND_INT x, y in local frames: metres * 1e4


def deg_from_dege7(value: int) -> float:
    """Degrees from degrees * 1e7 (GLOBAL_POSITION_INT.lat, MISSION_ITEM_INT.x in global frames)."""
    return value / DEGE7_PER_DEG


def dege7_from_deg(value_deg: float) -> int:
    """Degrees * 1e7, rounded to the nearest integer."""
    return round(value_deg * DEGE7_PER_DEG)


def m_from_mm(value_mm: float) -> float:
    return value_mm / 1000.0


def mps_from_cmps(value_cmps: float) -> float:
    return value_cmps / 100.0


def rad_from_cdeg(value_cdeg: float) -> float:
    return math.radians(value_cdeg / 100.0)


def volt_from_mv(value_mv: float) -> float:
    return value_mv / 1000.0


def amp_from_ca(value_ca: float) -> float:
    return value_ca / 100.0


def m_from_cm(value_cm: float) -> float:
    return value_cm / 100.0


def local_int_from_m(value_m: float) -> int:
    """MISSION_ITEM_INT x/y for local frames: metres * 1e4."""
    return round(value_m * LOCAL_INT_PER_M)


def m_from_local_int(value: int) -> float:
    return value / LOCAL_INT_PER_M


def s_from_ms(value_ms: float) -> float:
    return value_ms / 1000.0


def s_from_us(value_us: float) -> float:
    return value_us / 1e6


def float32(value: float) -> float:
    """value as a MAVLink REAL32 holds it."""
    return struct.unpack("<f", struct.pack("<f", value))[0]
