"""MAVLink 2 message signing: the secret key, the replay state, and setting up each peer's parser and packer.

A key is 32 bytes: read from a file (32 raw bytes, or 64 hex digits), or the SHA-256 of a passphrase as
MAVProxy's `signing setup PASSPHRASE` makes it. With a key, every incoming message must carry a valid
signature with a timestamp newer than the last one seen on its stream (link id, system id, component id;
shared by every peer, so a message replayed from another address is refused too); the one exception is
RADIO_STATUS, which radios inject unsigned. Timestamps are in 10 µs units since 2015-01-01 (MAVLink).

`Signing` replaces pymavlink's check (`MAVLink.check_signature`), which stores a packet's timestamp before
it checks its signature: one packet with a wrong key and a maximal timestamp locked the real ground station
out of its stream. Here the signature is checked first, and only a verified packet moves the replay state.

Like ArduPilot (GCS_Signing.cpp: the key and the timestamp saved every 30 s), the key and the replay state are
saved to a state file (`--state-dir`) every SAVE_PERIOD_S and at a clean stop, and restored at start: after a
crash every stream's timestamp is restored SAVE_PERIOD_S ahead (the margin covers what arrived after the last
save), and a new stream must be newer than everything seen before the restart, so a packet captured before a
restart is never accepted after it.
"""

import functools
import hashlib
import hmac
import time
from collections import Counter
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from sim.wire.state_file import StateFileError, read_json, write_json

__all__ = [
    "KEY_BYTES",
    "SAVE_PERIOD_S",
    "Signing",
    "key_from_args",
    "key_from_file",
    "key_from_passphrase",
    "now_timestamp",
]

KEY_BYTES = 32
EPOCH_2015_S = 1420070400
TICKS_PER_S = 100_000  # signing timestamps count 10 µs
NEW_STREAM_WINDOW = 60 * TICKS_PER_S  # a new stream may be this much behind our clock (pymavlink, ArduPilot)
SAVE_PERIOD_S = 10.0
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
FILE_NAME = "signing.json"


def key_from_passphrase(passphrase: str) -> bytes:
    """MAVProxy's key of a passphrase: sha256(passphrase)."""
    return hashlib.sha256(passphrase.encode()).digest()


def key_from_file(path: Path) -> bytes:
    """The key in `path`: 32 raw bytes or 64 hex digits (ValueError otherwise)."""
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ValueError(f"signing key {path}: {error.strerror or error}") from error
    if len(data) == KEY_BYTES:
        return data
    try:
        key = bytes.fromhex(data.decode().strip())
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_BYTES:
        raise ValueError(f"{path}: a signing key is {KEY_BYTES} bytes or {2 * KEY_BYTES} hex digits")
    return key


def key_from_args(args) -> bytes | None:
    """The key of the options --signing-key-file / --signing-passphrase (None: neither); ValueError."""
    if args.signing_key_file is not None:
        return key_from_file(args.signing_key_file)
    if args.signing_passphrase is not None:
        return key_from_passphrase(args.signing_passphrase)
    return None


def now_timestamp() -> int:
    """The signing timestamp of the wall clock now [10 µs since 2015-01-01]."""
    return int((time.time() - EPOCH_2015_S) * TICKS_PER_S)


