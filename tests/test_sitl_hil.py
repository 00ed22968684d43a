"""The HIL link's pure parts, in one process: whole-datagram parsing, the state frame, tlog packets."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.hil import x12_from_odometry
from sim.hil import StateFrameEncoder
from sim.model.pressure import pressure_hpa
from sim.plant import PlantState
from sim.wire.datagram import pack, parse_datagram
from sim.wire.fastpath import ODOMETRY
from sim.wire.tlog import packets


@pytest.fixture
def mav():
    m = mavlink.MAVLink(None, 1, 1)
    m.robust_parsing = True
    return m


def heartbeat(mav) -> bytes:
    return pack(mav, mavlink.MAVLink_heartbeat_message(12, 3, 1, 0, 3, 3))


def test_an_unknown_message_id_is_not_taken_for_a_heartbeat(mav):
    unknown = bytearray(heartbeat(mav))
    unknown[7] = 194  # a message id the common dialect lacks: pymavlink cannot check its CRC, and says id 0
    assert parse_datagram(mav, bytes(unknown)) == []


def test_a_bad_datagram_does_not_spoil_the_next(mav):
    good = heartbeat(mav)
    for bad in (good[:-3], b"\xfd" * 300, bytes(range(256))):
        assert all(m.get_type() != "HEARTBEAT" for m in parse_datagram(mav, bad))
        assert [m.get_type() for m in parse_datagram(mav, good)] == ["HEARTBEAT"]


def test_the_parser_fields_parse_datagram_resets_are_pymavlinks(mav):
    """parse_datagram empties pymavlink's parser through its private fields (buf, buf_index,
    expected_length; pymavlink has no public reset, hence the version range pinned in pyproject.toml): they
    exist, a fresh parser holds what parse_datagram puts there, and a cut packet's bytes do not outlive it."""
    fresh = mavlink.MAVLink(None)
    assert (fresh.buf, fresh.buf_index, fresh.expected_length) == (bytearray(), 0, mavlink.HEADER_LEN_V1 + 2)
    good = heartbeat(mav)
    assert parse_datagram(mav, good[:-3]) == []
    assert mav.buf_len() == len(good) - 3  # pymavlink keeps the cut packet, waiting for the rest
    assert [m.get_type() for m in parse_datagram(mav, good)] == ["HEARTBEAT"]
    assert mav.buf_len() == 0


def test_the_state_frame_carries_the_state_in_its_frames_and_units(mav):
    state = PlantState.from_eta(
        np.array([1.0, -2.0, 10.0, 0.1, -0.2, 0.3]), np.array([0.5, 0, 0, 0, 0, 0.05])
    )
    encoder = StateFrameEncoder(2, 9.81)
    (odometry,) = parse_datagram(mav, encoder.odometry(123_000, state))
    (sensor,) = parse_datagram(mav, encoder.sensor(123_000, state, np.array([0.0, 0.0, -9.81])))
    assert odometry.get_srcSystem() == 2 and odometry.time_usec == sensor.time_usec == 123_000
    assert (odometry.frame_id, odometry.child_frame_id) == (
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_BODY_FRD,
    )
    np.testing.assert_allclose(
        x12_from_odometry(ODOMETRY.values_of(odometry)), state.x12, atol=1e-6
    )  # float32 on the wire
    assert sensor.abs_pressure == pytest.approx(1013.25 + 1025 * 9.81 * 10.0 / 100, rel=1e-6)
    assert sensor.abs_pressure == pytest.approx(pressure_hpa(10.0, 9.81), rel=1e-6)
    assert sensor.zacc == pytest.approx(-9.81) and sensor.zgyro == pytest.approx(0.05)
    assert sensor.fields_updated & mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE


def odometry_at_rest(frame_id: int, q: list[float]):
    """An ODOMETRY at the origin, at rest, in `frame_id` (child BODY_FRD), with attitude quaternion q."""
    zeros = [0.0] * 21
    return mavlink.MAVLink_odometry_message(
        0, frame_id, mavlink.MAV_FRAME_BODY_FRD, 0, 0, 0, q, 0, 0, 0, 0, 0, 0, zeros, zeros
    )


def test_an_odometry_in_other_frames_or_with_a_zero_quaternion_is_no_state():
    wrong_frame = odometry_at_rest(mavlink.MAV_FRAME_BODY_FRD, [1.0, 0.0, 0.0, 0.0])
    zero_q = odometry_at_rest(mavlink.MAV_FRAME_LOCAL_NED, [0.0, 0.0, 0.0, 0.0])
    assert not np.isnan(
        x12_from_odometry(ODOMETRY.values_of(odometry_at_rest(mavlink.MAV_FRAME_LOCAL_NED, [1.0, 0, 0, 0])))
    ).any()
    for m in (wrong_frame, zero_q):
        assert np.isnan(x12_from_odometry(ODOMETRY.values_of(m))).all()


def test_tlog_packets_are_cut_by_their_framing(mav):
    a, b = heartbeat(mav), heartbeat(mav)
    signed_length = 12 + 4 + 13
    signed = bytes([0xFD, 4, 0x01]) + bytes(signed_length - 3)
    assert packets(a + b"\x00junk" + b) == [a, b]
    assert packets(signed + a) == [signed, a]
    assert packets(a[:-1]) == []
