"""The flight-log file format: record types, their fields and the header that describes them.

Layout (little-endian; docs/flightlog.md is the full description):

    magic  b"USFLOG\\x00\\x01"            8 bytes
    u32    header length H
    H bytes of UTF-8 JSON: format name, version, record types (id, name, size, fields with
           dtype, shape and units), the parameters at the start of the flight, metadata
    records, each: u8 type id, then that type's fixed-size payload

The reader builds its numpy dtypes from the header, not from this module, so a log stays readable
after the record types here change (fields added, new types).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAGIC = b"USFLOG\x00\x01"
FORMAT_NAME = "ultraswarm-flightlog"
FORMAT_VERSION = 1
EVENT_TEXT_LEN = 50
PARAM_NAME_LEN = 16
FAILSAFE_NAME_LEN = 16

# Setpoint.flags bits: which optional Setpoint fields were set (NaN alone cannot say it, since
# NaN components carry meaning inside a set position).
SP_POS, SP_VEL, SP_ACC, SP_YAW, SP_YAW_RATE, SP_ROLL, SP_PITCH, SP_THRUST, SP_IDLE = (
    1 << i for i in range(9)
)


@dataclass(frozen=True, slots=True)
class Field:
    name: str
    dtype: str  # numpy dtype string, little-endian
    shape: tuple[int, ...] = ()
    units: str = ""

    def to_json(self) -> dict[str, object]:
        return {
            "name": self.name,
            "dtype": self.dtype,
            "shape": list(self.shape),
            "units": self.units,
        }


@dataclass(frozen=True, slots=True)
class RecordType:
    type_id: int
    name: str
    fields: tuple[Field, ...]
    description: str

    @property
    def dtype(self) -> np.dtype:
        return dtype_from_fields([f.to_json() for f in self.fields])

    def to_json(self) -> dict[str, object]:
        return {
            "id": self.type_id,
            "name": self.name,
            "size": self.dtype.itemsize,
            "description": self.description,
            "fields": [f.to_json() for f in self.fields],
        }


def dtype_from_fields(fields: list[dict[str, object]]) -> np.dtype:
    """A packed numpy structured dtype from header field descriptions."""
    spec: list[tuple[str, str] | tuple[str, str, tuple[int, ...]]] = []
    for f in fields:
        raw_shape = f.get("shape", ())
        shape = tuple(int(n) for n in raw_shape) if isinstance(raw_shape, list | tuple) else ()
        name, dtype = str(f["name"]), str(f["dtype"])
        spec.append((name, dtype, shape) if shape else (name, dtype))
    return np.dtype(spec, align=False)


_T = Field("t_us", "<i8", (), "us")
V3 = (3,)

SENSORS = RecordType(
    1,
    "sensors",
    (
        _T,
        Field("frame", "<u4"),
        Field("gyro_frd_radps", "<f4", V3, "rad/s"),
        Field("accel_frd_mps2", "<f4", V3, "m/s^2"),
        Field("mag_frd_gauss", "<f4", V3, "gauss (NaN: not sampled)"),
        Field("sonar_range_m", "<f4", (), "m (NaN: none)"),
        Field("rotor_speed_radps", "<f4", (2,), "rad/s (upper, lower)"),
        Field("battery_voltage_v", "<f4", (), "V"),
        Field("battery_current_a", "<f4", (), "A"),
    ),
    "HAL SensorFrame, as received",
)
NAV = RecordType(
    2,
    "nav",
    (
        _T,
        Field("pos_ned_m", "<f4", V3, "m"),
        Field("vel_ned_mps", "<f4", V3, "m/s"),
        Field("q_ned_frd", "<f4", (4,), "quaternion w,x,y,z"),
        Field("euler_rad", "<f4", V3, "rad roll,pitch,yaw"),
        Field("omega_frd_radps", "<f4", V3, "rad/s"),
        Field("accel_ned_mps2", "<f4", V3, "m/s^2"),
        Field("gyro_bias_radps", "<f4", V3, "rad/s"),
        Field("accel_bias_mps2", "<f4", V3, "m/s^2"),
        Field("pos_var_m2", "<f4", V3, "m^2"),
        Field("vel_var_m2ps2", "<f4", V3, "m^2/s^2"),
        Field("att_var_rad2", "<f4", V3, "rad^2"),
        Field("converged", "u1"),
        Field("healthy", "u1"),
        Field("mocap_ratio", "<f4"),
        Field("mag_ratio", "<f4"),
        Field("sonar_ratio", "<f4"),
        Field("mocap_rejected", "<u4"),
        Field("mag_rejected", "<u4"),
        Field("sonar_rejected", "<u4"),
        Field("mocap_age_s", "<f4", (), "s"),
    ),
    "NavState with covariance diagonals and estimator health",
)
SETPOINT = RecordType(
    3,
    "setpoint",
    (
        _T,
        Field("flags", "<u2", (), "bit set per Setpoint field present (format.SP_*)"),
        Field("pos_ned_m", "<f4", V3, "m"),
        Field("vel_ned_mps", "<f4", V3, "m/s"),
        Field("accel_ned_mps2", "<f4", V3, "m/s^2"),
        Field("yaw_rad", "<f4", (), "rad"),
        Field("yaw_rate_radps", "<f4", (), "rad/s"),
        Field("roll_rad", "<f4", (), "rad"),
        Field("pitch_rad", "<f4", (), "rad"),
        Field("thrust_frac", "<f4", (), "0..1"),
    ),
    "Setpoint from the commander to the controller",
)
ACTUATORS = RecordType(
    4,
    "actuators",
    (
        _T,
        Field("motor_upper", "<f4", (), "0..1"),
        Field("motor_lower", "<f4", (), "0..1"),
        Field("servo_roll", "<f4", (), "-1..1"),
        Field("servo_pitch", "<f4", (), "-1..1"),
        Field("armed", "u1"),
    ),
    "HAL ActuatorFrame, as sent",
)
EVENT = RecordType(
    5,
    "event",
    (_T, Field("severity", "u1", (), "MAV_SEVERITY"), Field("text", f"S{EVENT_TEXT_LEN}")),
    "Commander events (STATUSTEXT): mode changes, failsafes, arming",
)
PARAM = RecordType(
    6,
    "param",
    (_T, Field("name", f"S{PARAM_NAME_LEN}"), Field("value", "<f8")),
    "A parameter change during the flight (the values at the start are in the header)",
)
STATUS = RecordType(
    7,
    "status",
    (
        _T,
        Field("custom_mode", "<u4", (), "PX4 layout"),
        Field("armed", "u1"),
        Field("landed", "u1", (), "MAV_LANDED_STATE"),
        Field("terminated", "u1"),
        Field("mission_current", "<i4"),
        Field("failsafe", f"S{FAILSAFE_NAME_LEN}"),
    ),
    "Commander decisions, written when mode, arming, landed state or failsafe change",
)
DROPPED = RecordType(
    8,
    "dropped",
    (_T, Field("total", "<u8", (), "records dropped so far")),
    "The writer fell behind and dropped records; t_us of the last record written before",
)

DEMAND = RecordType(
    9,
    "demand",
    (
        _T,
        Field("collective", "<f4", (), "thrust/hover thrust"),
        Field("yaw", "<f4", (), "-1..1, > 0 nose right"),
        Field("roll_cyclic", "<f4", (), "-1..1 of full tilt"),
        Field("pitch_cyclic", "<f4", (), "-1..1 of full tilt"),
    ),
    "The controller's demands to the airframe's mixer (autopilot.control.demand), in flight",
)

RECORD_TYPES: tuple[RecordType, ...] = (
    SENSORS,
    NAV,
    SETPOINT,
    ACTUATORS,
    EVENT,
    PARAM,
    STATUS,
    DROPPED,
    DEMAND,
)
