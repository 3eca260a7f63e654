"""MAVLink's integer wire units <-> SI, on the vehicle side: the one module that knows them.

MAVLink carries latitude/longitude as int32 1e-7 degrees, altitudes and local positions in some
messages as int32 millimetres, velocities as int16 cm/s, headings and yaw as centidegrees, times
as ms or us since boot. Everything inside the autopilot is SI (m, m/s, rad, s, us); every
conversion happens here so that a factor of 100 cannot hide in a message builder.
"""

from __future__ import annotations

import math

DEG_E7_PER_DEG = 1e7
MM_PER_M = 1000.0
CM_PER_M = 100.0
CDEG_PER_DEG = 100.0

PWM_MIN_US = 1000  # servo-style pulse widths (SERVO_OUTPUT_RAW): 1000..2000 us, 1500 centre
PWM_MAX_US = 2000

INT16_MAX = 32767
INT16_MIN = -32768
INT32_MAX = 2**31 - 1
INT32_MIN = -(2**31)
UINT16_MAX = 65535
UINT32_MAX = 2**32 - 1


def _clamped_int(value: float, lo: int, hi: int, what: str) -> int:
    if not math.isfinite(value):
        raise ValueError(f"{what}: {value} is not finite")
    return int(min(max(round(value), lo), hi))


def deg_e7_from_deg(deg: float) -> int:
    """Degrees -> int32 1e-7 degrees (lat/lon fields)."""
    return _clamped_int(deg * DEG_E7_PER_DEG, INT32_MIN, INT32_MAX, "lat/lon")


def deg_from_deg_e7(deg_e7: int) -> float:
    return deg_e7 / DEG_E7_PER_DEG


def mm_from_m(m: float) -> int:
    """Metres -> int32 millimetres (GLOBAL_POSITION_INT alt, GPS_GLOBAL_ORIGIN altitude)."""
    return _clamped_int(m * MM_PER_M, INT32_MIN, INT32_MAX, "altitude")


def m_from_mm(mm: int) -> float:
    return mm / MM_PER_M


def cm_from_m(m: float) -> int:
    """Metres -> uint16 centimetres (DISTANCE_SENSOR); clamps to the field."""
    return _clamped_int(m * CM_PER_M, 0, UINT16_MAX, "distance")


def m_from_cm(cm: float) -> float:
    return cm / CM_PER_M


def cmps_from_mps(mps: float) -> int:
    """m/s -> int16 cm/s (GLOBAL_POSITION_INT vx, vy, vz); clamps to the field."""
    return _clamped_int(mps * CM_PER_M, INT16_MIN, INT16_MAX, "velocity")


def mps_from_cmps(cmps: float) -> float:
    return cmps / CM_PER_M


def cdeg_from_rad(rad: float) -> int:
    """Radians -> centidegrees, unwrapped (signed, e.g. US_NEIGHBOR_LIST yaw), int16 range."""
    return _clamped_int(math.degrees(rad) * CDEG_PER_DEG, INT16_MIN, INT16_MAX, "angle")


def rad_from_cdeg(cdeg: float) -> float:
    return math.radians(cdeg / CDEG_PER_DEG)


def heading_cdeg_from_rad(yaw_rad: float) -> int:
    """Yaw (rad, any range) -> heading 0..35999 cdeg, clockwise from north (GLOBAL_POSITION_INT
    hdg). A non-finite yaw gives UINT16_MAX, MAVLink's 'unknown'."""
    if not math.isfinite(yaw_rad):
        return UINT16_MAX
    return round(math.degrees(yaw_rad) * CDEG_PER_DEG) % 36000


def heading_deg_from_rad(yaw_rad: float) -> int:
    """Yaw -> heading 0..359 whole degrees (VFR_HUD heading)."""
    return round(math.degrees(yaw_rad)) % 360 if math.isfinite(yaw_rad) else 0


def ms_from_us(t_us: int) -> int:
    """Vehicle time in us -> uint32 ms (time_boot_ms fields), wrapping as MAVLink expects."""
    return (int(t_us) // 1000) & UINT32_MAX


def s_from_us(t_us: int) -> float:
    return t_us * 1e-6


def us_from_s(t_s: float) -> int:
    return round(t_s * 1e6)


def mv_from_v(v: float) -> int:
    """Volts -> uint16 millivolts; NaN (no reading) gives UINT16_MAX, MAVLink's 'unknown'."""
    if not math.isfinite(v):
        return UINT16_MAX
    return _clamped_int(v * 1000.0, 0, UINT16_MAX - 1, "voltage")


def ca_from_a(a: float) -> int:
    """Amperes -> int16 centiamperes; NaN (no reading) gives -1, MAVLink's 'unknown'."""
    if not math.isfinite(a):
        return -1
    return _clamped_int(a * 100.0, 0, INT16_MAX, "current")


def pwm_us_from_fraction(frac: float) -> int:
    """0..1 (a motor command) -> 1000..2000 us; clamped, NaN reads as 0 (motor off)."""
    frac = 0.0 if frac != frac else min(max(frac, 0.0), 1.0)
    return round(PWM_MIN_US + frac * (PWM_MAX_US - PWM_MIN_US))


def pwm_us_from_signed(x: float) -> int:
    """-1..1 (a servo command) -> 1000..2000 us, 1500 centre; clamped, NaN reads as centre."""
    return pwm_us_from_fraction(0.5 if x != x else 0.5 + 0.5 * x)
