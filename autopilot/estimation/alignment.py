"""Ground alignment: the initial attitude, position and magnetic reference from a still vehicle.

Tilt comes from the averaged accelerometer (at rest it reads the reaction to gravity), the gyro
bias from the averaged gyro (at rest it reads its bias, the Earth's rate of 7.3e-5 rad/s aside),
yaw from the
latest mocap attitude if mocap is seen, else from the tilt-compensated averaged magnetometer
(magnetic north taken as arena north). The magnetometer's reference field in NED is learned from
the same average and the aligned attitude, so later magnetometer updates need no declination or
field-strength tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightcore.constants import STANDARD_GRAVITY_MPS2
from flightcore.rotation import quat_from_euler, quat_to_rotmat, yaw_from_quat

# A sample whose specific-force magnitude is further than this from g means the vehicle is being
# moved: the averaging window starts again. Wide enough for MEMS noise and rotor vibration.
STILL_ACCEL_TOL_MPS2 = 2.0


@dataclass(frozen=True, slots=True)
class Alignment:
    """Result of a ground alignment.

    q_ned_frd: (4,); pos_ned_m: (3,) (zeros when no mocap was seen); pos_known: mocap gave it;
    mag_ref_ned_gauss: (3,) or None when no magnetometer sample was averaged;
    gyro_bias_radps: (3,) the averaged gyro; duration_s: the still time averaged, s.
    """

    q_ned_frd: np.ndarray
    pos_ned_m: np.ndarray
    pos_known: bool
    mag_ref_ned_gauss: np.ndarray | None
    gyro_bias_radps: np.ndarray
    duration_s: float


class GroundAlignment:
    """Accumulates IMU and magnetometer samples of a still vehicle; all times are sample dt_s."""

    def __init__(self) -> None:
        self.restart()
        self._mocap_pos: np.ndarray | None = None
        self._mocap_q: np.ndarray | None = None

    def restart(self) -> None:
        self._accel_sum = np.zeros(3)
        self._gyro_sum = np.zeros(3)
        self._mag_sum = np.zeros(3)
        self._n_accel = 0
        self._n_mag = 0
        self.duration_s = 0.0

    def add_imu(self, accel_frd_mps2: np.ndarray, gyro_frd_radps: np.ndarray, dt_s: float) -> None:
        """One IMU sample (specific force m/s^2, body rates rad/s, FRD) covering dt_s."""
        if (
            abs(float(np.linalg.norm(accel_frd_mps2)) - STANDARD_GRAVITY_MPS2)
            > STILL_ACCEL_TOL_MPS2
        ):
            self.restart()
            return
        self._accel_sum += accel_frd_mps2
        self._gyro_sum += gyro_frd_radps
        self._n_accel += 1
        self.duration_s += dt_s

    def add_mag(self, mag_frd_gauss: np.ndarray) -> None:
        self._mag_sum += mag_frd_gauss
        self._n_mag += 1

    def note_mocap(self, pos_ned_m: np.ndarray, q_ned_frd: np.ndarray) -> None:
        self._mocap_pos = pos_ned_m.copy()
        self._mocap_q = q_ned_frd.copy()

    def ready(self, align_time_s: float) -> bool:
        """Enough still samples, and a yaw source (mocap, or magnetometer samples)."""
        has_yaw = self._mocap_q is not None or self._n_mag > 0
        return self._n_accel > 0 and self.duration_s >= align_time_s and has_yaw

    def result(self) -> Alignment:
        if self._n_accel == 0:
            raise RuntimeError("no still IMU samples to align on")
        f = self._accel_sum / self._n_accel
        roll = float(np.arctan2(-f[1], -f[2]))
        pitch = float(np.arctan2(f[0], np.hypot(f[1], f[2])))
        mag_body = self._mag_sum / self._n_mag if self._n_mag else None
        if self._mocap_q is not None:
            yaw = float(yaw_from_quat(self._mocap_q))
        else:
            assert mag_body is not None  # ready() guarantees a yaw source
            level_from_body = quat_to_rotmat(quat_from_euler(roll, pitch, 0.0))
            m_level = level_from_body @ mag_body
            yaw = float(-np.arctan2(m_level[1], m_level[0]))
        q = quat_from_euler(roll, pitch, yaw)
        mag_ref = quat_to_rotmat(q) @ mag_body if mag_body is not None else None
        gyro_bias = self._gyro_sum / self._n_accel
        if self._mocap_pos is not None:
            return Alignment(q, self._mocap_pos.copy(), True, mag_ref, gyro_bias, self.duration_s)
        return Alignment(q, np.zeros(3), False, mag_ref, gyro_bias, self.duration_s)
