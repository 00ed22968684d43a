"""MAVLink 2 over UDP, a datagram at a time: every Tidehold link (HIL, GCS, web GCS) frames packets so."""

from pymavlink.dialects.v20 import common as mavlink

MAX_DATAGRAM_BYTES = 2048


def parse_datagram(mav: mavlink.MAVLink, data: bytes, rejected: list | None = None) -> list:
    """The valid MAVLink messages of one whole datagram (bad bytes, CRC failures and unknown ids skipped).

    The parser's buffer is emptied first: a datagram holds whole packets, so what a bad one leaves behind
    must not corrupt the next; pymavlink has no public way to empty it, so its private fields are set to what
    a fresh parser holds (the pymavlink range is pinned in pyproject.toml, the fields tested in
    tests/test_sitl_hil.py). Unknown ids go because pymavlink cannot check their CRC, and its
    `MAVLink_unknown.id` is 0, HEARTBEAT's. The skipped BAD_DATA entries (their `reason` says why, e.g. a bad
    signature) are appended to `rejected` if given.
    """
    mav.buf, mav.buf_index, mav.expected_length = bytearray(), 0, mavlink.HEADER_LEN_V1 + 2
    try:
        messages = mav.parse_buffer(data) or []
    except mavlink.MAVError:
        return []
    if rejected is not None:
        rejected.extend(m for m in messages if isinstance(m, mavlink.MAVLink_bad_data))
    return [m for m in messages if not isinstance(m, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown)]


def pack(mav: mavlink.MAVLink, message) -> bytes:
    """The wire bytes of `message` with the next sequence number of `mav`."""
    data = message.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return data
