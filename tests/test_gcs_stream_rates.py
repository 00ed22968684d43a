"""ArduSub's SR0_* stream-rate parameters and REQUEST_DATA_STREAM, against a real SITL (bluerov2-heavy,
ArduSub identity, speed-up max) and a pymavlink ground station: the rates are counted on the wire over
wall-clock windows, generously (the machine may be loaded)."""

import time

import pytest
from gcs_support import Client, Sitl, ground_station, mavlink

from autopilot.gcs_link import streams
from autopilot.params import STREAM_RATE_DEFAULTS_HZ

POSITION = ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED")  # ArduSub's POSITION group
WINDOW_S = 2.0


@pytest.fixture(scope="module")
def sitl():
    with Sitl() as s:
        yield s


@pytest.fixture
def gcs(sitl):
    with ground_station(sitl.gcs_port) as c:
        c.wait("LOCAL_POSITION_NED", timeout_s=30)
        try:
            yield c
        finally:  # every ground station shares SR0_*: the next test starts from the defaults
            c.set_param("SR0_POSITION", STREAM_RATE_DEFAULTS_HZ["POSITION"])


def count(c: Client, *kinds: str, duration_s: float = WINDOW_S) -> int:
    """Messages of `kinds` arriving within duration_s of wall clock (what was already waiting dropped)."""
    c.drain()
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < duration_s:
        m = c.recv(0.1)
        n += m is not None and m.get_type() in kinds
    return n


def quiet(c: Client, *kinds: str) -> bool:
    """None of `kinds` for a window, once what was already on its way has arrived."""
    c.recv(0.3)
    return count(c, *kinds) == 0


def param(c: Client, name: str) -> float:
    c.mav.param_request_read_send(c.sysid, 1, name.encode(), -1)
    return c.wait("PARAM_VALUE", lambda m: m.param_id == name).param_value


def request_data_stream(c: Client, stream: int, rate_hz: int, start_stop: int = 1) -> None:
    c.statustexts.clear()
    c.mav.request_data_stream_send(c.sysid, 1, stream, rate_hz, start_stop)


def test_each_group_defaults_to_its_fastest_message_and_keeps_todays_rates():
    for group in streams.STREAM_GROUPS:
        assert STREAM_RATE_DEFAULTS_HZ[group] == streams.group_default_hz(group), group
    assert streams.rates_hz(STREAM_RATE_DEFAULTS_HZ.__getitem__) == streams.DEFAULT_RATES_HZ
    rates = streams.rates_hz(lambda group: 20 if group == "POSITION" else STREAM_RATE_DEFAULTS_HZ[group])
    assert rates[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == 20
    assert rates[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == 10  # half, as by default


def test_sr0_position_stops_and_raises_the_position_stream(gcs):
    assert gcs.set_param("SR0_POSITION", 0).param_value == 0
    assert quiet(gcs, *POSITION)
    assert gcs.set_param("SR0_POSITION", 25).param_value == 25
    assert count(gcs, "LOCAL_POSITION_NED") / WINDOW_S > 15  # 25 Hz asked, 10 by default
    assert gcs.set_param("SR0_POSITION", 10).param_value == 10
    assert count(gcs, "LOCAL_POSITION_NED") / WINDOW_S < 14


def test_request_data_stream_sets_the_group_and_its_parameter(gcs):
    request_data_stream(gcs, mavlink.MAV_DATA_STREAM_POSITION, 0)
    assert quiet(gcs, *POSITION)
    assert param(gcs, "SR0_POSITION") == 0
    assert count(gcs, "ATTITUDE", duration_s=1.0) > 3  # the other groups stream on
    request_data_stream(gcs, mavlink.MAV_DATA_STREAM_POSITION, 10)
    gcs.wait("LOCAL_POSITION_NED")
    assert param(gcs, "SR0_POSITION") == 10
    assert count(gcs, "GLOBAL_POSITION_INT") / WINDOW_S > 2  # 5 Hz, half the group's rate
    request_data_stream(gcs, mavlink.MAV_DATA_STREAM_POSITION, 10, start_stop=0)  # stop: rate 0
    assert quiet(gcs, *POSITION)
    assert param(gcs, "SR0_POSITION") == 0


def test_bad_data_stream_requests_are_refused_and_change_nothing(gcs):
    request_data_stream(gcs, 5, 4)  # no MAV_DATA_STREAM 5
    assert "unknown" in gcs.wait_text("Data stream 5")
    request_data_stream(gcs, mavlink.MAV_DATA_STREAM_ALL, 51)
    assert "out of range" in gcs.wait_text("SR0_")
    request_data_stream(gcs, mavlink.MAV_DATA_STREAM_POSITION, 4, start_stop=2)
    assert "start_stop" in gcs.wait_text("Data stream 6")
    refused = gcs.set_param("SR0_POSITION", 51)
    assert refused.param_value == 10  # the unchanged value echoed
    for group, hz in STREAM_RATE_DEFAULTS_HZ.items():
        assert param(gcs, f"SR0_{group}") == hz, group
    assert count(gcs, "LOCAL_POSITION_NED") / WINDOW_S > 6  # still the default 10 Hz
