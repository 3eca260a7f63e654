"""HAL frames: what the MCU (or the simulator) measures, and what the autopilot commands.

Body frame FRD, SI units. A reading that was not sampled in a frame is None.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HAL_VERSION = 1


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """One HAL frame, stamped with the MCU's (or the simulator's) time.

    gyro_frd_radps: body rates, shape (3,).
    accel_frd_mps2: specific force (what an accelerometer reads: -g when at rest, i.e. about
        [0, 0, -9.81] level), shape (3,).
    mag_frd_gauss: magnetic field in body axes, shape (3,), or None when not sampled.
    sonar_range_m: slant range along the body's down axis, or None (not sampled or no echo).
    rotor_speed_radps: (upper, lower) from the encoders.
    """

    t_us: int
    frame: int
    gyro_frd_radps: np.ndarray
    accel_frd_mps2: np.ndarray
    mag_frd_gauss: np.ndarray | None = None
    sonar_range_m: float | None = None
    rotor_speed_radps: tuple[float, float] = (0.0, 0.0)
    battery_voltage_v: float = float("nan")
    battery_current_a: float = float("nan")


@dataclass(frozen=True, slots=True)
class ActuatorFrame:
    """The autopilot's answer to the SensorFrame with the same t_us.

    motor_upper, motor_lower: 0..1, the rotor-speed command as a fraction of the ESC's full speed.
    servo_roll, servo_pitch: -1..1, the two swashplate servos as full-tilt fractions: positive
        servo_roll commands a positive (right side down) rolling moment, positive servo_pitch a
        positive (nose up) pitching moment, FRD.
    armed: False means motors stopped whatever the commands say.
    """

    t_us: int
    motor_upper: float = 0.0
    motor_lower: float = 0.0
    servo_roll: float = 0.0
    servo_pitch: float = 0.0
    armed: bool = False

    def clipped(self) -> ActuatorFrame:
        """The same commands limited to their ranges (NaN becomes 0: motors off, servos centred)."""

        def clip(x: float, lo: float, hi: float) -> float:
            return 0.0 if x != x else min(max(x, lo), hi)

        return ActuatorFrame(
            self.t_us,
            clip(self.motor_upper, 0.0, 1.0),
            clip(self.motor_lower, 0.0, 1.0),
            clip(self.servo_roll, -1.0, 1.0),
            clip(self.servo_pitch, -1.0, 1.0),
            self.armed,
        )
