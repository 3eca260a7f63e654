"""Per-peer MAVLink links: each peer has its own parser (a byte stream per peer keeps partial
packets apart) and, when signing is set up on it, its own signing state.

Signing (MAVLink 2): optional per link because MAVSDK cannot sign. A key is set with SETUP_SIGNING
only over a trusted link and never while armed; an all-zero key turns signing off. A signed link
accepts only correctly signed packets (RADIO_STATUS excepted, as the signing spec allows) and
signs everything sent to it. The signing timestamp (10 us units since 2015-01-01) starts from the
one SETUP_SIGNING carried and advances with the vehicle clock, so the core never reads a wall
clock.
"""

from __future__ import annotations

from collections.abc import Hashable

import dialect
from dialect import mavlink

SIGNING_KEY_LEN = 32
# Unsigned messages a signed link still takes: radios inject RADIO_STATUS without keys.
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def pack_next(mav: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> bytes:
    """msg as bytes with mav's identity and next sequence number. (pymavlink's pack() leaves the
    sequence alone; only its send() advances it, and we never send through a file.)"""
    data = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return data


class SigningError(ValueError):
    """A SETUP_SIGNING refused; the link's signing is unchanged."""


class Link:
    """One peer: parser, packer, signing state."""

    def __init__(self, peer: Hashable, sysid: int, compid: int, trusted: bool) -> None:
        self.peer = peer
        self.trusted = trusted
        self.mav = dialect.codec(sysid, compid)
        self._signing_base: tuple[int, int] | None = None  # (timestamp_10us, t_us) at setup
        self.rejected = 0  # packets dropped: bad CRC, bad or missing signature, garbage
        self.sysids: set[int] = set()  # source systems heard on this link

    @property
    def signed(self) -> bool:
        return self.mav.signing.secret_key is not None

    def parse(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Every good message in data; bad data and badly signed packets are counted and dropped."""
        out: list[mavlink.MAVLink_message] = []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink.MAVError:
            self.rejected += 1
            return out
        for m in msgs:
            if m.get_type() in ("BAD_DATA", "UNKNOWN"):
                self.rejected += 1
            else:
                self.sysids.add(m.get_srcSystem())
                out.append(m)
        return out

    def setup_signing(self, key: bytes, initial_timestamp: int, t_us: int, armed: bool) -> None:
        """Apply SETUP_SIGNING's key; all zeros (with timestamp 0) disables signing."""
        if not self.trusted:
            raise SigningError("keys only over a trusted link")
        if armed:
            raise SigningError("keys not changed while armed")
        if len(key) != SIGNING_KEY_LEN:
            raise SigningError(f"signing key must be {SIGNING_KEY_LEN} bytes")
        if not any(key):
            self.mav.signing.secret_key = None
            self.mav.signing.sign_outgoing = False
            self.mav.signing.allow_unsigned_callback = None
            self._signing_base = None
            return
        if initial_timestamp <= 0:
            raise SigningError("signing needs a timestamp")
        self.mav.signing.secret_key = bytes(key)
        self.mav.signing.sign_outgoing = True
        self.mav.signing.link_id = 0
        self.mav.signing.timestamp = int(initial_timestamp)
        self.mav.signing.stream_timestamps = {}
        self.mav.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED
        self._signing_base = (int(initial_timestamp), int(t_us))

    def pack(self, msg: mavlink.MAVLink_message, t_us: int) -> bytes:
        if self._signing_base is not None:
            base_ts, base_us = self._signing_base
            self.mav.signing.timestamp = max(
                self.mav.signing.timestamp, base_ts + (t_us - base_us) // 10
            )
        return pack_next(self.mav, msg)
