"""The HIL link's three messages packed and parsed straight from their bytes: the lockstep's hot path.

pymavlink's general path builds a message object for every packet (20-30 µs each here, more than a plant
step); the lockstep exchanges three packets a step. So the link packs and parses ODOMETRY, HIL_SENSOR and
HIL_ACTUATOR_CONTROLS with their pymavlink layouts directly: the struct format in wire order, the CRC extra
and the id all come from the dialect's message class, nothing is retyped. Fields travel as flat lists or
tuples in wire order (`WireMessage.index` finds a field). Only an unsigned MAVLink 2 datagram holding exactly
one packet of the type is taken here; anything else (a hello, a signed or MAVLink 1 packet, junk) goes to
pymavlink's parser (`sim.hil.parse_datagram`), so the link accepts the same packets either way.
tests/test_sitl_wire.py holds both paths to pymavlink's bytes and messages.
"""

import struct

from pymavlink.dialects.v20 import common as mavlink

HEADER = struct.Struct("<BBBBBBBHB")  # magic, length, incompat, compat, seq, sysid, compid, msgid (24 bit)
CRC = struct.Struct("<H")
HEADER_BYTES, CRC_BYTES = HEADER.size, CRC.size


class WireMessage:
    """Packets of one MAVLink 2 message type, unsigned, from and to flat field values in wire order."""

    def __init__(self, message_class: type[mavlink.MAVLink_message]):
        if "s" in message_class.unpacker.format:
            raise ValueError(f"{message_class.msgname} has char arrays: not a wire-order flat message")
        self.message_class = message_class
        self.id = message_class.id
        self._struct = message_class.unpacker
        self._crc_extra = bytes([message_class.crc_extra])
        self._id_bytes = self.id.to_bytes(3, "little")
        self._index: dict[str, int | slice] = {}
        start = 0
        for name, length in zip(message_class.ordered_fieldnames, message_class.array_lengths, strict=True):
            self._index[name] = slice(start, start + length) if length else start
            start += max(length, 1)

    def index(self, name: str) -> int | slice:
        """Where field `name` sits in the flat wire-order values: an int, or a slice for an array."""
        return self._index[name]

    def span(self, first: str, last: str) -> slice:
        """The flat values from field `first` to field `last` inclusive, which must follow each other on the
        wire in the message's declared order (e.g. ODOMETRY's x … yawspeed)."""
        names = self.message_class.ordered_fieldnames
        declared = self.message_class.fieldnames
        i, j = names.index(first), names.index(last)
        if names[i : j + 1] != declared[declared.index(first) : declared.index(last) + 1]:
            raise ValueError(
                f"{first} … {last} of {self.message_class.msgname} are not contiguous on the wire"
            )
        start, stop = self._index[first], self._index[last]
        return slice(
            start.start if isinstance(start, slice) else start,
            stop.stop if isinstance(stop, slice) else stop + 1,
        )

    def values_of(self, message: mavlink.MAVLink_message) -> list:
        """The flat wire-order values of a pymavlink message of this type."""
        values = []
        for name in self.message_class.ordered_fieldnames:
            value = getattr(message, name)
            if isinstance(value, list | tuple):
                values.extend(value)
            else:
                values.append(value)
        return values

    def pack(self, mav: mavlink.MAVLink, values) -> bytes:
        """The packet of `values` from `mav`'s system and component with its next sequence number (as
        `sim.wire.datagram.pack`): trailing zero bytes of the payload cut, as pymavlink does in MAVLink 2."""
        payload = self._struct.pack(*values).rstrip(b"\0") or b"\0"
        seq = mav.seq
        mav.seq = (seq + 1) % 256
        msg_id = self.id
        header = HEADER.pack(
            0xFD, len(payload), 0, 0, seq, mav.srcSystem, mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16
        )
        crc = mavlink.x25crc(header[1:] + payload + self._crc_extra).crc
        return header + payload + CRC.pack(crc)

    def unpack(self, data: bytes) -> tuple | None:
        """The flat wire-order values of a datagram that is exactly one valid, unsigned MAVLink 2 packet of
        this type; None for anything else (then ask `sim.hil.parse_datagram`)."""
        length = len(data) - HEADER_BYTES - CRC_BYTES
        if length < 1 or data[0] != 0xFD or data[1] != length or data[2] or data[7:10] != self._id_bytes:
            return None
        (crc,) = CRC.unpack_from(data, len(data) - CRC_BYTES)
        if mavlink.x25crc(data[1:-CRC_BYTES] + self._crc_extra).crc != crc:
            return None
        payload = data[HEADER_BYTES:-CRC_BYTES]
        size = self._struct.size
        # MAVLink 2 cuts trailing zeros (put them back) and may carry extensions we do not know (drop them).
        payload = payload + bytes(size - length) if length < size else payload[:size]
        return self._struct.unpack(payload)


ODOMETRY = WireMessage(mavlink.MAVLink_odometry_message)
HIL_SENSOR = WireMessage(mavlink.MAVLink_hil_sensor_message)
HIL_ACTUATOR_CONTROLS = WireMessage(mavlink.MAVLink_hil_actuator_controls_message)

# Where the fields the link writes and reads sit in the wire values.
ODOMETRY_TIME, ODOMETRY_POSE = ODOMETRY.index("time_usec"), ODOMETRY.span("x", "yawspeed")  # x y z q ν
SENSOR_TIME, SENSOR_IMU = HIL_SENSOR.index("time_usec"), HIL_SENSOR.span("xacc", "zgyro")
SENSOR_PRESSURE, SENSOR_PRESSURE_ALT = HIL_SENSOR.index("abs_pressure"), HIL_SENSOR.index("pressure_alt")
SENSOR_TEMPERATURE = HIL_SENSOR.index("temperature")
SENSOR_FIELDS_UPDATED = HIL_SENSOR.index("fields_updated")
ACTUATOR_TIME, ACTUATOR_MODE = HIL_ACTUATOR_CONTROLS.index("time_usec"), HIL_ACTUATOR_CONTROLS.index("mode")
ACTUATOR_CONTROLS = HIL_ACTUATOR_CONTROLS.index("controls")
ODOMETRY_FRAMES = ODOMETRY.index("frame_id"), ODOMETRY.index("child_frame_id")
