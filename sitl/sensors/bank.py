"""SensorBank: the sensor suites of N helicopters sampled together, a few numpy calls per frame.

The world's hot path. Every vehicle keeps its own seeded random streams (spawned from its seed
exactly as a SensorSuite's), but the draws are made in blocks of BLOCK_FRAMES frames per stream
and handed out frame by frame, so a frame costs no per-vehicle generator calls. Each stream
draws one kind of number only (standard normals or uniforms), which makes a block the same
numbers as the draws one by one: the readings do not depend on the block size, and a bank of
one vehicle (what SensorSuite is) gives exactly what a bank of many gives that vehicle.

Streams per vehicle, from np.random.default_rng(seed).spawn(6) = imu, mag, sonar, encoder,
battery, vibration:
    imu        gyro and accel children (ImuModel): turn-on bias, then 6 normals per frame each
    mag        turn-on nothing; children noise (3 normals per reading) and dropout (1 uniform)
    sonar      children uniforms (3 per ping: dropout, spike, spike range) and noise (1 normal)
    encoder    2 normals per reading
    battery    2 normals per reading
    vibration  the rotors' initial phases
Every due sample draws its numbers whatever its outcome, so changing one setting (a dropout
probability, say) does not reshuffle the rest of the run.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from autopilot.hal.frames import SensorFrame
from flightcore.rotation import body_vector_form, quat_to_rotmat
from sitl.sensors import validate
from sitl.sensors.battery import _CELL_OCV_V, _SOC, BatteryModel
from sitl.sensors.config import SensorConfig
from sitl.sensors.draws import BlockDraws
from sitl.sensors.imu import ImuModel
from sitl.sensors.magnetometer import MagModel
from sitl.sensors.sonar import SonarModel, ping_m
from sitl.sensors.vibration import RotorVibration

# Truth rows as sitl.airframe.Airframe.truth_row() lays them out (duplicated as plain indices so
# that the sensor models do not import the JSBSim wrapper).
ROW_POS = slice(0, 3)
ROW_Q = slice(6, 10)
ROW_OMEGA = slice(10, 13)
ROW_ACCEL = slice(13, 16)
ROW_ROTOR = slice(16, 18)
ROW_POWER = 18
ROW_LEN = 20

BLOCK_FRAMES = 256


def due(frame: int, rate_hz: float | None, frame_hz: float) -> bool:
    """Whether a sensor at rate_hz samples in this frame: frame 0, then whenever
    floor(frame * rate / frame_hz) steps, so the mean rate is exact even when rate_hz does not
    divide frame_hz (e.g. 12.5 Hz in 200 Hz: every 16th frame; 15 Hz: 3 in every 40)."""
    if rate_hz is None:
        return True
    ratio = rate_hz / frame_hz
    # The small epsilon keeps exact divisors (ratio * frame an integer) from flickering.
    return frame == 0 or math.floor(frame * ratio + 1e-9) != math.floor((frame - 1) * ratio + 1e-9)


def _blocks(rngs: Sequence[np.random.Generator], width: int, kind: str) -> BlockDraws:
    table = BlockDraws(width, kind, BLOCK_FRAMES)
    for rng in rngs:
        table.add(rng)
    return table


class SensorBank:
    """Turns N helicopters' truth rows into N HAL SensorFrames per frame.

    config: every vehicle's sensors (one SensorConfig for all); seeds: one per vehicle, in the
    order of the rows given to sample(); frame_hz: the HAL frame rate (Hz). Semantics per
    vehicle are SensorSuite's (see there): IMU every frame, mag and sonar at their rates (None
    between), encoders held between readings, battery NaN between readings, latencies in whole
    frames (the newest truth at least that old).
    """

    def __init__(self, config: SensorConfig, seeds: Sequence[int], frame_hz: float) -> None:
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
        seeds = [validate.integer("seed", s) for s in seeds]
        if not seeds:
            raise ValueError("a SensorBank needs at least one vehicle")
        self.config = config
        self.n = n = len(seeds)
        cfg = config
        gyro_rngs, accel_rngs, mag_noise, mag_drop, son_u, son_g, enc, bat = ([] for _ in range(8))
        gyro_bias, accel_bias, phases = [], [], []
        for seed in seeds:
            imu_rng, mag_rng, sonar_rng, enc_rng, bat_rng, vib_rng = np.random.default_rng(
                seed
            ).spawn(6)
            imu = ImuModel(cfg.imu, imu_rng)  # draws the turn-on biases
            gyro_rngs.append(imu.gyro._rng)
            accel_rngs.append(imu.accel._rng)
            gyro_bias.append(imu.gyro.bias)
            accel_bias.append(imu.accel.bias)
            noise_rng, drop_rng = mag_rng.spawn(2)
            mag_noise.append(noise_rng)
            mag_drop.append(drop_rng)
            u_rng, g_rng = sonar_rng.spawn(2)
            son_u.append(u_rng)
            son_g.append(g_rng)
            enc.append(enc_rng)
            bat.append(bat_rng)
            phases.append(RotorVibration(cfg.imu.vibration, vib_rng)._phase_rad)
        self._all = np.arange(n)
        # Gyro streams in rows 0..N-1, accel streams in rows N..2N-1: one take per frame.
        self._imu_z = _blocks(gyro_rngs + accel_rngs, 6, "normal")
        self._mag_z = _blocks(mag_noise, 3, "normal")
        self._mag_u = _blocks(mag_drop, 1, "uniform")
        self._sonar_u = _blocks(son_u, 3, "uniform")
        self._sonar_z = _blocks(son_g, 1, "normal")
        self._enc_z = _blocks(enc, 2, "normal")
        self._bat_z = _blocks(bat, 2, "normal")
        # Each vehicle's IMU biases, shape (N, 6): gyro (rad/s), then accel (m/s^2).
        self.imu_bias = np.hstack([np.array(gyro_bias), np.array(accel_bias)])
        self._phase_rad = np.array(phases)  # (N, 2)
        vib = cfg.imu.vibration
        d = np.array(vib.direction_frd, dtype=float)
        self._vib_dir = d / np.linalg.norm(d)
        # The magnetometer's field equation and the sonar's ping are the single-sensor models'
        # own (no random stream of theirs is used).
        self._mag = MagModel(cfg.mag, np.random.default_rng(0))
        self._mag_form = body_vector_form(cfg.mag.earth.field_ned_gauss())
        self._sonar = SonarModel(cfg.sonar, np.random.default_rng(0))
        self._sonar_mount = np.array(cfg.sonar.mount_frd_m, dtype=float)
        bat_cfg = cfg.battery
        self.soc = np.full(n, bat_cfg.initial_soc)
        self.charge_used_ah = np.zeros(n)
        self.current_a = np.zeros(n)
        self.voltage_v = np.full(n, BatteryModel(bat_cfg, np.random.default_rng(0)).voltage_v)
        self._rotor_reading: list[tuple[float, float]] = [(0.0, 0.0)] * n
        self._last_frame: int | None = None
        self._last_t_us: int | None = None
        max_latency_s = max(
            cfg.imu.latency_s, cfg.mag.latency_s, cfg.sonar.latency_s, cfg.rotor_encoder.latency_s
        )
        # Enough history for the longest latency, plus the frame itself: (t_us, rows, R or None).
        self._history: deque[list] = deque(maxlen=math.ceil(max_latency_s * frame_hz) + 2)
        dt = 1.0 / self.frame_hz
        g, a = cfg.imu.gyro, cfg.imu.accel
        # Per IMU column (gyro xyz, accel xyz): white sigma per sample, walk step sigma, full
        # scale, vibration direction and amplitude.
        self._white = np.repeat(
            [g.noise_density / math.sqrt(dt), a.noise_density / math.sqrt(dt)], 3
        )
        self._walk = np.repeat([g.random_walk * math.sqrt(dt), a.random_walk * math.sqrt(dt)], 3)
        self._saturation = np.repeat([g.saturation, a.saturation], 3)
        self._vib_dir6 = np.tile(self._vib_dir, 2)
        self._vib_amp6 = np.repeat([vib.gyro_radps, vib.accel_mps2], 3)

    def _delayed(self, latency_s: float) -> list:
        """[t_us, rows, R or None], the newest remembered at least latency_s old (the oldest
        one at start-up)."""
        if latency_s <= 0.0:
            return self._history[-1]
        cutoff_us = self._history[-1][0] - round(latency_s * 1e6)
        for entry in reversed(self._history):
            if entry[0] <= cutoff_us:
                return entry
        return self._history[0]

    @staticmethod
    def _rotation(entry: list) -> np.ndarray:
        """R_ned_frd of an entry's rows, shape (N, 3, 3), computed once when first needed."""
        if entry[2] is None:
            q = entry[1][:, ROW_Q]
            # Normalised here: a slightly denormalised truth quaternion must not scale vectors.
            entry[2] = quat_to_rotmat(q / np.sqrt(np.einsum("ij,ij->i", q, q))[:, None])
        return entry[2]

    def check_rows(self, rows: np.ndarray) -> np.ndarray:
        """rows as a finite (N, ROW_LEN) float array with non-zero quaternions and non-negative
        power, or ValueError."""
        rows = np.asarray(rows, dtype=float)
        # One sum finds any NaN or infinity (truth values this size cannot overflow a sum).
        if rows.shape != (self.n, ROW_LEN) or not math.isfinite(rows.sum()):
            raise ValueError(f"truth rows must be finite with shape ({self.n}, {ROW_LEN})")
        if np.einsum("ij,ij->i", rows[:, ROW_Q], rows[:, ROW_Q]).min() == 0.0:
            raise ValueError("truth rows hold a zero quaternion")
        if rows[:, ROW_POWER].min() < 0.0:
            raise ValueError("truth rows hold a negative power_w")
        return rows

    def sample(self, rows: np.ndarray, t_us: int, frame: int) -> list[SensorFrame]:
        """The N SensorFrames of this frame index, stamped t_us, from truth rows shape
        (N, ROW_LEN) (sitl.airframe's truth_row layout, SI units, arena frames). frame and t_us
        must increase from call to call. Bad input raises ValueError and changes nothing."""
        rows = self.check_rows(rows)
        frame = validate.integer("frame", frame)
        t_us = validate.integer("t_us", t_us)
        if self._last_frame is not None and frame <= self._last_frame:
            raise ValueError(f"frame {frame} does not follow frame {self._last_frame}")
        if self._last_t_us is not None and t_us <= self._last_t_us:
            raise ValueError(f"t_us {t_us} does not follow {self._last_t_us}")
        cfg = self.config
        dt_frame_s = 1.0 / self.frame_hz
        # The battery integrates over the real interval, so a skipped frame still costs charge.
        dt_battery_s = dt_frame_s if self._last_t_us is None else (t_us - self._last_t_us) * 1e-6
        self._last_frame, self._last_t_us = frame, t_us
        self._history.append([t_us, rows, None])

        self._battery_step(rows[:, ROW_POWER], dt_battery_s)

        imu_rows = self._delayed(cfg.imu.latency_s)[1]
        # Body rates and specific force side by side (adjacent in a truth row), shape (N, 6).
        ideal = imu_rows[:, ROW_OMEGA.start : ROW_ACCEL.stop]
        if cfg.imu.vibration.enabled:
            shake = self._vibration_step(imu_rows[:, ROW_ROTOR], dt_frame_s)
            ideal = ideal + self._vib_dir6 * (self._vib_amp6 * shake[:, None])
        # TriadNoise's model, sample by sample: the reading carries the bias of its instant,
        # then the bias walks one step. z: six normals per stream (white noise, walk step).
        z = self._imu_z.take()
        n = self.n
        white = np.concatenate((z[:n, :3], z[n:, :3]), axis=1)
        steps = np.concatenate((z[:n, 3:], z[n:, 3:]), axis=1)
        imu = ideal + self.imu_bias + white * self._white
        np.clip(imu, -self._saturation, self._saturation, out=imu)
        self.imu_bias = self.imu_bias + steps * self._walk
        gyro, accel = imu[:, :3], imu[:, 3:]

        mag: list[np.ndarray | None] = [None] * self.n
        if due(frame, cfg.mag.rate_hz, self.frame_hz):
            noise = self._mag_z.take() * cfg.mag.noise_sigma_gauss
            dropped = self._mag_u.take()[:, 0] < cfg.mag.dropout_prob
            q = self._delayed(cfg.mag.latency_s)[1][:, ROW_Q]
            qq = (q[:, :, None] * q[:, None, :]).reshape(-1, 16)
            ideal = (qq @ self._mag_form) / (q * q).sum(axis=1)[:, None]
            b = self._mag.measure(ideal, self.current_a, noise)
            mag = [None if dropped[i] else b[i] for i in range(self.n)]

        sonar: list[float | None] = [None] * self.n
        if due(frame, cfg.sonar.rate_hz, self.frame_hz):
            sonar = self._sonar_ping(self._delayed(cfg.sonar.latency_s))

        if due(frame, cfg.rotor_encoder.rate_hz, self.frame_hz):
            enc = cfg.rotor_encoder
            noisy = self._delayed(enc.latency_s)[1][:, ROW_ROTOR] + self._enc_z.take() * (
                enc.noise_sigma_radps
            )
            if enc.resolution_radps > 0.0:
                noisy = np.round(noisy / enc.resolution_radps) * enc.resolution_radps
            self._rotor_reading = [(u, lo) for u, lo in np.maximum(noisy, 0.0).tolist()]

        nan = float("nan")
        volts: list[float] = [nan] * self.n
        amps: list[float] = [nan] * self.n
        if due(frame, cfg.battery.rate_hz, self.frame_hz):
            z = self._bat_z.take()
            volts = (self.voltage_v + z[:, 0] * cfg.battery.voltage_noise_v).tolist()
            amps = (self.current_a + z[:, 1] * cfg.battery.current_noise_a).tolist()

        return [
            SensorFrame(
                t_us,
                frame,
                gyro[i],
                accel[i],
                mag[i],
                sonar[i],
                self._rotor_reading[i],
                volts[i],
                amps[i],
            )
            for i in range(self.n)
        ]

    def _battery_step(self, motor_power_w: np.ndarray, dt_s: float) -> None:
        """BatteryModel.step for every pack: a constant-power load on a Thevenin source."""
        cfg = self.config.battery
        p = motor_power_w + cfg.avionics_power_w
        r = cfg.internal_resistance_ohm
        v_oc = cfg.cells * np.interp(self.soc, _SOC, _CELL_OCV_V)
        disc = v_oc * v_oc - 4.0 * r * p
        current = np.where(
            disc > 0.0, (v_oc - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * r), v_oc / (2.0 * r)
        )
        self.current_a = current
        self.voltage_v = v_oc - current * r
        self.charge_used_ah = self.charge_used_ah + current * dt_s / 3600.0
        self.soc = np.maximum(cfg.initial_soc - self.charge_used_ah / cfg.capacity_ah, 0.0)

    def _vibration_step(self, rotor_speed_radps: np.ndarray, dt_s: float) -> np.ndarray:
        """RotorVibration.step for every vehicle: the summed wave (N,), phases moved on."""
        omega = np.abs(rotor_speed_radps)
        scale = (omega / self.config.imu.vibration.ref_rotor_speed_radps) ** 2
        wave = (scale * np.sin(self._phase_rad)).sum(axis=1)
        self._phase_rad = (self._phase_rad + omega * dt_s) % (2.0 * math.pi)
        return wave

    def _sonar_ping(self, entry: list) -> list[float | None]:
        cfg = self.config.sonar
        u = self._sonar_u.take().tolist()
        g = self._sonar_z.take()[:, 0].tolist()
        rows = entry[1]
        R = self._rotation(entry)
        # The beam is body down, NED's third row of R; the transducer sits at the mount.
        sensor_down = rows[:, 2] + R[:, 2, :] @ self._sonar_mount
        height = (cfg.floor_down_m - sensor_down).tolist()
        cos_tilt = R[:, 2, 2].tolist()
        rotor_max = rows[:, ROW_ROTOR].max(axis=1).tolist()
        out: list[float | None] = []
        cos_max = self._sonar._cos_max_tilt
        for i in range(self.n):
            c, h = cos_tilt[i], height[i]
            true_m = float("inf") if c <= 0.0 or h < 0.0 else h / c
            u_drop, u_spike, u_range = u[i]
            out.append(
                ping_m(cfg, cos_max, true_m, c, rotor_max[i], u_drop, u_spike, u_range, g[i])
            )
        return out
