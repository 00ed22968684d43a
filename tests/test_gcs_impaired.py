"""The ground-station link through an impaired link (sim/impair.py: 10 % loss, 5 ms jitter, 5 % duplicates
25-60 ms late, both ways): a mission upload (the vehicle re-requests what was lost, ignores duplicates) and
a parameter change arrive exactly once and as sent. A real autopilot; a pymavlink ground station that resends
as ground stations do."""

import functools
import time

from gcs_support import Client, Sitl, mavlink
from pymavlink import mavutil

from sim.impair import ImpairedRelay, Impairment

WAYPOINTS = [(1.0, 2.0, 10.0), (3.0, -1.0, 12.0), (0.0, 0.0, 11.0)]
RESEND_S = 1.5


def item(sysid: int, seq: int, n: float, e: float, d: float):
    frame = mavlink.MAV_FRAME_GLOBAL if seq == 0 else mavlink.MAV_FRAME_LOCAL_NED
    x, y = round(n * 1e4), round(e * 1e4)
    return mavlink.MAVLink_mission_item_int_message(
        sysid, 1, seq, frame, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, x, y, d, 0
    )


def until(conn, kind: str, condition, resend, timeout_s: float = 30.0):
    """The first `kind` satisfying `condition`, calling resend() now and after each RESEND_S of silence."""
    deadline = time.monotonic() + timeout_s
    resend()
    last = time.monotonic()
    while time.monotonic() < deadline:
        m = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and condition(m):
            return m
        if time.monotonic() - last > RESEND_S:
            resend()
            last = time.monotonic()
    raise AssertionError(f"no {kind} within {timeout_s} s")


UPLOAD_ATTEMPTS = 3


def upload(conn, sysid: int, items) -> int | None:
    """One mission upload, answering every request (a re-request after a loss, a late duplicate) until the
    MISSION_ACK; its result (None: it stalled)."""
    count_items = functools.partial(conn.mav.mission_count_send, sysid, 1, len(items))
    request = until(conn, "MISSION_REQUEST_INT", lambda m: True, count_items)
    while True:
        conn.mav.send(items[request.seq])
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=10)
        if m is None:
            return None
        if m.get_type() == "MISSION_ACK":
            return m.type
        request = m


def test_a_mission_and_a_parameter_cross_an_impaired_link_exactly(tmp_path):
    sitl = Sitl(autopilot_args=("--controller", "lqr"))
    sitl.start_autopilot()
    direct = Client(sitl.gcs_port)
    sysid = direct.sysid
    relay = ImpairedRelay(
        next(iter(direct.conn.clients)), Impairment.parse("loss=0.1,jitter_ms=5,dup=0.05,seed=2")
    )
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{relay.port}", source_system=255)
    try:
        items = [item(sysid, 0, 0, 0, 0)] + [item(sysid, k, *wp) for k, wp in enumerate(WAYPOINTS, 1)]
        # A late duplicate of MISSION_COUNT restarts the upload, as on ArduPilot, and the item then in flight
        # is out of sequence: the vehicle refuses that upload, and the ground station's user uploads again.
        results = []
        while mavlink.MAV_MISSION_ACCEPTED not in results and len(results) < UPLOAD_ATTEMPTS:
            results.append(upload(conn, sysid, items))
        assert results[-1] == mavlink.MAV_MISSION_ACCEPTED, results

        count = until(
            conn, "MISSION_COUNT", lambda m: True, lambda: conn.mav.mission_request_list_send(sysid, 1)
        ).count
        got = []
        for seq in range(1, count):
            m = until(
                conn,
                "MISSION_ITEM_INT",
                lambda m, s=seq: m.seq == s,
                lambda s=seq: conn.mav.mission_request_int_send(sysid, 1, s),
            )
            got.append((m.x / 1e4, m.y / 1e4, m.z))
        assert got == WAYPOINTS

        echoed = until(
            conn,
            "PARAM_VALUE",
            lambda m: m.param_id == "FENCE_RADIUS" and m.param_value == 123.0,
            lambda: conn.mav.param_set_send(sysid, 1, b"FENCE_RADIUS", 123.0, mavlink.MAV_PARAM_TYPE_REAL32),
        )
        assert echoed.param_value == 123.0
        assert relay.dropped > 0 and relay.duplicated > 0
    finally:
        conn.close()
        relay.close()
        direct.close()
        sitl.stop_autopilot()
