"""The web ground station with several vehicles on the bus: each one listed, drawn where its samples say, and
selectable. A real viser server and real Zenoh sessions in this process; no browser needed for the scene tree.
"""

import time

import numpy as np
import pytest
import viser
from sitl_support import free_tcp_port, free_udp_port, wait_until

from gcs.client import VehicleLink
from gcs.web.app import WebGcs
from gcs.web.feed import BusFeed
from gcs.web.frames import position_to_viewer
from sim.wire.bus import ZenohEndpoints, encode, key, open_session
from sim.wire.schemas import ControlSample, StatusSample

VEHICLES = {1: ("bluerov2-heavy", [1.0, 2.0, 10.0]), 2: ("paper-auv", [50.0, 50.0, 100.0])}




def samples(sysid: int, seq: int) -> tuple[StatusSample, ControlSample]:
    name, pos = VEHICLES[sysid]
    status = StatusSample(
        sysid=sysid, vehicle=name, time_usec=seq * 20000, mode="GUIDED", armed=True, controller="lqr",
        failsafes=[], sim_frame_age_s=0.01, frames=seq, thrust_rating_n=[1.0] * 8, control_rate_hz=50.0,
        params={"LQR_R": 1e-4},
    )
    z12, z6 = [0.0] * 12, [0.0] * 6
    control = ControlSample(
        seq=seq, time_usec=seq * 20000, mode="GUIDED", armed=True, controller="lqr", x12=[*pos, *[0.0] * 9],
        target_ned_m=pos, target_yaw_rad=0.0, error=z12, x_delta=z12, x_eps=z12, tau_delta=z6, tau_eps=z6,
        tau=z6, thrust_n=[0.5] * 8, j_k=0.0, det=0.0, active=False, controller_ran=True, loop_us=100.0,
        period_us=20000.0,
    )
    return status, control


@pytest.fixture
def web():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = open_session(ZenohEndpoints("router", (endpoint,), ()))
    subscriber = open_session(ZenohEndpoints("peer", (), (endpoint,)))
    feed = BusFeed(subscriber)
    link = VehicleLink(f"udpin:127.0.0.1:{free_udp_port()}")
    server = viser.ViserServer(host="127.0.0.1", port=free_tcp_port(), verbose=False)
    app = WebGcs(server, feed, link)
    try:
        yield router, app
    finally:
        server.stop()
        feed.close()
        link.close()
        subscriber.close()
        router.close()


def test_every_vehicle_on_the_bus_is_listed_drawn_and_selectable(web):
    router, app = web
    publishers = {
        (sysid, topic): router.declare_publisher(key(sysid, f"autopilot/{topic}"))
        for sysid in VEHICLES for topic in ("status", "control")
    }
    seq = 0

    def both_drawn() -> bool:
        nonlocal seq
        seq += 1
        for sysid in VEHICLES:
            status, control = samples(sysid, seq)
            publishers[(sysid, "status")].put(encode(status))
            publishers[(sysid, "control")].put(encode(control))
        time.sleep(0.02)  # a publishing period, not a synchronisation: the condition is checked below
        app.refresh()
        return set(app.scenes) == set(VEHICLES) and all(
            np.allclose(app.scenes[s].position_viewer, position_to_viewer(VEHICLES[s][1])) for s in VEHICLES
        )

    wait_until(both_drawn, 30.0, "both vehicles drawn at their positions")
    assert app.vehicle_menu.options == ("1 · bluerov2-heavy", "2 · paper-auv")
    assert app.selected == 1  # the lowest system id first
    assert app.scenes[1].vehicle.name == "bluerov2-heavy" and app.scenes[2].vehicle.name == "paper-auv"
    assert app.scenes[2].length_m == pytest.approx(6.0, abs=0.05)  # the paper's 6 m hull
    app.vehicle_menu.value = "2 · paper-auv"
    assert app.selected == 2
    app.refresh()
    np.testing.assert_allclose(app._gizmo.position, position_to_viewer(VEHICLES[2][1]))  # its target


def test_a_sample_that_does_not_decode_is_counted_and_changes_nothing(web):
    router, app = web
    garbage = router.declare_publisher(key(7, "autopilot/status"))
    deadline = time.monotonic() + 30.0
    while app.feed.bad_payloads == 0 and time.monotonic() < deadline:
        garbage.put(b"\x93\xa9status/9\x01\x02")  # another schema version
        time.sleep(0.05)  # a publishing period: the feed's counter is the condition
    app.refresh()
    assert app.feed.bad_payloads > 0
    assert app.feed.vehicles == {} and app.scenes == {}


def test_dragging_the_gizmo_sets_the_target_numbers_in_ned(web):
    """The gizmo lives in the viewer frame (ENU); what Go sends is NED and a heading."""
    _, app = web
    app._gizmo.position = (3.0, 2.0, -12.0)  # east 3, north 2, 12 m down
    app._gizmo.wxyz = (np.cos(np.pi / 8), 0.0, 0.0, np.sin(np.pi / 8))  # x axis turned 45° from east to north
    app._on_gizmo(None)
    assert (app.north.value, app.east.value, app.down.value) == (2.0, 3.0, 12.0)
    assert app.yaw.value == pytest.approx(45.0)  # heading north-east
    assert app._target_edited  # the page now shows the user's target, not the vehicle's
