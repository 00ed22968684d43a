"""The HIL link's hot path (`sim.wire.fastpath`) against pymavlink: the same bytes out, the same values in."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim.wire.datagram import pack, parse_datagram
from sim.wire.fastpath import HIL_ACTUATOR_CONTROLS, HIL_SENSOR, ODOMETRY, WireMessage


def messages(rng: np.random.Generator):
    """One message of each hot type with random values (and zeros at the end, which MAVLink 2 cuts)."""
    f = lambda n: [float(np.float32(v)) for v in rng.normal(size=n)]  # noqa: E731
    yield (
        ODOMETRY,
        mavlink.MAVLink_odometry_message(
            int(rng.integers(2**40)), 1, 12, *f(3), f(4), *f(6), [math.nan] + [0.0] * 20, f(21), 0, 0, 0
        ),
    )
    yield HIL_SENSOR, mavlink.MAVLink_hil_sensor_message(int(rng.integers(2**40)), *f(13), 0x1A3F, 0)
    yield (
        HIL_ACTUATOR_CONTROLS,
        mavlink.MAVLink_hil_actuator_controls_message(int(rng.integers(2**40)), f(8) + [0.0] * 8, 129, 1),
    )


def mav(system_id: int = 3) -> mavlink.MAVLink:
    m = mavlink.MAVLink(None, system_id, 7)
    m.robust_parsing = True
    return m


def test_packing_makes_pymavlinks_bytes_and_parsing_pymavlinks_values():
    rng = np.random.default_rng(0)
    ours, theirs, parser = mav(), mav(), mav()
    for _ in range(50):
        for wire, message in messages(rng):
            data = wire.pack(ours, wire.values_of(message))
            assert data == pack(theirs, message)
            (parsed,) = parse_datagram(parser, data)
            np.testing.assert_array_equal(wire.unpack(data), wire.values_of(parsed))  # nan == nan
            assert parsed.get_srcSystem() == 3 and parsed.get_srcComponent() == 7


def test_anything_but_one_valid_unsigned_packet_of_the_type_is_left_to_pymavlink():
    rng = np.random.default_rng(1)
    (_, odometry), (_, sensor), _ = messages(rng)
    good = ODOMETRY.pack(mav(), ODOMETRY.values_of(odometry))
    corrupt = bytearray(good)
    corrupt[20] ^= 0xFF
    signed = bytearray(good)
    signed[2] = mavlink.MAVLINK_IFLAG_SIGNED
    other = pack(mav(), sensor)
    for data in (bytes(corrupt), good[:-1], good + good, bytes(signed), other, b"", b"\xfd" * 12):
        assert ODOMETRY.unpack(data) is None
    assert ODOMETRY.unpack(good) is not None


def test_fields_are_found_by_name_in_wire_order():
    assert ODOMETRY.index("time_usec") == 0  # uint64 first on the wire
    assert ODOMETRY.index("q") == slice(4, 8)
    assert ODOMETRY.span("x", "yawspeed") == slice(1, 14)
    assert HIL_ACTUATOR_CONTROLS.index("controls") == slice(2, 18)
    with pytest.raises(ValueError, match="not contiguous"):
        ODOMETRY.span("time_usec", "frame_id")  # frame_id is declared second but packed near the end
    with pytest.raises(ValueError, match="char arrays"):
        WireMessage(mavlink.MAVLink_statustext_message)
