"""Simulated motion capture: truth in, noisy delayed rigid-body poses out, with dropouts."""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from sitl.mocap.recording import MocapCsvWriter
from sitl.mocap.sample import MAX_VEHICLE_SYSID, MocapSample
from sitl.sensors import validate
from sitl.sensors.geometry import quat_from_rotation_vector, quat_multiply
from sitl.truth import TruthState


@dataclass(frozen=True, slots=True)
class MocapConfig:
    """Vicon / Qualisys class system (REFERENCE.md: < 2 mm, 100-240 Hz, 6-7 ms latency).

    rate_hz: capture rate. observe() takes the first call in each capture period.
    latency_s: capture to delivery (processing and network), so poll() returns a sample exactly
        latency_s after its capture.
    pos_sigma_m: white position noise per axis.
    att_sigma_rad: white attitude noise, a small body-axis rotation per axis.
    dropout_prob: per vehicle and frame, the chance that its markers start being lost.
    dropout_mean_frames: mean length of a dropout in frames (geometric); 1 makes every dropout
        a single frame.
    dropout_prob_by_sysid: dropout_prob for particular vehicles (a badly placed marker set).
    volume_radius_m, volume_height_m: the tracked volume, a cylinder on the floor centre; a body
        outside it is not seen.
    """

    rate_hz: float = 120.0
    latency_s: float = 0.0065
    pos_sigma_m: float = 0.001
    att_sigma_rad: float = 0.002
    dropout_prob: float = 0.002
    dropout_mean_frames: float = 3.0
    dropout_prob_by_sysid: Mapping[int, float] = field(default_factory=dict)
    volume_radius_m: float = 6.0
    volume_height_m: float = 6.0

    def __post_init__(self) -> None:
        validate.positive("MocapConfig.rate_hz", self.rate_hz)
        validate.non_negative("MocapConfig.latency_s", self.latency_s)
        validate.non_negative("MocapConfig.pos_sigma_m", self.pos_sigma_m)
        validate.non_negative("MocapConfig.att_sigma_rad", self.att_sigma_rad)
        validate.probability("MocapConfig.dropout_prob", self.dropout_prob)
        if validate.finite("MocapConfig.dropout_mean_frames", self.dropout_mean_frames) < 1.0:
            raise ValueError(
                f"MocapConfig.dropout_mean_frames must be >= 1, got {self.dropout_mean_frames}"
            )
        by_sysid = {}
        for key, p in dict(self.dropout_prob_by_sysid).items():
            name = f"MocapConfig.dropout_prob_by_sysid[{key!r}]"
            # Scenario files (TOML) can only have string keys: "3" names vehicle 3.
            sysid = int(key) if isinstance(key, str) and key.isdigit() else key
            if validate.integer(name, sysid, minimum=1) > MAX_VEHICLE_SYSID:
                raise ValueError(f"{name}: not a vehicle sysid in 1..250")
            by_sysid[int(sysid)] = validate.probability(name, p)
        object.__setattr__(self, "dropout_prob_by_sysid", by_sysid)
        validate.positive("MocapConfig.volume_radius_m", self.volume_radius_m)
        validate.positive("MocapConfig.volume_height_m", self.volume_height_m)


