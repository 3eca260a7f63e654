"""Simulated motion capture: truth in, noisy delayed rigid-body poses out, with dropouts."""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from sitl.mocap.recording import MocapCsvWriter
from sitl.mocap.sample import MAX_VEHICLE_SYSID, MocapSample
from sitl.sensors import validate
from sitl.sensors.draws import BlockDraws
from sitl.truth import TruthState

# np.sinc's stand-in for a zero argument (its finfo eps), so that a zero rotation is exact.
_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True, slots=True)
class MocapConfig:
    """Vicon / Qualisys class system (docs/reference.md: < 2 mm, 100-240 Hz, 6-7 ms latency).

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

    The world calls observe() (or observe_poses(), its array form) at (at least) the capture
    rate with every vehicle's pose; poll() hands out the samples whose latency has elapsed.
    Each vehicle has its own random streams, seeded from seed and its sysid: noise (six normals
    per capture: position, then attitude) and markers (one uniform per capture, the dropout
    chain), so adding a vehicle does not change the others' noise, and every capture draws its
    numbers whether or not the vehicle is seen (dropouts do not reshuffle the noise).
    """

    def __init__(
        self, config: MocapConfig, seed: int, recorder: MocapCsvWriter | None = None
    ) -> None:
        if not isinstance(config, MocapConfig):
            raise ValueError(f"config must be a MocapConfig, got {type(config).__name__}")
        self.config = config
        self.recorder = recorder
        self._seed = seed
        self._slots: dict[int, int] = {}  # sysid -> row of the per-vehicle tables
        self._noise = BlockDraws(6, "normal")
        self._markers = BlockDraws(1, "uniform")
        self._lost: list[bool] = []  # per table row: markers lost now
        self._dropout_prob: list[float] = []
        self._latency_us = round(config.latency_s * 1e6)
        self._p_regain = 1.0 / config.dropout_mean_frames
        # Deliveries in capture order: latency is constant and captures go forward in time, so
        # first in, first due. (deliver_t_us, samples of one capture, by sysid)
        self._pending: deque[tuple[int, list[MocapSample]]] = deque()
        self._last_slot: int | None = None
        self._last_observe_us: int | None = None
        self._last_poll_us: int | None = None
        self._checked_ids: tuple[int, ...] = ()
        self._int_ids: tuple[int, ...] = ()
        self._rows: np.ndarray | None = np.zeros(0, dtype=np.intp)
        self._row_list: list[int] = []
        # Vehicles whose markers nobody sees now (a scenario's occlusion): set by the world.
        self.occluded: frozenset[int] = frozenset()

    @property
    def period_us(self) -> int:
        """The capture period, rounded to whole microseconds."""
        return round(1e6 / self.config.rate_hz)

    def _vehicle_rows(self, sysids: tuple[int, ...]) -> np.ndarray | None:
        """The table rows of these vehicles (checked sysids; new vehicles get their streams);
        None when they are all the tables' streams in order."""
        if sysids == self._checked_ids:
            return self._rows
        cfg = self.config
        for sysid in sysids:
            if validate.integer("sysid", sysid, minimum=1) > MAX_VEHICLE_SYSID:
                raise ValueError(f"vehicle sysid {sysid} is not in 1..250")
        if any(b <= a for a, b in itertools.pairwise(sysids)):
            raise ValueError(f"vehicle sysids must be ascending and distinct, got {sysids}")
        for sysid in sysids:
            if sysid not in self._slots:
                noise_rng, marker_rng = np.random.default_rng([self._seed, sysid]).spawn(2)
                self._slots[sysid] = self._noise.add(noise_rng)
                self._markers.add(marker_rng)
                self._lost.append(False)
                self._dropout_prob.append(cfg.dropout_prob_by_sysid.get(sysid, cfg.dropout_prob))
        self._checked_ids = sysids
        self._int_ids = tuple(int(i) for i in sysids)
        rows = [self._slots[i] for i in sysids]
        self._row_list = rows
        # Every stream in table order (the world's case): the tables' lockstep fast path.
        self._rows = None if rows == list(range(len(self._noise))) else np.array(rows, np.intp)
        return self._rows

    def observe(self, t_us: int, truths: Mapping[int, TruthState]) -> bool:
        """Capture a frame at t_us if this is the first call in a new capture period.

        Returns whether a frame was captured. Raises ValueError on time going backwards or a bad
        truth (and then captures nothing)."""
        ids = tuple(sorted(truths))
        try:
            pos = np.array([truths[i].pos_ned_m for i in ids], dtype=float).reshape(-1, 3)
            q = np.array([truths[i].q_ned_frd for i in ids], dtype=float).reshape(-1, 4)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"truths hold a bad pose: {exc}") from exc
        return self.observe_poses(t_us, ids, pos, q)

    def observe_poses(
        self, t_us: int, sysids: tuple[int, ...], pos_ned_m: np.ndarray, q_ned_frd: np.ndarray
    ) -> bool:
        """observe() for poses as arrays: sysids ascending and distinct, pos_ned_m shape (N, 3)
        in arena NED, q_ned_frd shape (N, 4) [w, x, y, z] (any non-zero norm)."""
        t_us = validate.integer("t_us", t_us)
        if self._last_observe_us is not None and t_us < self._last_observe_us:
            raise ValueError(f"t_us {t_us} is before the last observation {self._last_observe_us}")
        n = len(sysids)
        if pos_ned_m.shape != (n, 3) or q_ned_frd.shape != (n, 4):
            raise ValueError(f"poses must have shapes ({n}, 3) and ({n}, 4)")
        # Plain floats per vehicle: a flock's few poses cost less this way than in numpy calls
        # (issue 12), and the arithmetic is numpy's own, operation for operation (the sums of
        # squares in einsum's pairwise order), so the samples are the same to the bit.
        pos_l = pos_ned_m.tolist()
        q_l = q_ned_frd.tolist()
        norms = [math.sqrt((w * w + y * y) + (x * x + z * z)) for w, x, y, z in q_l]
        bad = [s for s, p, m in zip(sysids, pos_l, norms, strict=True)
               if not (math.isfinite(p[0] + p[1] + p[2] + m) and m > 0.0)]  # fmt: skip
        if bad:
            raise ValueError(f"truth of vehicle(s) {bad} has a bad pose")
        rows = self._vehicle_rows(tuple(sysids))
        ids = self._int_ids
        self._last_observe_us = t_us
        # Slots of the integer period, so that a world stepping on period_us multiples (or on any
        # finer grid) captures exactly once per period.
        slot = t_us // self.period_us
        if self._last_slot is not None and slot <= self._last_slot:
            return False
        self._last_slot = slot
        if n == 0:
            return True
        cfg = self.config
        z_l = self._noise.take(rows).tolist()
        u_l = self._markers.take(rows)[:, 0].tolist()
        slots = range(n) if rows is None else self._row_list
        radius2_m2 = cfg.volume_radius_m**2
        pos_sigma, att_sigma = cfg.pos_sigma_m, cfg.att_sigma_rad
        seen: list[int] = []
        measured: list[tuple[float, ...]] = []
        for i, k in enumerate(slots):
            # The dropout state of each vehicle: a two-state Markov chain, one step per capture.
            u = u_l[i]
            lost = u >= self._p_regain if self._lost[k] else u < self._dropout_prob[k]
            self._lost[k] = lost
            px, py, pd = pos_l[i]
            inside = px * px + py * py <= radius2_m2 and pd >= -cfg.volume_height_m
            if lost or not inside or (self.occluded and ids[i] in self.occluded):
                continue
            zx, zy, zd, rx, ry, rz = z_l[i]
            # The attitude noise: q ⊗ exp(rotation vector), as flightcore.rotation's
            # quat_from_rotvec (its sinc form) and quat_multiply compute it.
            rx, ry, rz = rx * att_sigma, ry * att_sigma, rz * att_sigma
            angle = math.sqrt(rx * rx + ry * ry + rz * rz)
            arg = math.pi * (angle / (2.0 * math.pi)) or _EPS
            half = 0.5 * (math.sin(arg) / arg)
            ew, ex, ey, ez = math.cos(0.5 * angle), rx * half, ry * half, rz * half
            m = norms[i]
            w, x, y, z = (c / m for c in q_l[i])
            qw = w * ew - x * ex - y * ey - z * ez
            qx = w * ex + x * ew + y * ez - z * ey
            qy = w * ey - x * ez + y * ew + z * ex
            qz = w * ez + x * ey - y * ex + z * ew
            m = math.sqrt((qw * qw + qy * qy) + (qx * qx + qz * qz))
            seen.append(ids[i])
            measured.append(
                (px + zx * pos_sigma, py + zy * pos_sigma, pd + zd * pos_sigma,
                 qw / m, qx / m, qy / m, qz / m)
            )  # fmt: skip
        if not seen:
            return True
        # One read-only array for the capture; each sample holds views of its row.
        table = np.array(measured)
        table.flags.writeable = False
        samples = [
            MocapSample.trusted(sysid, t_us, row[:3], row[3:])
            for sysid, row in zip(seen, table, strict=True)
        ]
        self._pending.append((t_us + self._latency_us, samples))
        if self.recorder is not None:
            for sample in samples:
                self.recorder.write(sample)
        return True

    def poll(self, t_us: int) -> list[MocapSample]:
        """Samples delivered by t_us (capture_t_us + latency <= t_us), oldest first."""
        t_us = validate.integer("t_us", t_us)
        if self._last_poll_us is not None and t_us < self._last_poll_us:
            raise ValueError(f"t_us {t_us} is before the last poll {self._last_poll_us}")
        self._last_poll_us = t_us
        out: list[MocapSample] = []
        while self._pending and self._pending[0][0] <= t_us:
            out.extend(self._pending.popleft()[1])
        return out
