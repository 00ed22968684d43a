"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) as implemented: there is no file system, so every request is NAKed
with FileNotFound and ground stations (QGroundControl, MAVProxy's param ftp) fall back to the parameter
protocol at once instead of timing out. ArduPilot's counterpart, with files: GCS_FTP.
"""

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["MESSAGE_HANDLERS", "nak_file_not_found"]

NAK, FILE_NOT_FOUND = 129, 10  # the opcode of a negative answer; its error code
PAYLOAD_BYTES = 251


def nak_file_not_found(request: bytes | list[int]) -> list[int]:
    """The payload answering `request` (seq, session, opcode at bytes 0..3): seq + 1, the session, NAK, size
    1, the request's opcode, offset 0, and the one data byte: error FileNotFound."""
    seq = (request[0] | request[1] << 8) + 1
    header = [seq & 0xFF, (seq >> 8) & 0xFF, request[2], NAK, 1, request[3], 0, 0, 0, 0, 0, 0]
    reply = [*header, FILE_NOT_FOUND]
    return reply + [0] * (PAYLOAD_BYTES - len(reply))


def on_ftp(link, peer, msg, now_s: float) -> None:
    if msg.target_system not in (0, link.sysid) or len(msg.payload) < 4:
        return
    reply = nak_file_not_found(msg.payload)
    link.send(peer, mavlink.MAVLink_file_transfer_protocol_message(0, *link.source(msg), reply))


MESSAGE_HANDLERS = {"FILE_TRANSFER_PROTOCOL": on_ftp}