class SimulatedMocap:
    """The arena's mocap system in SITL; a MocapSource.

    The world calls observe() at (at least) the capture rate with every vehicle's truth; poll()
    hands out the samples whose latency has elapsed. Each vehicle has its own random stream
    (seeded from seed and its sysid), so adding a vehicle does not change the others' noise.
    """

    def __init__(
        self, config: MocapConfig, seed: int, recorder: MocapCsvWriter | None = None
    ) -> None:
        if not isinstance(config, MocapConfig):
            raise ValueError(f"config must be a MocapConfig, got {type(config).__name__}")
        self.config = config
        self.recorder = recorder
        self._seed = seed
        self._rngs: dict[int, np.random.Generator] = {}
        self._lost: dict[int, bool] = {}
        self._latency_us = round(config.latency_s * 1e6)
        self._pending: list[tuple[int, int, MocapSample]] = []  # (deliver_t_us, order, sample)
        self._order = 0
        self._last_slot: int | None = None
        self._last_observe_us: int | None = None
        self._last_poll_us: int | None = None

    @property
    def period_us(self) -> int:
        """The capture period, rounded to whole microseconds."""
        return round(1e6 / self.config.rate_hz)

    def _rng(self, sysid: int) -> np.random.Generator:
        if sysid not in self._rngs:
            self._rngs[sysid] = np.random.default_rng([self._seed, sysid])
            self._lost[sysid] = False
        return self._rngs[sysid]

    def _visible(self, sysid: int, rng: np.random.Generator) -> bool:
        """Advance this vehicle's dropout state by one frame (a two-state Markov chain)."""
        cfg = self.config
        u = rng.random()
        if self._lost[sysid]:
            self._lost[sysid] = u >= 1.0 / cfg.dropout_mean_frames
        else:
            self._lost[sysid] = u < cfg.dropout_prob_by_sysid.get(sysid, cfg.dropout_prob)
        return not self._lost[sysid]

    def observe(self, t_us: int, truths: Mapping[int, TruthState]) -> bool:
        """Capture a frame at t_us if this is the first call in a new capture period.

        Returns whether a frame was captured. Raises ValueError on time going backwards or a bad
        truth (and then captures nothing)."""
        t_us = validate.integer("t_us", t_us)
        if self._last_observe_us is not None and t_us < self._last_observe_us:
            raise ValueError(f"t_us {t_us} is before the last observation {self._last_observe_us}")
        poses = {}
        for sysid, truth in truths.items():
            pos = np.asarray(truth.pos_ned_m, dtype=float)
            q = np.asarray(truth.q_ned_frd, dtype=float)
            if pos.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(pos)):
                raise ValueError(f"truth of vehicle {sysid} has a bad pose")
            if validate.integer("sysid", sysid, minimum=1) > MAX_VEHICLE_SYSID:
                raise ValueError(f"vehicle sysid {sysid} is not in 1..250")
            poses[sysid] = (pos, q / np.linalg.norm(q))
        self._last_observe_us = t_us
        # Slots of the integer period, so that a world stepping on period_us multiples (or on any
        # finer grid) captures exactly once per period.
        slot = t_us // self.period_us
        if self._last_slot is not None and slot <= self._last_slot:
            return False
        self._last_slot = slot
        cfg = self.config
        for sysid in sorted(poses):
            pos, q = poses[sysid]
            rng = self._rng(sysid)
            # Always the same draws per vehicle and frame: dropouts do not reshuffle the noise.
            dpos = rng.standard_normal(3) * cfg.pos_sigma_m
            datt = rng.standard_normal(3) * cfg.att_sigma_rad
            visible = self._visible(sysid, rng)
            inside = (
                math.hypot(pos[0], pos[1]) <= cfg.volume_radius_m and pos[2] >= -cfg.volume_height_m
            )
            if not (visible and inside):
                continue
            q_meas = quat_multiply(q, quat_from_rotation_vector(datt))
            sample = MocapSample(sysid, t_us, pos + dpos, q_meas / np.linalg.norm(q_meas))
            heapq.heappush(self._pending, (t_us + self._latency_us, self._order, sample))
            self._order += 1
            if self.recorder is not None:
                self.recorder.write(sample)
        return True

    def poll(self, t_us: int) -> list[MocapSample]:
        """Samples delivered by t_us (capture_t_us + latency <= t_us), oldest first."""
        t_us = validate.integer("t_us", t_us)
        if self._last_poll_us is not None and t_us < self._last_poll_us:
            raise ValueError(f"t_us {t_us} is before the last poll {self._last_poll_us}")
        self._last_poll_us = t_us
        out = []
        while self._pending and self._pending[0][0] <= t_us:
            out.append(heapq.heappop(self._pending)[2])
        return out
