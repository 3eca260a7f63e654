"""The HAL wire format: SensorFrame <-> HIL_SENSOR + DISTANCE_SENSOR + US_HAL_FRAME, and
ActuatorFrame <-> HIL_ACTUATOR_CONTROLS (see dialect/ultraswarm.xml, US_HAL_FRAME).

A sensor frame travels as one burst: the readings first, US_HAL_FRAME last. `SensorFrameAssembler`
collects the readings and yields the frame when its US_HAL_FRAME arrives.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from autopilot.hal.frames import HAL_VERSION, ActuatorFrame, SensorFrame
from dialect import mavlink

SONAR_MIN_CM = 3
SONAR_MAX_CM = 600

_HIL_IMU = (
    mavlink.HIL_SENSOR_UPDATED_XACC
    | mavlink.HIL_SENSOR_UPDATED_YACC
    | mavlink.HIL_SENSOR_UPDATED_ZACC
    | mavlink.HIL_SENSOR_UPDATED_XGYRO
    | mavlink.HIL_SENSOR_UPDATED_YGYRO
    | mavlink.HIL_SENSOR_UPDATED_ZGYRO
)
_HIL_MAG = (
    mavlink.HIL_SENSOR_UPDATED_XMAG
    | mavlink.HIL_SENSOR_UPDATED_YMAG
    | mavlink.HIL_SENSOR_UPDATED_ZMAG
)


def encode_sensor_frame(mav: mavlink.MAVLink, frame: SensorFrame) -> bytes:
    """The frame as one burst of MAVLink 2 packets, ready for one datagram or serial write."""
    sensors = mavlink.US_HAL_SENSORS_IMU | mavlink.US_HAL_SENSORS_ROTOR_SPEED
    fields = _HIL_IMU
    mag: Any = (0.0, 0.0, 0.0)
    if frame.mag_frd_gauss is not None:
        mag = frame.mag_frd_gauss
        fields |= _HIL_MAG
        sensors |= mavlink.US_HAL_SENSORS_MAG
    g, a = frame.gyro_frd_radps, frame.accel_frd_mps2
    out = mav.hil_sensor_encode(
        frame.t_us,
        a[0],
        a[1],
        a[2],
        g[0],
        g[1],
        g[2],
        mag[0],
        mag[1],
        mag[2],
        0.0,
        0.0,
        0.0,
        0.0,
        fields,
        0,
    ).pack(mav)
    if frame.sonar_range_m is not None:
        sensors |= mavlink.US_HAL_SENSORS_SONAR
        range_cm = round(min(max(frame.sonar_range_m * 100.0, 0.0), 65535.0))
        out += mav.distance_sensor_encode(
            frame.t_us // 1000 & 0xFFFFFFFF,
            SONAR_MIN_CM,
            SONAR_MAX_CM,
            range_cm,
            mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND,
            0,
            mavlink.MAV_SENSOR_ROTATION_PITCH_270,
            0,
        ).pack(mav)
    if not math.isnan(frame.battery_voltage_v):
        sensors |= mavlink.US_HAL_SENSORS_BATTERY
    out += mav.us_hal_frame_encode(
        frame.t_us,
        frame.frame & 0xFFFFFFFF,
        frame.rotor_speed_radps[0],
        frame.rotor_speed_radps[1],
        frame.battery_voltage_v,
        frame.battery_current_a,
        sensors,
        HAL_VERSION,
    ).pack(mav)
    return out


class SensorFrameAssembler:
    """Turns the HAL's message stream back into SensorFrames."""

    def __init__(self) -> None:
        self._imu: Any = None  # the frame's HIL_SENSOR, until its US_HAL_FRAME
        self._sonar_m: float | None = None

    def add(self, msg: Any) -> SensorFrame | None:
        """Feed one parsed message; returns the frame it completes, if any."""
        kind = msg.get_type()
        if kind == "HIL_SENSOR":
            self._imu = msg
        elif kind == "DISTANCE_SENSOR":
            # 0 or max range means no echo.
            d = msg.current_distance
            self._sonar_m = d / 100.0 if msg.min_distance <= d < msg.max_distance else None
        elif kind == "US_HAL_FRAME":
            if msg.version != HAL_VERSION:
                raise ValueError(f"HAL version {msg.version}, this autopilot speaks {HAL_VERSION}")
            imu, self._imu = self._imu, None
            sonar, self._sonar_m = self._sonar_m, None
            if imu is None or imu.time_usec != msg.time_usec:
                raise ValueError(f"HAL frame {msg.frame} at {msg.time_usec} us has no HIL_SENSOR")
            has = msg.sensors
            mag = None
            if has & mavlink.US_HAL_SENSORS_MAG:
                mag = np.array([imu.xmag, imu.ymag, imu.zmag])
            return SensorFrame(
                t_us=msg.time_usec,
                frame=msg.frame,
                gyro_frd_radps=np.array([imu.xgyro, imu.ygyro, imu.zgyro]),
                accel_frd_mps2=np.array([imu.xacc, imu.yacc, imu.zacc]),
                mag_frd_gauss=mag,
                sonar_range_m=sonar if has & mavlink.US_HAL_SENSORS_SONAR else None,
                rotor_speed_radps=(msg.rotor_speed_upper, msg.rotor_speed_lower),
                battery_voltage_v=msg.battery_voltage
                if has & mavlink.US_HAL_SENSORS_BATTERY
                else float("nan"),
                battery_current_a=msg.battery_current
                if has & mavlink.US_HAL_SENSORS_BATTERY
                else float("nan"),
            )
        return None


def encode_actuator_frame(mav: mavlink.MAVLink, act: ActuatorFrame) -> bytes:
    controls = [0.0] * 16
    controls[0:4] = [act.motor_upper, act.motor_lower, act.servo_roll, act.servo_pitch]
    mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if act.armed else 0
    return mav.hil_actuator_controls_encode(
        act.t_us, controls, mode, mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
    ).pack(mav)


def decode_actuator_frame(msg: Any) -> ActuatorFrame:
    """A HIL_ACTUATOR_CONTROLS message as the actuator frame it carries, limited to range."""
    c = msg.controls
    return ActuatorFrame(
        t_us=msg.time_usec,
        motor_upper=c[0],
        motor_lower=c[1],
        servo_roll=c[2],
        servo_pitch=c[3],
        armed=bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
    ).clipped()
