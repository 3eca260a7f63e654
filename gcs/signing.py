"""MAVLink 2 signing for the GCS: the key, and a packer that signs with it.

The key comes from a passphrase exactly as MAVProxy derives it (`signing setup PASSPHRASE`:
SHA-256 of the passphrase), so the same words sign in MAVProxy and in our GCS. Timestamps follow
the wall clock (10 us units since 2015, `dialect.signing_timestamp_10us`); MAVProxy, too, raises
its timestamp to the clock now and then so that an idle link does not fall behind.
"""

from __future__ import annotations

import hashlib
from typing import Any

from dialect import signing_timestamp_10us

SIGNING_KEY_LEN = 32


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte signing key for a passphrase (MAVProxy's derivation)."""
    if not passphrase:
        raise ValueError("a signing passphrase must not be empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def sign_with(packer: Any, key: bytes, unix_s: float, link_id: int = 0) -> None:
    """Make packer (a dialect codec) sign everything it packs with key from now on."""
    if len(key) != SIGNING_KEY_LEN:
        raise ValueError(f"a signing key is {SIGNING_KEY_LEN} bytes, got {len(key)}")
    packer.signing.secret_key = bytes(key)
    packer.signing.sign_outgoing = True
    packer.signing.link_id = link_id
    packer.signing.timestamp = signing_timestamp_10us(unix_s)


def keep_up_with_clock(packer: Any, unix_s: float) -> None:
    """Raise packer's signing timestamp to the wall clock (never lower it)."""
    if packer.signing.sign_outgoing:
        now = signing_timestamp_10us(unix_s)
        packer.signing.timestamp = max(packer.signing.timestamp, now)