class Signing:
    """One link's signing: its key, the replay state of every stream, the refused packets counted by reason.

    Parameters
    ----------
    key : 32-byte key, or None (signing off)
    state_dir : where the key and the replay state are kept across restarts (None: not kept)
    """

    def __init__(self, key: bytes | None, state_dir: Path | None = None):
        self.key = key
        self.streams: dict[tuple[int, int, int], int] = {}  # (link id, sysid, compid) → last timestamp
        self.floor = 0  # a new stream must be newer than this (everything seen before a restart)
        self.timestamp = now_timestamp()  # the newest timestamp seen or sent
        self.refused: Counter = Counter()  # "unsigned", "bad signature", "replay"
        self._path = None if state_dir is None else Path(state_dir) / FILE_NAME
        self._saved = None
        self._check_failed = False

    @property
    def on(self) -> bool:
        return self.key is not None

    # ---- persistence -------------------------------------------------------------------------------------

    def load(self) -> str | None:
        """Restore the saved state (its key only when none was given); a warning when the file is unusable
        (StateFileError's text), else None."""
        if self._path is None:
            return None
        try:
            data = read_json(self._path)
        except StateFileError as error:
            return f"{error}; signing state ignored"
        if data is None:
            return None
        try:
            saved_key = bytes.fromhex(data["key"]) if data["key"] else None
            streams = {(int(s[0]), int(s[1]), int(s[2])): int(s[3]) for s in data["streams"]}
            timestamp, clean = int(data["timestamp"]), bool(data["clean"])
            if saved_key is not None and len(saved_key) != KEY_BYTES:
                raise ValueError("key length")
        except (KeyError, IndexError, TypeError, ValueError):
            return f"{self._path}: malformed signing state, ignored"
        margin = 0 if clean else int(SAVE_PERIOD_S * TICKS_PER_S)
        if self.key is None:
            self.key = saved_key
        self.streams = {k: t + margin for k, t in streams.items()}
        self.floor = max([timestamp, *streams.values()]) + margin
        self.timestamp = max(self.timestamp, self.floor)
        return None

    def save(self, clean: bool = False) -> str | None:
        """Write the state file if the state changed since the last save (clean: at a clean stop); why it
        could not be written, or None."""
        if self._path is None:
            return None
        data = {
            "key": self.key.hex() if self.key else "",
            "timestamp": self.timestamp,
            "streams": sorted([*k, t] for k, t in self.streams.items()),
            "clean": clean,
        }
        if data == self._saved:
            return None
        try:
            write_json(self._path, data, private=True)
        except OSError as error:
            return f"{self._path}: signing state not saved ({error.strerror or error})"
        self._saved = data
        return None

    # ---- checking and signing ------------------------------------------------------------------------------

    def attach(self, mav: mavlink.MAVLink, link_id: int) -> None:
        """Make `mav` sign its messages and check incoming ones with this state (or neither when off)."""
        s = mav.signing
        if self.key is None:
            s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = None, False, None
            return
        s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = self.key, True, self._allow_unsigned
        s.link_id = link_id & 0xFF
        s.timestamp = max(s.timestamp, self.timestamp, now_timestamp())
        mav.check_signature = functools.partial(self.check, mav)

    def check(self, mav: mavlink.MAVLink, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """Whether a signed packet verifies and is new on its stream; only then is its timestamp stored."""
        digest = hashlib.sha256(self.key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return self._refuse("bad signature")
        stream = (msgbuf[-13], src_system, src_component)
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        last = self.streams.get(stream)
        if last is None:
            last = max(self.floor, self.timestamp - NEW_STREAM_WINDOW)
        if timestamp <= last:
            return self._refuse("replay")
        self.streams[stream] = timestamp
        self.timestamp = max(self.timestamp, timestamp)
        mav.signing.timestamp = max(mav.signing.timestamp, timestamp)
        return True

    def _refuse(self, reason: str) -> bool:
        self.refused[reason] += 1
        self._check_failed = True
        return False

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        """pymavlink asks this for unsigned packets and for signed ones that failed `check`."""
        failed, self._check_failed = self._check_failed, False
        if msg_id in UNSIGNED_ALLOWED:
            return True
        if not failed:
            self.refused["unsigned"] += 1
        return False

    def tick(self, mav: mavlink.MAVLink) -> None:
        """Keep a packer's clock up with the wall clock (and ours with what it sent)."""
        if self.key is not None:
            mav.signing.timestamp = max(mav.signing.timestamp, now_timestamp())
            self.timestamp = max(self.timestamp, mav.signing.timestamp)
