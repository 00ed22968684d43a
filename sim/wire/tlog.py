"""MAVLink telemetry logs (.tlog) of a link's traffic, both ways.

A tlog is a sequence of packets, each an 8-byte big-endian timestamp [µs since the Unix epoch, wall clock] and
the packet's raw bytes: what MAVProxy and QGroundControl write, and what pymavlink's
`mavutil.mavlink_connection(path)` and MAVExplorer read.
"""

import socket
import struct
import time
from pathlib import Path

V1_MAGIC, V2_MAGIC = 0xFE, 0xFD
V1_OVERHEAD, V2_OVERHEAD, V2_SIGNATURE = 8, 12, 13  # header + CRC bytes; signature block
V2_SIGNED = 0x01  # incompat_flags bit


def packets(datagram: bytes) -> list[bytes]:
    """The MAVLink 1 and 2 packets of a datagram, cut by their framing (bytes that do not frame: skipped)."""
    found, i = [], 0
    while i + 3 <= len(datagram):
        magic, payload_len = datagram[i], datagram[i + 1]
        if magic == V2_MAGIC:
            length = V2_OVERHEAD + payload_len + (V2_SIGNATURE if datagram[i + 2] & V2_SIGNED else 0)
        elif magic == V1_MAGIC:
            length = V1_OVERHEAD + payload_len
        else:
            i += 1
            continue
        if i + length > len(datagram):
            break
        found.append(datagram[i : i + length])
        i += length
    return found


class Tlog:
    """A .tlog file, written packet by packet."""

    def __init__(self, path: str | Path):
        self._file = Path(path).open("wb")  # noqa: SIM115 (open as long as the link; `close` closes it)

    def write(self, datagram: bytes) -> None:
        stamp = struct.pack(">Q", time.time_ns() // 1000)
        for packet in packets(datagram):
            self._file.write(stamp + packet)

    def close(self) -> None:
        self._file.close()


class RecordingSocket:
    """A UDP socket that also writes every datagram it sends or receives to a `Tlog` (closed with it).

    It stands in for the socket of a link (e.g. `GcsLink.sock`); everything else is the socket's own.
    """

    def __init__(self, sock: socket.socket, tlog: Tlog):
        self._sock, self._tlog = sock, tlog

    def fileno(self) -> int:
        return self._sock.fileno()

    def recvfrom(self, size: int):
        data, addr = self._sock.recvfrom(size)
        self._tlog.write(data)
        return data, addr

    def sendto(self, data: bytes, addr) -> int:
        sent = self._sock.sendto(data, addr)
        self._tlog.write(data)
        return sent

    def close(self) -> None:
        self._sock.close()
        self._tlog.close()

    def __getattr__(self, name: str):
        return getattr(self._sock, name)
