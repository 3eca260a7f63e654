"""Per-peer MAVLink links: each peer has its own parser, so a byte stream per peer keeps partial
packets apart. Signing is the system's, not the link's (autopilot/mavlink/signing.py): every
link's parser shares it, and what a signed vehicle refuses from an unsigned peer is decided here
with the link's trust.
"""

from __future__ import annotations

from collections.abc import Hashable

import dialect
from autopilot.mavlink.signing import SystemSigning
from dialect import mavlink
from dialect.fast_parse import parse

# A peer whose packets of one kind are refused for want of a signature hears why at most this
# often per kind (so a refused command is told even while its heartbeats are refused too).
REFUSAL_NOTICE_US = 5_000_000


def pack_next(mav: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> bytes:
    """msg as bytes with mav's identity and next sequence number. (pymavlink's pack() leaves the
    sequence alone; only its send() advances it, and we never send through a file.)"""
    data = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return data


class Link:
    """One peer: its parser, whether it is trusted (may set keys), what it was refused."""

    def __init__(
        self, peer: Hashable, sysid: int, compid: int, trusted: bool, signing: SystemSigning
    ) -> None:
        self.peer = peer
        self.trusted = trusted
        self.mav = dialect.codec(sysid, compid)
        self._signing = signing
        signing.attach(self.mav)
        self.rejected = 0  # packets dropped: bad CRC, unsigned or badly signed, garbage
        self.sysids: set[int] = set()  # source systems heard on this link
        self._untold: dict[str, str] = {}  # message type -> reason, refused and not yet told
        self._told_us: dict[str, int] = {}  # message type -> when its refusal was last told

    def parse(self, data: bytes) -> list[mavlink.MAVLink_message]:
        """Every good message in data; bad data and refused packets are counted and dropped."""
        out: list[mavlink.MAVLink_message] = []
        try:
            msgs = parse(self.mav, data)
        except mavlink.MAVError:
            self.rejected += 1
            return out
        for m in msgs:
            if m.get_type() in ("BAD_DATA", "UNKNOWN"):
                self.rejected += 1
                continue
            why = self._signing.refusal(m, self.trusted)
            if why:
                self.rejected += 1
                self._untold[m.get_type()] = why
                continue
            self.sysids.add(m.get_srcSystem())
            out.append(m)
        return out

    def refusals_to_tell(self, t_us: int) -> list[str]:
        """Reasons to send this peer now: each kind of refused message once per
        REFUSAL_NOTICE_US."""
        out = []
        for kind, why in self._untold.items():
            told = self._told_us.get(kind)
            if told is None or t_us - told >= REFUSAL_NOTICE_US:
                self._told_us[kind] = t_us
                out.append(why)
        self._untold.clear()
        return out
