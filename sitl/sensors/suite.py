"""SensorSuite: all of one helicopter's sensor models, sampled once per HAL frame from truth."""

from __future__ import annotations

import numpy as np

from autopilot.hal.frames import SensorFrame
from flightcore.rotation import quat_normalize, quat_to_rotmat
from sitl.sensors import validate
from sitl.sensors.bank import ROW_LEN, SensorBank
from sitl.sensors.config import SensorConfig
from sitl.truth import TruthState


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
    validate.vector("truth.q_ned_frd", truth.q_ned_frd, 4)
    return quat_to_rotmat(quat_normalize(truth.q_ned_frd))  # raises on a zero quaternion


def truth_row(truth: TruthState) -> np.ndarray:
    """A TruthState as one SensorBank row, shape (ROW_LEN,)."""
    row = np.empty(ROW_LEN)
    row[0:3] = truth.pos_ned_m
    row[3:6] = truth.vel_ned_mps
    row[6:10] = truth.q_ned_frd
    row[10:13] = truth.omega_frd_radps
    row[13:16] = truth.accel_frd_mps2
    row[16:18] = truth.rotor_speed_radps
    row[18] = truth.power_w
    row[19] = 1.0 if truth.on_ground else 0.0
    return row


class SensorSuite:
    """Turns one helicopter's TruthState into HAL SensorFrames.

    Call sample() once per HAL frame, frames and t_us increasing. The IMU is read every frame;
    the magnetometer and sonar at their own rates (None in frames where they do not sample or
    return nothing); encoders hold their last reading between samples; battery fields are NaN
    between battery readings. Each sensor's randomness comes from its own streams spawned from
    seed, so changing one sensor's config leaves the others' noise unchanged.

    A SensorBank of one vehicle (sitl/sensors/bank.py has the models and the streams), so a
    suite gives exactly what the world's bank gives a vehicle with the same seed.
    """

    def __init__(self, config: SensorConfig, seed: int, frame_hz: float):
        self.bank = SensorBank(config, [seed], frame_hz)
        self.config = config
        self.frame_hz = self.bank.frame_hz

    @property
    def battery_current_a(self) -> float:
        """The pack's current now (A), what the power board measures before its noise."""
        return float(self.bank.current_a[0])

    def sample(self, truth: TruthState, frame: int) -> SensorFrame:
        """The SensorFrame for this frame index, stamped truth.t_us."""
        _checked_rotation(truth)
        t_us = validate.integer("truth.t_us", truth.t_us)
        return self.bank.sample(truth_row(truth)[None, :], t_us, frame)[0]
