"""The vehicle's MAVLink 2 signing: one key for the whole system, enforced on every link.

The MAVLink signing spec gives a system one secret key; once it is set, every link of the system
signs what it sends and accepts only packets signed with that key. So an unsigned command is
refused whatever address it comes from (a second UDP port of the ground station's host included),
and a tool that cannot sign (MAVSDK) still reads the signed telemetry but is told, in a
STATUSTEXT, why its commands go unanswered.

Unsigned packets still taken while signing is on:
- RADIO_STATUS from any link: radios inject it without keys (the spec's example; ArduPilot and
  MAVProxy also allow ArduPilot's RADIO, which is not in our dialect).
- On a trusted link only (a physically secure one, the spec's link-specific exception):
  SETUP_SIGNING, so the owner can replace or clear a lost key without being locked out
  (never while armed), and the position feed (ATT_POS_MOCAP, VISION_POSITION_ESTIMATE,
  ODOMETRY, US_NEIGHBOR_LIST), which the tracking relay sends and is sensor data, not a command.

A packet with a bad signature counts as unsigned. The signature is verified before any stream
timestamp is stored (dialect/generate.py), so a forged packet changes nothing.

Timestamps (10 us units since 2015-01-01 UTC) start from SETUP_SIGNING's initial_timestamp, or
from the persisted one raised to a floor the shell gives (its wall clock), and then advance with
the vehicle clock; the core never reads a clock.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from dialect import mavlink

SIGNING_KEY_LEN = 32
UNSIGNED_ANY_LINK = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
UNSIGNED_TRUSTED_LINK = frozenset(
    {
        mavlink.MAVLINK_MSG_ID_SETUP_SIGNING,
        mavlink.MAVLINK_MSG_ID_ATT_POS_MOCAP,
        mavlink.MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE,
        mavlink.MAVLINK_MSG_ID_ODOMETRY,
        mavlink.MAVLINK_MSG_ID_US_NEIGHBOR_LIST,
    }
)
_IFLAG_SIGNED = 0x01


class SigningError(ValueError):
    """A key change refused; signing is unchanged."""


@dataclass(frozen=True, slots=True)
class SigningKey:
    """What is persisted beside the parameters: the key and the last timestamp used."""

    key: bytes
    timestamp_10us: int

    def __post_init__(self) -> None:
        if len(self.key) != SIGNING_KEY_LEN or not any(self.key):
            raise ValueError(f"a signing key is {SIGNING_KEY_LEN} bytes, not all zero")
        if self.timestamp_10us <= 0:
            raise ValueError("a signing timestamp must be positive")


class SystemSigning:
    """The shared signing state of one vehicle. `attach(codec)` makes a codec (a link's parser,
    the broadcast packer) use it; `advance(t_us)` before packing keeps the timestamp moving."""

    def __init__(self, saved: SigningKey | None = None, floor_10us: int = 0, t_us: int = 0) -> None:
        self.state = mavlink.MAVLinkSigning()
        self._base: tuple[int, int] | None = None  # (timestamp_10us, t_us) it advances from
        if saved is not None:
            self._enable(saved.key, max(saved.timestamp_10us, floor_10us), t_us)

    @property
    def enabled(self) -> bool:
        return self.state.secret_key is not None

    def attach(self, codec: mavlink.MAVLink) -> None:
        codec.signing = self.state

    def advance(self, t_us: int) -> None:
        if self._base is not None:
            base_ts, base_us = self._base
            self.state.timestamp = max(self.state.timestamp, base_ts + (t_us - base_us) // 10)

    def saved(self) -> SigningKey | None:
        """The key and timestamp to persist (None: signing off)."""
        if self.state.secret_key is None:
            return None
        return SigningKey(bytes(self.state.secret_key), int(self.state.timestamp))

    def setup(
        self, key: bytes, initial_timestamp: int, t_us: int, *, trusted: bool, armed: bool
    ) -> None:
        """SETUP_SIGNING: a new key, or all zeros (timestamp 0) to turn signing off."""
        if not trusted:
            raise SigningError("keys only over a trusted link")
        if armed:
            raise SigningError("keys not changed while armed")
        if len(key) != SIGNING_KEY_LEN:
            raise SigningError(f"signing key must be {SIGNING_KEY_LEN} bytes")
        if not any(key):
            self.state.secret_key = None
            self.state.sign_outgoing = False
            self.state.allow_unsigned_callback = None
            self.state.stream_timestamps = {}
            self._base = None
            return
        if initial_timestamp <= 0:
            raise SigningError("signing needs a timestamp")
        self._enable(key, int(initial_timestamp), t_us)

    def _enable(self, key: bytes, timestamp_10us: int, t_us: int) -> None:
        s = self.state
        s.secret_key = bytes(key)
        s.sign_outgoing = True
        s.link_id = 0
        s.timestamp = timestamp_10us
        s.stream_timestamps = {}
        # The codec lets every unsigned (or badly signed) packet through as unsigned; what may
        # pass is decided per link in `refusal`, which knows whether the link is trusted.
        s.allow_unsigned_callback = lambda _mav, _msg_id: True
        self._base = (timestamp_10us, int(t_us))

    def refusal(self, msg: mavlink.MAVLink_message, trusted: bool) -> str:
        """Why msg must be dropped ("" to take it): unsigned or badly signed while signing is on,
        and not one of the messages the module docstring lists."""
        if self.state.secret_key is None or msg.get_signed():
            return ""
        msg_id = msg.get_msgId()
        if msg_id in UNSIGNED_ANY_LINK or (trusted and msg_id in UNSIGNED_TRUSTED_LINK):
            return ""
        raw = msg.get_msgbuf()
        if len(raw) > 2 and raw[0] == mavlink.PROTOCOL_MARKER_V2 and raw[2] & _IFLAG_SIGNED:
            return f"bad signature on {msg.get_type()}: key or timestamp"
        return f"unsigned {msg.get_type()} refused: signing on"


def signing_key_path(params_path: Path) -> Path:
    """Where a vehicle keeps its key: beside its parameter file (vehicle1.params ->
    vehicle1.signing)."""
    return params_path.with_suffix(".signing")


def load_signing_key(path: Path) -> SigningKey | None:
    """The key saved at path (None when there is no file). ValueError names a bad file."""
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
        return SigningKey(bytes.fromhex(data["key"]), int(data["timestamp_10us"]))
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"signing key file {path}: {exc}") from None


def save_signing_key(path: Path, key: SigningKey | None) -> None:
    """Write key to path (readable by the owner only), or remove the file for None. Written to a
    temporary file first, so a crash never leaves half a key."""
    if key is None:
        path.unlink(missing_ok=True)
        return
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        json.dump({"key": key.key.hex(), "timestamp_10us": key.timestamp_10us}, f)
    os.replace(tmp, path)
