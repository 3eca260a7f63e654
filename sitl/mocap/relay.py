"""The tracking relay: mocap feed in, per-vehicle MAVLink out.

Each vehicle gets its own pose as ATT_POS_MOCAP (time_usec = capture time, so the vehicle can
compensate the latency) and the rest of the flock as US_NEIGHBOR_LIST frames (dialect
ultraswarm.xml: 8 neighbours per message, a frame split into part_count messages with one seq),
through a modelled radio link (loss, delay, jitter). Pure: time comes with every tick().

Identity: the relay packs as system 251, component 197 (MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY). 251
is outside the vehicles' ids (1..250) and is not 255 (QGC's, which MAVSDK ignores) nor MAVSDK's
245; ATT_POS_MOCAP has no target fields, so a vehicle accepts mocap from any identity and tells the
relay apart by this one.

Neighbour entries: a fresh track (last capture at most fresh_age_s old) is sent as measured, with
POSITION_VALID and YAW_VALID, age = time_usec - capture time. A coasting track (markers lost) is
sent with COASTING and without POSITION_VALID — the dialect reserves that flag for fresh
measurements — its position extrapolated on its velocity to time_usec, its age still that of the
last capture; a consumer that fuses only measurements skips it. Past coast_max_s it is left out.
VELOCITY_VALID marks a filtered finite-difference velocity (two captures within
velocity_reset_s).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from dialect import mavlink
from sitl.mocap import wire
from sitl.mocap.sample import MAX_VEHICLE_SYSID, MocapSource
from sitl.mocap.tracks import Track, TrackView
from sitl.sensors import validate
from sitl.sensors.draws import UniformFeed

RELAY_SYSID = 251
RELAY_COMPID = mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
NEIGHBORS_PER_MESSAGE = 8
_SEQ_MOD = 1 << 16

FLAG_POSITION_VALID = mavlink.US_NEIGHBOR_FLAGS_POSITION_VALID
FLAG_VELOCITY_VALID = mavlink.US_NEIGHBOR_FLAGS_VELOCITY_VALID
FLAG_YAW_VALID = mavlink.US_NEIGHBOR_FLAGS_YAW_VALID
FLAG_COASTING = mavlink.US_NEIGHBOR_FLAGS_COASTING


@dataclass(frozen=True, slots=True)
class RelayConfig:
    """pose_rate_hz: ATT_POS_MOCAP per vehicle per second: at the first tick of each period the
        newest capture not sent yet (so never more than the capture rate, and never a capture
        twice; the wait for the period adds up to 1 / pose_rate_hz of delay, which time_usec
        lets the vehicle compensate).
    neighbor_rate_hz: US_NEIGHBOR_LIST frames per vehicle per second.
    link_loss: probability that one MAVLink message is lost on the radio link.
    link_delay_ms, link_jitter_ms: extra link delay, plus a uniform random part; packets stay in
        order per vehicle and leave at the first tick() at or after their due time.
    destinations: the vehicles served; None serves every vehicle the feed has seen.
    fresh_age_s: a track whose last capture is older is coasting (flag COASTING, position
        extrapolated); coast_max_s: older still, it is left out of neighbour lists.
    velocity_tau_s, velocity_reset_s: the track velocity filter (see tracks.Track).
    pose_sigma_m, att_sigma_rad: the covariance sent in ATT_POS_MOCAP; None sends "unknown"
        (NaN first element).
    """

    pose_rate_hz: float = 100.0
    neighbor_rate_hz: float = 30.0
    link_loss: float = 0.0
    link_delay_ms: float = 0.0
    link_jitter_ms: float = 0.0
    destinations: tuple[int, ...] | None = None
    fresh_age_s: float = 0.04
    coast_max_s: float = 0.5
    velocity_tau_s: float = 0.05
    velocity_reset_s: float = 0.25
    pose_sigma_m: float | None = 0.002
    att_sigma_rad: float = 0.005

    def __post_init__(self) -> None:
        validate.positive("RelayConfig.pose_rate_hz", self.pose_rate_hz)
        validate.positive("RelayConfig.neighbor_rate_hz", self.neighbor_rate_hz)
        validate.probability("RelayConfig.link_loss", self.link_loss)
        validate.non_negative("RelayConfig.link_delay_ms", self.link_delay_ms)
        validate.non_negative("RelayConfig.link_jitter_ms", self.link_jitter_ms)
        if self.destinations is not None:
            for d in self.destinations:
                if not isinstance(d, int) or not 1 <= d <= MAX_VEHICLE_SYSID:
                    raise ValueError(f"RelayConfig.destinations: {d!r} is not a sysid in 1..250")
        validate.non_negative("RelayConfig.fresh_age_s", self.fresh_age_s)
        if validate.non_negative("RelayConfig.coast_max_s", self.coast_max_s) < self.fresh_age_s:
            raise ValueError("RelayConfig.coast_max_s must be >= fresh_age_s")
        validate.non_negative("RelayConfig.velocity_tau_s", self.velocity_tau_s)
        validate.positive("RelayConfig.velocity_reset_s", self.velocity_reset_s)
        if self.pose_sigma_m is not None:
            validate.non_negative("RelayConfig.pose_sigma_m", self.pose_sigma_m)
        validate.non_negative("RelayConfig.att_sigma_rad", self.att_sigma_rad)


@dataclass(frozen=True, slots=True)
class RelayStats:
    """Counts since the relay started: messages made, lost on the link, delivered."""

    poses: int
    neighbor_messages: int
    neighbor_frames: int
    lost: int
    delivered: int


def _slot(t_us: int, rate_hz: float) -> int:
    """Which period of a rate_hz schedule t_us falls in; a message is due when it changes."""
    return math.floor(t_us * rate_hz / 1e6 + 1e-9)


# One neighbour entry as packed: sysid, x, y, z, vx, vy, vz (m, m/s), yaw (cdeg), age (ms), flags.
_Entry = tuple[int, float, float, float, float, float, float, int, int, int]


def _entry(v: TrackView) -> _Entry:
    flags = FLAG_VELOCITY_VALID if v.velocity_valid else 0
    flags |= (FLAG_POSITION_VALID | FLAG_YAW_VALID) if v.fresh else FLAG_COASTING
    p, vel = v.pos_ned_m, v.vel_ned_mps
    return (
        v.sysid,
        float(p[0]), float(p[1]), float(p[2]),
        float(vel[0]), float(vel[1]), float(vel[2]),
        max(-18000, min(18000, round(math.degrees(v.yaw_rad) * 100.0))),
        min(round(v.age_s * 1000.0), 65535),
        flags,
    )  # fmt: skip


class TrackingRelay:
    """tick(t_us) -> [(destination sysid, MAVLink message bytes)] to send now."""

    def __init__(self, source: MocapSource, config: RelayConfig, seed: int) -> None:
        if not isinstance(config, RelayConfig):
            raise ValueError(f"config must be a RelayConfig, got {type(config).__name__}")
        self.source = source
        self.config = config
        self.tracks: dict[int, Track] = {}
        # One MAVLink packet sequence per vehicle: each radio link has its own, so a vehicle
        # (which sees only its own packets) reads link loss from the seq gaps.
        self._link_seq: dict[int, int] = {}
        # Two uniforms per message (loss, jitter), in the order rng.random() would give them.
        self._link_draws = UniformFeed(np.random.default_rng(seed))
        self._last_t_us: int | None = None
        self._pose_slot: int | None = None
        self._neighbor_slot: int | None = None
        self._pose_sent_t_us: dict[int, int] = {}  # per vehicle: capture time of the last pose
        self._seq: dict[int, int] = {}
        self._queue: list[tuple[int, int, int, bytes]] = []  # (due_t_us, order, dest, bytes)
        self._ready: list[tuple[int, bytes]] = []  # made in this tick, due in it
        self._order = 0
        self._last_due_us: dict[int, int] = {}
        self._covariance = self._pose_covariance()
        self._counts = {"poses": 0, "neighbor_messages": 0, "neighbor_frames": 0, "lost": 0,
                        "delivered": 0}  # fmt: skip

    def _pose_covariance(self) -> list[float]:
        """ATT_POS_MOCAP's 21-element upper triangle of the pose covariance (x y z r p y)."""
        cov = [0.0] * 21
        if self.config.pose_sigma_m is None:
            cov[0] = float("nan")
            return cov
        pos_var = self.config.pose_sigma_m**2
        att_var = self.config.att_sigma_rad**2
        for i, diag in enumerate((0, 6, 11, 15, 18, 20)):  # diagonal indices of a 6x6 triangle
            cov[diag] = pos_var if i < 3 else att_var
        return cov

    @property
    def stats(self) -> RelayStats:
        return RelayStats(**self._counts)

    def pose_captures(self) -> dict[int, int]:
        """Per vehicle: the capture time of the last pose made for it (sent or lost)."""
        return dict(self._pose_sent_t_us)

    def destinations(self) -> list[int]:
        if self.config.destinations is not None:
            return sorted(self.config.destinations)
        return sorted(self.tracks)

    def tick(self, t_us: int) -> list[tuple[int, bytes]]:
        """Poll the feed, update the tracks, make the messages due at t_us, pass them through
        the link model and return those whose link delay has elapsed, in sending order."""
        t_us = validate.integer("t_us", t_us)
        if self._last_t_us is not None and t_us < self._last_t_us:
            raise ValueError(f"t_us {t_us} is before the last tick {self._last_t_us}")
        samples = self.source.poll(t_us)  # a source that refuses t_us leaves the relay as it was
        self._last_t_us = t_us
        cfg = self.config
        for sample in sorted(samples, key=lambda s: s.capture_t_us):
            track = self.tracks.get(sample.sysid)
            if track is None:
                self.tracks[sample.sysid] = Track(sample, cfg.velocity_tau_s, cfg.velocity_reset_s)
            else:
                track.update(sample)

        pose_slot = _slot(t_us, cfg.pose_rate_hz)
        if pose_slot != self._pose_slot:
            self._pose_slot = pose_slot
            for dest in self.destinations():
                self._send_pose(t_us, dest)
        neighbor_slot = _slot(t_us, cfg.neighbor_rate_hz)
        if neighbor_slot != self._neighbor_slot:
            self._neighbor_slot = neighbor_slot
            views = {
                sysid: track.view(t_us, cfg.fresh_age_s) for sysid, track in self.tracks.items()
            }
            listed = sorted(s for s, v in views.items() if v.age_s <= cfg.coast_max_s)
            # Entries and distances once per frame, shared by every vehicle's list.
            entries = [_entry(views[s]) for s in listed]
            pos = np.array([views[s].pos_ned_m for s in listed]).reshape(-1, 3)
            dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
            # Row i: the listed tracks nearest to track i first. Stable: equal distances stay in
            # sysid order, so the lists are deterministic.
            nearest = np.argsort(dist, axis=1, kind="stable").tolist()
            index = {s: i for i, s in enumerate(listed)}
            for dest in self.destinations():
                self._send_neighbors(t_us, dest, index, nearest, entries)

        out = []
        while self._queue and self._queue[0][0] <= t_us:
            _, _, dest, data = heapq.heappop(self._queue)
            out.append((dest, data))
        # Made in this tick and due now: after every queued one (their due times are <= t_us,
        # their order numbers lower).
        out += self._ready
        self._ready = []
        self._counts["delivered"] += len(out)
        return out

    def _next_seq(self, dest: int) -> int:
        """The packet sequence number for dest's next message (lost packets keep their number:
        the receiver sees the gap)."""
        seq = self._link_seq.get(dest, 0)
        self._link_seq[dest] = (seq + 1) % 256
        return seq

    def _link(self, t_us: int, dest: int, data: bytes) -> None:
        """The radio: lose the message or queue it for its due time, in order per vehicle."""
        cfg = self.config
        lost = self._link_draws.next() < cfg.link_loss
        jitter_ms = self._link_draws.next() * cfg.link_jitter_ms
        if lost:
            self._counts["lost"] += 1
            return
        due = t_us + round((cfg.link_delay_ms + jitter_ms) * 1000.0)
        due = max(due, self._last_due_us.get(dest, 0))
        self._last_due_us[dest] = due
        if due == t_us:
            # Due now (no link delay): it leaves in this tick after everything queued before it,
            # the order the queue would give, without the round trip through the heap.
            self._ready.append((dest, data))
        else:
            heapq.heappush(self._queue, (due, self._order, dest, data))
        self._order += 1

    def _send_pose(self, t_us: int, dest: int) -> None:
        track = self.tracks.get(dest)
        if track is None:
            return
        last = track.last
        # Only new captures: a vehicle must not fuse the same measurement twice.
        if self._pose_sent_t_us.get(dest) == last.capture_t_us:
            return
        if (t_us - last.capture_t_us) * 1e-6 > self.config.fresh_age_s:
            return
        self._pose_sent_t_us[dest] = last.capture_t_us
        x, y, z = last.pos_ned_m.tolist()
        data = wire.att_pos_mocap(
            self._next_seq(dest), RELAY_SYSID, RELAY_COMPID, last.capture_t_us,
            last.q_ned_frd.tolist(), x, y, z, self._covariance,
        )  # fmt: skip
        self._counts["poses"] += 1
        self._link(t_us, dest, data)

    def _send_neighbors(
        self,
        t_us: int,
        dest: int,
        index: dict[int, int],
        nearest: list[list[int]],
        entries: list[_Entry],
    ) -> None:
        """One neighbour frame for dest: every other listed track, nearest first when dest is
        listed itself (so a vehicle that reads only part 0 has its closest neighbours), else by
        sysid. An empty flock still gets one message with count 0, so seq keeps counting.

        index: listed sysid -> its place in the listed tracks (ascending sysids); nearest: per
        listed track, the places of all listed tracks nearest first; entries: their packed
        fields, in listed order."""
        i_own = index.get(dest)
        if i_own is not None:
            order = [i for i in nearest[i_own] if i != i_own]
        else:
            order = list(range(len(entries)))
        others = [entries[i] for i in order]
        seq = self._seq.get(dest, -1) + 1
        seq %= _SEQ_MOD
        self._seq[dest] = seq
        parts = max(1, math.ceil(len(others) / NEIGHBORS_PER_MESSAGE))
        self._counts["neighbor_frames"] += 1
        for part in range(parts):
            chunk = others[part * NEIGHBORS_PER_MESSAGE : (part + 1) * NEIGHBORS_PER_MESSAGE]
            data = self._neighbor_message(dest, t_us, seq, part, parts, chunk)
            self._counts["neighbor_messages"] += 1
            self._link(t_us, dest, data)

    def _neighbor_message(
        self, dest: int, t_us: int, seq: int, part: int, parts: int, chunk: list[_Entry]
    ) -> bytes:
        """One US_NEIGHBOR_LIST part for dest's link, packed."""
        pad = NEIGHBORS_PER_MESSAGE - len(chunk)
        cols = [list(c) + [0] * pad for c in zip(*chunk, strict=True)] if chunk else [[0] * 8] * 10
        return wire.us_neighbor_list(
            self._next_seq(dest), RELAY_SYSID, RELAY_COMPID, t_us, seq, part, parts, len(chunk),
            cols,
        )  # fmt: skip
