"""The web ground station's feed against hostile samples on the Zenoh bus (real sessions in this process):
a status naming a file as its vehicle, a status claiming another key's system id, arrays of the wrong length
and a non-finite pose are dropped and counted, never stored; a well-formed sample still is."""

import time

import pytest
from sitl_support import free_tcp_port

from gcs.web.feed import BusFeed
from sim.wire.bus import ZenohEndpoints, encode, exposure_warning, key, open_session
from sim.wire.schemas import ControlSample, StatusSample, TruthSample

Z12, Z6 = [0.0] * 12, [0.0] * 6


def status(sysid: int, vehicle: str = "bluerov2-heavy") -> StatusSample:
    return StatusSample(
        sysid=sysid, vehicle=vehicle, time_usec=0, mode="GUIDED", armed=True, controller="lqr", failsafes=[],
        sim_frame_age_s=0.0, frames=1, thrust_rating_n=[1.0] * 8, control_rate_hz=50.0, params={},
    )


def control(x12) -> ControlSample:
    return ControlSample(
        seq=1, time_usec=0, mode="GUIDED", armed=True, controller="lqr", x12=x12, target_ned_m=[0.0] * 3,
        target_yaw_rad=0.0, error=Z12, x_delta=Z12, x_eps=Z12, tau_delta=Z6, tau_eps=Z6, tau=Z6,
        thrust_n=[0.0] * 8, j_k=0.0, det=0.0, active=False, controller_ran=True, loop_us=0.0, period_us=0.0,
    )


def truth(pos) -> TruthSample:
    return TruthSample(
        seq=1, time_usec=0, pos_ned_m=pos, quat=[1.0, 0, 0, 0], nu_body=Z6, current_ned_m_s=[0.0] * 3,
        disturbance_body=Z6, thrust_n=[0.0] * 8, armed=True,
    )


@pytest.fixture
def bus():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = open_session(ZenohEndpoints("router", (endpoint,), ()))
    subscriber = open_session(ZenohEndpoints("peer", (), (endpoint,)))
    feed = BusFeed(subscriber)
    try:
        yield router, feed
    finally:
        feed.close()
        subscriber.close()
        router.close()


def put_until(router, feed: BusFeed, topic_sysid: int, topic: str, sample, condition) -> None:
    publisher = router.declare_publisher(key(topic_sysid, topic))
    deadline = time.monotonic() + 30.0
    while not condition() and time.monotonic() < deadline:
        publisher.put(encode(sample))
        time.sleep(0.05)  # a publishing period: the feed's counters are the condition
    publisher.undeclare()
    assert condition()


@pytest.mark.parametrize(
    ("sysid", "topic", "sample"),
    [
        (3, "autopilot/status", status(3, "/etc/passwd")),
        (3, "autopilot/status", status(3, "../../etc/hosts.toml")),
        (5, "autopilot/status", status(4)),  # claims another system id
        (0, "autopilot/status", status(0)),
        (3, "autopilot/control", control([0.0] * 3)),
        (3, "sim/truth", truth([float("nan"), 0.0, 0.0])),
    ],
)
def test_a_hostile_sample_is_dropped_and_counted(bus, sysid, topic, sample):
    router, feed = bus
    put_until(router, feed, sysid, topic, sample, lambda: feed.bad_payloads > 0)
    assert feed.vehicles == {}


def test_a_well_formed_sample_is_kept(bus):
    router, feed = bus
    put_until(router, feed, 3, "autopilot/status", status(3), lambda: 3 in feed.vehicles)
    assert feed.vehicles[3].status.vehicle == "bluerov2-heavy" and feed.bad_payloads == 0


def test_listening_beyond_loopback_is_warned_about():
    assert exposure_warning(ZenohEndpoints(listen=("tcp/127.0.0.1:7447", "tcp/[::1]:7447"))) is None
    warning = exposure_warning(ZenohEndpoints(listen=("tcp/127.0.0.1:7447", "tcp/0.0.0.0:7447")))
    assert "tcp/0.0.0.0:7447" in warning and "127.0.0.1" not in warning and "unauthenticated" in warning
