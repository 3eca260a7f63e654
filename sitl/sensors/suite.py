"""SensorSuite: all of one helicopter's sensor models, sampled once per HAL frame from truth."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from autopilot.hal.frames import SensorFrame
from sitl.sensors import validate
from sitl.sensors.battery import BatteryModel
from sitl.sensors.config import SensorConfig
from sitl.sensors.geometry import quat_to_rotation
from sitl.sensors.imu import ImuModel
from sitl.sensors.magnetometer import MagModel
from sitl.sensors.rotor_encoder import RotorEncoderModel
from sitl.sensors.sonar import SonarModel
from sitl.sensors.vibration import RotorVibration
from sitl.truth import TruthState


def _due(frame: int, rate_hz: float | None, frame_hz: float) -> bool:
    """Whether a sensor at rate_hz samples in this frame: frame 0, then whenever
    floor(frame * rate / frame_hz) steps, so the mean rate is exact even when rate_hz does not
    divide frame_hz (e.g. 12.5 Hz in 200 Hz: every 16th frame; 15 Hz: 3 in every 40)."""
    if rate_hz is None:
        return True
    ratio = rate_hz / frame_hz
    # The small epsilon keeps exact divisors (ratio * frame an integer) from flickering.
    return frame == 0 or math.floor(frame * ratio + 1e-9) != math.floor((frame - 1) * ratio + 1e-9)


def _checked_rotation(truth: TruthState) -> np.ndarray:
    """Check the truth's fields; returns its R_ned_frd (every sensor of the frame needs it)."""
    if not isinstance(truth, TruthState):
        raise ValueError(f"truth must be a TruthState, got {type(truth).__name__}")
    for name in ("pos_ned_m", "vel_ned_mps", "omega_frd_radps", "accel_frd_mps2"):
        v = np.asarray(getattr(truth, name), dtype=float)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise ValueError(f"truth.{name} must be finite with shape (3,), got {v!r}")
    validate.vector("truth.rotor_speed_radps", truth.rotor_speed_radps, 2)
    validate.non_negative("truth.power_w", truth.power_w)
    return quat_to_rotation(truth.q_ned_frd)  # raises on a bad quaternion


