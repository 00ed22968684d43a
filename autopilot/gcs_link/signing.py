"""MAVLink 2 message signing: the secret key, and setting up each peer's parser and packer with it.

A key is 32 bytes: read from a file (32 raw bytes, or 64 hex digits), or the SHA-256 of a passphrase as
MAVProxy's `signing setup PASSPHRASE` makes it. With a key, every incoming message must carry a valid
signature with a timestamp newer than the last one seen on its stream (replays are refused); the one
exception is RADIO_STATUS, which radios inject unsigned. Timestamps are in 10 µs units since 2015-01-01
(MAVLink).
"""

import hashlib
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["KEY_BYTES", "key_from_file", "key_from_passphrase", "now_timestamp", "setup"]

KEY_BYTES = 32
EPOCH_2015_S = 1420070400
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def key_from_passphrase(passphrase: str) -> bytes:
    """MAVProxy's key of a passphrase: sha256(passphrase)."""
    return hashlib.sha256(passphrase.encode()).digest()


def key_from_file(path: Path) -> bytes:
    """The key in `path`: 32 raw bytes or 64 hex digits (ValueError otherwise)."""
    data = Path(path).read_bytes()
    if len(data) == KEY_BYTES:
        return data
    try:
        key = bytes.fromhex(data.decode().strip())
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_BYTES:
        raise ValueError(f"{path}: a signing key is {KEY_BYTES} bytes or {2 * KEY_BYTES} hex digits")
    return key


def now_timestamp() -> int:
    """The signing timestamp of the wall clock now [10 µs since 2015-01-01]."""
    return int((time.time() - EPOCH_2015_S) * 1e5)


def _allow_unsigned(mav, msg_id: int) -> bool:
    return msg_id in UNSIGNED_ALLOWED


def setup(mav: mavlink.MAVLink, key: bytes | None, link_id: int, stream_timestamps: dict) -> None:
    """Sign and check with `key` on `mav` (None: signing off).

    stream_timestamps is shared by every peer so that a message replayed from another address is refused too.
    """
    s = mav.signing
    if key is None:
        s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = None, False, None
        return
    s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = key, True, _allow_unsigned
    s.link_id = link_id & 0xFF
    s.stream_timestamps = stream_timestamps
    s.timestamp = max(s.timestamp, now_timestamp())
