"""The bodies file: which mocap rigid body is which vehicle, and where the arena frame is.

    # bodies.toml
    [frame]                 # the mocap system's axes as arena NED
    north = "x"             # the mocap axis pointing north: x, -x, y, -y, z or -z
    east = "z"
    down = "-y"             # (Motive's default is Y up: x north, z east, -y down)
    origin = [0.0, 0.0, 0.0]  # the arena origin (floor centre) in mocap coordinates and units
    units = "m"             # "m" or "mm"
    latency_ms = 6.5        # capture to arrival at the relay: a pose is stamped arrival - this

    [checks]
    max_speed_mps = 6.0     # a body moving more than this speed times the time between two
    jump_margin_m = 0.05    # frames, plus this margin (arrival stamps jitter), has jumped
    settle_frames = 10      # after a jump, consistent frames in a row before it is good again

    [[body]]
    name = "heli1"          # the rigid body's name in the mocap software
    sysid = 1               # the vehicle's MAVLink system id

The three axes must make a right-handed frame (a mirror would turn every attitude inside out). A
rigid body's own axes are taken to be the mocap axes at the moment it was defined, so define it
with the helicopter level and its nose pointing north: then body x, y, z map to FRD as the mocap
axes map to NED.

`BodyMonitor` applies the file to each frame the client reads and flags what must not be relayed
as good: an expected body missing from the frame, a body under a name the file does not list (a
renamed body), a position that jumps.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sitl.mocap.sample import MAX_VEHICLE_SYSID, MocapSample

AXES = {"x": 0, "y": 1, "z": 2}
UNITS_M = {"m": 1.0, "mm": 0.001}


class BodiesError(ValueError):
    pass


def _axis_row(text: Any, where: str) -> np.ndarray:
    if not isinstance(text, str) or text.lstrip("+-") not in AXES or len(text) > 2:
        raise BodiesError(f"{where}: expected one of x, -x, y, -y, z, -z, got {text!r}")
    row = np.zeros(3)
    row[AXES[text.lstrip("+-")]] = -1.0 if text.startswith("-") else 1.0
    return row


@dataclass(frozen=True)
class ArenaFrame:
    """Mocap coordinates -> arena NED. c_ned_mocap: rows are north, east, down in mocap axes
    (a proper rotation); origin: the arena origin in mocap coordinates and units; scale_m: metres
    per mocap unit."""

    c_ned_mocap: np.ndarray = field(default_factory=lambda: np.eye(3))
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale_m: float = 1.0

    def __post_init__(self) -> None:
        c = np.array(self.c_ned_mocap, dtype=float)
        if c.shape != (3, 3) or not np.allclose(c @ c.T, np.eye(3)):
            raise BodiesError("frame: north, east and down must be three different axes")
        if np.linalg.det(c) < 0:
            raise BodiesError("frame: north, east, down is left-handed (a mirror image)")
        c.setflags(write=False)
        object.__setattr__(self, "c_ned_mocap", c)

    def to_ned(self, position: np.ndarray, quat_xyzw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A mocap pose (position, NatNet-order quaternion x y z w) as (pos_ned_m, q_ned_frd)."""
        c = self.c_ned_mocap
        pos = c @ ((np.asarray(position, float) - self.origin) * self.scale_m)
        q = np.asarray(quat_xyzw, float)
        # Conjugating by the frame rotation turns the vector part and keeps the scalar part.
        q_ned = np.concatenate(([q[3]], c @ q[:3]))
        return pos, q_ned / np.linalg.norm(q_ned)

    def from_ned(
        self, pos_ned_m: np.ndarray, q_ned_frd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The inverse of to_ned: (position, quaternion x y z w) in the mocap's frame and units."""
        c = self.c_ned_mocap
        position = c.T @ np.asarray(pos_ned_m, float) / self.scale_m + self.origin
        q = np.asarray(q_ned_frd, float)
        return position, np.concatenate((c.T @ q[1:], [q[0]]))


@dataclass(frozen=True)
class BodiesConfig:
    sysid_by_name: dict[str, int]
    frame: ArenaFrame = field(default_factory=ArenaFrame)
    latency_s: float = 0.0
    max_speed_mps: float = 6.0
    jump_margin_m: float = 0.05
    settle_frames: int = 10


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise BodiesError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def parse_bodies(text: str, source: str = "<string>") -> BodiesConfig:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise BodiesError(f"{source}: {exc}") from None
    if unknown := set(doc) - {"frame", "checks", "body"}:
        raise BodiesError(f"{source}: unknown section(s) {sorted(unknown)}")
    frame_doc = doc.get("frame", {})
    if unknown := set(frame_doc) - {"north", "east", "down", "origin", "units", "latency_ms"}:
        raise BodiesError(f"{source}: unknown frame key(s) {sorted(unknown)}")
    rows = [
        _axis_row(frame_doc.get(k, d), f"{source}: frame.{k}")
        for k, d in (("north", "x"), ("east", "y"), ("down", "z"))
    ]
    origin = frame_doc.get("origin", [0.0, 0.0, 0.0])
    if not isinstance(origin, list) or len(origin) != 3:
        raise BodiesError(f"{source}: frame.origin: expected three numbers, got {origin!r}")
    units = frame_doc.get("units", "m")
    if units not in UNITS_M:
        raise BodiesError(f"{source}: frame.units: expected m or mm, got {units!r}")
    try:
        frame = ArenaFrame(
            np.array(rows),
            tuple(_number(v, f"{source}: frame.origin") for v in origin),  # type: ignore[arg-type]
            UNITS_M[units],
        )
    except BodiesError as exc:
        raise BodiesError(f"{source}: {exc}") from None
    latency_ms = _number(frame_doc.get("latency_ms", 0.0), f"{source}: frame.latency_ms")
    if latency_ms < 0:
        raise BodiesError(f"{source}: frame.latency_ms must not be negative")
    checks = doc.get("checks", {})
    if unknown := set(checks) - {"max_speed_mps", "jump_margin_m", "settle_frames"}:
        raise BodiesError(f"{source}: unknown checks key(s) {sorted(unknown)}")
    max_speed = _number(checks.get("max_speed_mps", 6.0), f"{source}: checks.max_speed_mps")
    margin = _number(checks.get("jump_margin_m", 0.05), f"{source}: checks.jump_margin_m")
    settle = checks.get("settle_frames", 10)
    if margin < 0:
        raise BodiesError(f"{source}: checks.jump_margin_m must not be negative")
    if max_speed <= 0:
        raise BodiesError(f"{source}: checks.max_speed_mps must be positive")
    if isinstance(settle, bool) or not isinstance(settle, int) or settle < 1:
        raise BodiesError(f"{source}: checks.settle_frames must be a positive integer")
    by_name: dict[str, int] = {}
    for i, body in enumerate(doc.get("body", [])):
        where = f"{source}: body[{i}]"
        name, sysid = body.get("name"), body.get("sysid")
        if not isinstance(name, str) or not name:
            raise BodiesError(f"{where}.name: expected the rigid body's name")
        if isinstance(sysid, bool) or not isinstance(sysid, int):
            raise BodiesError(f"{where}.sysid: expected an integer")
        if not 1 <= sysid <= MAX_VEHICLE_SYSID:
            raise BodiesError(f"{where}.sysid: {sysid} is not in 1..{MAX_VEHICLE_SYSID}")
        if name in by_name:
            raise BodiesError(f"{where}: body {name!r} is listed twice")
        if sysid in by_name.values():
            raise BodiesError(f"{where}: sysid {sysid} is given to two bodies")
        by_name[name] = sysid
    if not by_name:
        raise BodiesError(f"{source}: no [[body]]")
    return BodiesConfig(by_name, frame, latency_ms / 1000.0, max_speed, margin, settle)


def load_bodies(path: str | Path) -> BodiesConfig:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise BodiesError(f"{p}: {exc.strerror}") from None
    return parse_bodies(text, str(p))


# Why a body's pose in a frame was not relayed (events; a settling body makes none).
MISSING = "missing"
JUMP = "jump"


@dataclass
class BodyStats:
    """Per body since the start: frames relayed as good and flagged, by reason."""

    good: int = 0
    missing: int = 0
    jumps: int = 0
    settling: int = 0
    first_good_t_us: int | None = None
    last_good_t_us: int | None = None

    def rate_hz(self) -> float:
        """Good poses per second between the first and the last."""
        if self.first_good_t_us is None or self.last_good_t_us is None or self.good < 2:
            return 0.0
        span_s = (self.last_good_t_us - self.first_good_t_us) / 1e6
        return (self.good - 1) / span_s if span_s > 0 else 0.0


@dataclass
class _BodyTrack:
    last_pos: np.ndarray | None = None
    last_t_us: int = 0
    settle_left: int = 0


class BodyMonitor:
    """Mocap frames (name -> pose in mocap terms) in, good MocapSamples out, flags counted.

    A body is good when its name is in the file, it is in the frame, and it has moved no more
    than max_speed_mps times the time since its last frame plus jump_margin_m. After a jump the
    body is held until settle_frames frames in a row agree with each other, so a marker swap
    that lasts is taken as the new truth only once it is steady. Names the file does not list are
    counted in `unknown` (a body renamed in the mocap software shows up as its old name missing
    and a new name unknown)."""

    def __init__(self, config: BodiesConfig) -> None:
        self.config = config
        self.stats = {name: BodyStats() for name in config.sysid_by_name}
        self.unknown: dict[str, int] = {}
        self.events: list[tuple[int, str, str]] = []  # (t_us, body name, what), first of each
        self._tracks = {name: _BodyTrack() for name in config.sysid_by_name}
        self._state: dict[str, str] = {}

    def _note(self, t_us: int, name: str, what: str) -> None:
        if self._state.get(name) != what:
            self._state[name] = what
            self.events.append((t_us, name, what))

    def frame(
        self, arrival_t_us: int, bodies: dict[str, tuple[np.ndarray, np.ndarray]]
    ) -> list[MocapSample]:
        """One frame: bodies maps rigid-body name -> (position, quaternion x y z w) in mocap
        terms, only bodies tracked in this frame. Returns the good ones as samples stamped
        arrival_t_us - latency."""
        cfg = self.config
        capture_t_us = arrival_t_us - round(cfg.latency_s * 1e6)
        for name in bodies:
            if name not in cfg.sysid_by_name:
                if name not in self.unknown:
                    self.events.append((arrival_t_us, name, "unknown body"))
                self.unknown[name] = self.unknown.get(name, 0) + 1
        out = []
        for name, sysid in cfg.sysid_by_name.items():
            stats, track = self.stats[name], self._tracks[name]
            if name not in bodies:
                stats.missing += 1
                self._note(arrival_t_us, name, MISSING)
                continue
            position, quat = bodies[name]
            pos, q = cfg.frame.to_ned(position, quat)
            if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
                stats.missing += 1
                self._note(arrival_t_us, name, MISSING)
                continue
            if track.last_pos is not None:
                dt_s = max((capture_t_us - track.last_t_us) / 1e6, 0.0)
                moved_m = float(np.linalg.norm(pos - track.last_pos))
                jumped = moved_m > cfg.max_speed_mps * dt_s + cfg.jump_margin_m
            else:
                jumped = False
            track.last_pos, track.last_t_us = pos, capture_t_us
            if jumped:
                stats.jumps += 1
                track.settle_left = cfg.settle_frames
                self._note(arrival_t_us, name, JUMP)
                continue
            if track.settle_left > 0:
                track.settle_left -= 1
                stats.settling += 1
                continue
            stats.good += 1
            stats.last_good_t_us = capture_t_us
            if stats.first_good_t_us is None:
                stats.first_good_t_us = capture_t_us
            self._note(arrival_t_us, name, "good")
            out.append(MocapSample(sysid, capture_t_us, pos, q))
        return out