class SensorSuite:
    """Turns one helicopter's TruthState into HAL SensorFrames.

    Call sample() once per HAL frame, frames and t_us increasing. The IMU is read every frame;
    the magnetometer and sonar at their own rates (None in frames where they do not sample or
    return nothing); encoders hold their last reading between samples; battery fields are NaN
    between battery readings. Each sensor's randomness comes from its own stream spawned from
    seed, so changing one sensor's config leaves the others' noise unchanged.
    """

    def __init__(self, config: SensorConfig, seed: int, frame_hz: float):
        if not isinstance(config, SensorConfig):
            raise ValueError(f"config must be a SensorConfig, got {type(config).__name__}")
        self.frame_hz = validate.positive("frame_hz", frame_hz)
        for name, rate in (
            ("mag.rate_hz", config.mag.rate_hz),
            ("sonar.rate_hz", config.sonar.rate_hz),
            ("rotor_encoder.rate_hz", config.rotor_encoder.rate_hz),
            ("battery.rate_hz", config.battery.rate_hz),
        ):
            if rate is not None and rate > frame_hz:
                raise ValueError(f"SensorConfig.{name} = {rate} exceeds frame_hz = {frame_hz}")
        self.config = config
        imu_rng, mag_rng, sonar_rng, enc_rng, bat_rng, vib_rng = np.random.default_rng(seed).spawn(
            6
        )
        self.imu = ImuModel(config.imu, imu_rng)
        self.mag = MagModel(config.mag, mag_rng)
        self.sonar = SonarModel(config.sonar, sonar_rng)
        self.rotor_encoder = RotorEncoderModel(config.rotor_encoder, enc_rng)
        self.battery = BatteryModel(config.battery, bat_rng)
        self.vibration = RotorVibration(config.imu.vibration, vib_rng)
        self._rotor_reading = (0.0, 0.0)
        self._last_frame: int | None = None
        self._last_t_us: int | None = None
        max_latency_s = max(
            config.imu.latency_s,
            config.mag.latency_s,
            config.sonar.latency_s,
            config.rotor_encoder.latency_s,
        )
        # Enough history for the longest latency, plus the frame itself.
        self._history: deque[tuple[TruthState, np.ndarray]] = deque(
            maxlen=math.ceil(max_latency_s * frame_hz) + 2
        )

    def _delayed(self, latency_s: float) -> tuple[TruthState, np.ndarray]:
        """(truth, its R_ned_frd), the newest remembered at least latency_s old (the oldest one
        at start-up)."""
        if latency_s <= 0.0:
            return self._history[-1]
        cutoff_us = self._history[-1][0].t_us - round(latency_s * 1e6)
        for entry in reversed(self._history):
            if entry[0].t_us <= cutoff_us:
                return entry
        return self._history[0]

    def sample(self, truth: TruthState, frame: int) -> SensorFrame:
        """The SensorFrame for this frame index, stamped truth.t_us."""
        R_now = _checked_rotation(truth)
        frame = validate.integer("frame", frame)
        t_us = validate.integer("truth.t_us", truth.t_us)
        if self._last_frame is not None and frame <= self._last_frame:
            raise ValueError(f"frame {frame} does not follow frame {self._last_frame}")
        if self._last_t_us is not None and t_us <= self._last_t_us:
            raise ValueError(f"truth.t_us {t_us} does not follow {self._last_t_us}")
        dt_frame_s = 1.0 / self.frame_hz
        # The battery integrates over the real interval, so a skipped frame still costs charge.
        dt_battery_s = dt_frame_s if self._last_t_us is None else (t_us - self._last_t_us) * 1e-6
        self._last_frame, self._last_t_us = frame, t_us
        self._history.append((truth, R_now))
        cfg = self.config

        self.battery.step(truth.power_w, dt_battery_s)

        t_imu, _ = self._delayed(cfg.imu.latency_s)
        omega, specific_force = t_imu.omega_frd_radps, t_imu.accel_frd_mps2
        if cfg.imu.vibration.enabled:
            shake_accel, shake_gyro = self.vibration.step(t_imu.rotor_speed_radps, dt_frame_s)
            omega = np.asarray(omega, dtype=float) + shake_gyro
            specific_force = np.asarray(specific_force, dtype=float) + shake_accel
        gyro, accel = self.imu.sample(omega, specific_force, dt_frame_s)

        mag = None
        if _due(frame, cfg.mag.rate_hz, self.frame_hz):
            _, R_mag = self._delayed(cfg.mag.latency_s)
            mag = self.mag.sample(R_mag, self.battery.current_a)

        sonar = None
        if _due(frame, cfg.sonar.rate_hz, self.frame_hz):
            t_son, R_son = self._delayed(cfg.sonar.latency_s)
            sonar = self.sonar.sample(
                np.asarray(t_son.pos_ned_m, dtype=float), R_son, t_son.rotor_speed_radps
            )

        if _due(frame, cfg.rotor_encoder.rate_hz, self.frame_hz):
            t_enc, _ = self._delayed(cfg.rotor_encoder.latency_s)
            self._rotor_reading = self.rotor_encoder.sample(t_enc.rotor_speed_radps)

        voltage_v = current_a = float("nan")
        if _due(frame, cfg.battery.rate_hz, self.frame_hz):
            voltage_v, current_a = self.battery.read()

        return SensorFrame(
            t_us=t_us,
            frame=frame,
            gyro_frd_radps=gyro,
            accel_frd_mps2=accel,
            mag_frd_gauss=mag,
            sonar_range_m=sonar,
            rotor_speed_radps=self._rotor_reading,
            battery_voltage_v=voltage_v,
            battery_current_a=current_a,
        )
