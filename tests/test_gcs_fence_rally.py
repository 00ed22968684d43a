"""The fence and rally lists on the wire: a real SITL (sim and autopilot) and a pymavlink ground station, then
MAVProxy's `fence` and `rally` modules. Both lists upload, download and clear with their mission_type in every
answer; malformed fences and rally points are refused with ArduPilot's MAV_MISSION_RESULT and a STATUSTEXT
naming the item, the stored list unchanged (an upload that stops too); a mission and a fence upload at once;
setpoints and mission items outside an inclusion polygon or inside an exclusion circle are refused naming the
zone; a fence uploaded beside the vehicle is a breach that holds it inside; MISSION_CLEAR_ALL of every type
empties all three lists."""

import math
import time

import pytest
from gcs_support import (
    FENCE,
    INCLUSION,
    MISSION,
    ORIGIN,
    RALLY,
    Client,
    MavProxy,
    Sitl,
    armed_in_guided,
    download_list,
    item_fields,
    list_count,
    list_item,
    mavlink,
    square_fence,
    upload_list,
)

from sim.wire.position_target import MASK_POSITION_YAW

EXCLUSION_CIRCLE = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT
GUIDED, POSHOLD = 4, 16  # ArduSub custom modes


@pytest.fixture(scope="module")
def sitl():
    with Sitl(autopilot_args=("--controller", "lqr")) as s:
        yield s


@pytest.fixture(scope="module")
def gcs(sitl):
    c = armed_in_guided(sitl.gcs_port)
    try:
        yield c
    finally:
        c.close()


def position(c: Client) -> tuple[float, float, float]:
    m = c.wait("LOCAL_POSITION_NED")
    return m.x, m.y, m.z


def setpoint(c: Client, n, e, d) -> None:
    c.statustexts.clear()
    c.mav.set_position_target_local_ned_send(
        0, c.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, n, e, d, 0, 0, 0, 0, 0, 0, 0, 0
    )


def target(c: Client) -> tuple[float, float, float]:
    m = c.wait("POSITION_TARGET_LOCAL_NED")
    return m.x, m.y, m.z


def good_fence(c: Client, n, e) -> list:
    """A 60 m square round (n, e), a 3 m rock 10 m north of it, a return point."""
    return [
        *square_fence(c, 0, n - 30, e - 30, 60),
        list_item(c, 4, EXCLUSION_CIRCLE, n + 10, e, 3.0),
        list_item(c, 5, RETURN_POINT, n, e),
    ]


def test_a_fence_uploads_downloads_and_every_target_keeps_it(gcs):
    n, e, d = position(gcs)
    fence = good_fence(gcs, n, e)
    ack = upload_list(gcs, fence, FENCE)
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ACCEPTED, FENCE)
    assert item_fields(download_list(gcs, FENCE)) == item_fields(fence)
    assert len(download_list(gcs, MISSION)) == 1  # the mission is another list: only ArduPilot's home item

    before = target(gcs)
    setpoint(gcs, n + 35, e, d)
    assert "outside polygon #0" in gcs.wait_text("Target refused")
    setpoint(gcs, n + 10, e + 1, d)
    assert "inside circle #4" in gcs.wait_text("Target refused")
    assert math.dist(target(gcs), before) < 1e-3
    setpoint(gcs, n + 5, e - 20, d)
    gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: math.dist((m.x, m.y, m.z), (n + 5, e - 20, d)) < 1e-3, 5)

    home = mavlink.MAVLink_mission_item_int_message(
        gcs.sysid, 1, 0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0
    )
    lat, lon, _ = ORIGIN.to_geodetic([n + 40, e, 0.0])
    wp = [
        mavlink.MAVLink_mission_item_int_message(
            gcs.sysid, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1,
            0, 0, 0, 0, round(la * 1e7), round(lo * 1e7), -d, 0,
        )
        for seq, (la, lo) in enumerate([ORIGIN.to_geodetic([n + 5, e + 5, 0])[:2], (lat, lon)], 1)
    ]
    gcs.statustexts.clear()
    ack = upload_list(gcs, [home, *wp], MISSION)
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_INVALID_PARAM5_X, MISSION)
    assert gcs.wait_text("Mission item 2") == "Mission item 2: outside polygon #0"
    assert len(download_list(gcs, MISSION)) == 1  # refused whole


def changed(m, **change):
    """A copy of the MISSION_ITEM_INT `m` with some fields changed."""
    values = {f: getattr(m, f) for f in m.fieldnames} | change
    return mavlink.MAVLink_mission_item_int_message(*(values[f] for f in m.fieldnames))


def bad(fence: list, index: int, **change) -> list:
    """`fence` with item `index` changed."""
    return [changed(m, **change) if k == index else m for k, m in enumerate(fence)]


@pytest.mark.parametrize(
    ("case", "result", "text"),
    [
        ("two vertices", mavlink.MAV_MISSION_ERROR, "Fence item 0 inclusion vertex: 2 vertices, < 3"),
        ("counts differ", mavlink.MAV_MISSION_ERROR, "Fence item 2 inclusion vertex: count 5, want 4"),
        ("cut short", mavlink.MAV_MISSION_ERROR, "Fence item 3 exclusion circle: polygon cut short"),
        ("zero radius", mavlink.MAV_MISSION_ERROR, "Fence item 4 exclusion circle: radius not > 0"),
        ("two return points", mavlink.MAV_MISSION_ERROR, "Fence item 6 return point: 2nd return point"),
        ("bad latitude", mavlink.MAV_MISSION_ERROR, "Fence item 1 inclusion vertex: bad lat or lon"),
        ("local frame", mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
         "Fence item 2 inclusion vertex: UNSUPPORTED_FRAME"),
        ("waypoint", mavlink.MAV_MISSION_UNSUPPORTED, "Fence item 1 NAV_WAYPOINT: UNSUPPORTED"),
        ("nan param1", mavlink.MAV_MISSION_INVALID_PARAM1, "Fence item 4 exclusion circle: INVALID_PARAM1"),
        ("256 vertices", mavlink.MAV_MISSION_INVALID_PARAM1, "Fence item 0 inclusion vertex: INVALID_PARAM1"),
    ],
)
def test_a_malformed_fence_is_refused_naming_the_item_and_the_fence_stays(gcs, case, result, text):
    n, e, _ = position(gcs)
    stored = download_list(gcs, FENCE)
    if not stored:
        assert upload_list(gcs, good_fence(gcs, n, e), FENCE).type == mavlink.MAV_MISSION_ACCEPTED
        stored = download_list(gcs, FENCE)
    fence = good_fence(gcs, n, e)
    malformed = {
        "two vertices": lambda: [changed(m, param1=2) for m in fence[:2]],
        "counts differ": lambda: bad(fence, 2, param1=5),
        "cut short": lambda: [*fence[:3], *[changed(fence[k], seq=k - 1) for k in (4, 5)]],
        "zero radius": lambda: bad(fence, 4, param1=0.0),
        "two return points": lambda: [*fence, list_item(gcs, 6, RETURN_POINT, n, e)],
        "bad latitude": lambda: bad(fence, 1, x=91 * 10**7),
        "local frame": lambda: bad(fence, 2, frame=mavlink.MAV_FRAME_LOCAL_NED),
        "waypoint": lambda: bad(fence, 1, command=mavlink.MAV_CMD_NAV_WAYPOINT),
        "nan param1": lambda: bad(fence, 4, param1=math.nan),
        "256 vertices": lambda: bad(fence, 0, param1=256),
    }[case]()
    gcs.statustexts.clear()
    ack = upload_list(gcs, malformed, FENCE)
    assert (ack.type, ack.mission_type) == (result, FENCE)
    assert gcs.wait_text("Fence item") == text
    assert item_fields(download_list(gcs, FENCE)) == item_fields(stored)


def test_a_fence_upload_that_stops_is_cancelled_and_the_fence_stays(gcs):
    stored = download_list(gcs, FENCE)
    gcs.mav.mission_count_send(gcs.sysid, 1, 6, FENCE)
    request = gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 0 and m.mission_type == FENCE)
    assert request.mission_type == FENCE
    ack = gcs.wait("MISSION_ACK", lambda m: m.mission_type == FENCE, timeout_s=15)  # we stop answering
    assert ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert item_fields(download_list(gcs, FENCE)) == item_fields(stored)


def test_a_mission_and_a_fence_upload_at_once_each_in_its_list(gcs):
    n, e, d = position(gcs)
    fence = square_fence(gcs, 0, n - 40, e - 40, 80)
    home = mavlink.MAVLink_mission_item_int_message(
        gcs.sysid, 1, 0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0
    )
    waypoint = mavlink.MAVLink_mission_item_int_message(
        gcs.sysid, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
        round((n + 2) * 1e4), round(e * 1e4), d, 0,
    )
    lists = {MISSION: [home, waypoint], FENCE: fence}
    gcs.mav.mission_count_send(gcs.sysid, 1, 2, MISSION)
    gcs.mav.mission_count_send(gcs.sysid, 1, 4, FENCE)
    acks = {}
    deadline = time.monotonic() + 10
    while len(acks) < 2 and time.monotonic() < deadline:
        m = gcs.recv(0.2)
        if m is not None and m.get_type() == "MISSION_REQUEST_INT":
            gcs.mav.send(lists[m.mission_type][m.seq])
        if m is not None and m.get_type() == "MISSION_ACK":
            acks[m.mission_type] = m.type
    assert acks == {MISSION: mavlink.MAV_MISSION_ACCEPTED, FENCE: mavlink.MAV_MISSION_ACCEPTED}
    assert item_fields(download_list(gcs, FENCE)) == item_fields(fence)
    assert download_list(gcs, MISSION)[1].x == waypoint.x


def rally_point(c, seq, n, e, alt_m, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    return list_item(c, seq, RALLY_POINT, n, e, frame=frame, z=alt_m, mission_type=RALLY)


def test_rally_points_upload_download_and_clear_and_malformed_ones_are_refused(gcs):
    points = [rally_point(gcs, 0, 10, 10, -5.0), rally_point(gcs, 1, -20, 5, 0.0)]
    ack = upload_list(gcs, points, RALLY)
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ACCEPTED, RALLY)
    assert item_fields(download_list(gcs, RALLY)) == item_fields(points)
    for malformed, result, text in [
        (rally_point(gcs, 1, 0, 0, 0.0, mavlink.MAV_FRAME_GLOBAL), mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
         "Rally item 1 rally point: UNSUPPORTED_FRAME"),
        (rally_point(gcs, 1, 0, 0, 40_000.0), mavlink.MAV_MISSION_INVALID_PARAM7,
         "Rally item 1 rally point: INVALID_PARAM7"),
        (list_item(gcs, 1, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, mission_type=RALLY),
         mavlink.MAV_MISSION_UNSUPPORTED, "Rally item 1 NAV_WAYPOINT: UNSUPPORTED"),
    ]:
        gcs.statustexts.clear()
        ack = upload_list(gcs, [points[0], malformed], RALLY)
        assert (ack.type, ack.mission_type) == (result, RALLY)
        assert gcs.wait_text("Rally item") == text
        assert item_fields(download_list(gcs, RALLY)) == item_fields(points)
    gcs.mav.mission_clear_all_send(gcs.sysid, 1, RALLY)
    ack = gcs.wait("MISSION_ACK", lambda m: m.mission_type == RALLY)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and download_list(gcs, RALLY) == []
    gcs.mav.mission_request_int_send(gcs.sysid, 1, 0, RALLY)
    ack = gcs.wait("MISSION_ACK", lambda m: m.mission_type == RALLY)
    assert ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE


def test_a_fence_uploaded_beside_the_vehicle_is_a_breach_that_holds_it_inside(gcs):
    n, e, d = position(gcs)
    gcs.statustexts.clear()
    beside = square_fence(gcs, 0, n + 3, e - 10, 20)
    assert upload_list(gcs, beside, FENCE).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.wait_text("Fence breach") == "Fence breach: polygon #0, hold at the fence"
    gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == POSHOLD, 5)
    held = gcs.wait("POSITION_TARGET_LOCAL_NED")
    assert held.x == pytest.approx(n + 3.5, abs=0.2) and held.y == pytest.approx(e, abs=0.2)
    gcs.wait_text("Fence: back inside", timeout_s=30)

    gcs.mav.mission_clear_all_send(gcs.sysid, 1, mavlink.MAV_MISSION_TYPE_ALL)
    ack = gcs.wait("MISSION_ACK", lambda m: m.mission_type == mavlink.MAV_MISSION_TYPE_ALL)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert [list_count(gcs, kind) for kind in (MISSION, FENCE, RALLY)] == [1, 0, 0]  # ArduPilot's home item
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0
    setpoint(gcs, n - 5, e, d)  # outside the fence that was
    gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: math.dist((m.x, m.y, m.z), (n - 5, e, d)) < 1e-3, 5)


def test_mavproxy_loads_and_lists_a_fence_and_rally_points(sitl, gcs, tmp_path):
    api = gcs  # in GUIDED; MAVProxy listens on the other port
    mavproxy = MavProxy(sitl.api_port, tmp_path)
    try:
        mavproxy.expect(r"Detected vehicle 1:1", 30)
        api.drain()  # what streamed while MAVProxy started: a full socket buffer drops the answers
        n, e, d = position(api)
        corners = [(n - 30, e - 30), (n + 30, e - 30), (n + 30, e + 30), (n - 30, e + 30)]
        points = [(n, e), *corners, corners[0]]  # the return point, the vertices, the closing point
        fence_file = tmp_path / "fence.txt"
        latlons = [ORIGIN.to_geodetic([a, b, 0])[:2] for a, b in points]
        fence_file.write_text("".join(f"{lat:.9f} {lon:.9f}\n" for lat, lon in latlons))
        mavproxy.send(f"fence load {fence_file}")
        mavproxy.expect(r"Loaded 5 fence items", 15)
        deadline = time.monotonic() + 15
        while list_count(api, FENCE) != 5:  # MAVProxy prints nothing when the vehicle accepts it
            assert time.monotonic() < deadline, "the fence never arrived"
        stored = download_list(api, FENCE)
        assert [m.command for m in stored] == [RETURN_POINT, *[INCLUSION] * 4]

        rally_file = tmp_path / "rally.txt"
        rally_file.write_text("".join(f"RALLY {lat:.9f} {lon:.9f} 5 0 0 0\n" for lat, lon in latlons[1:3]))
        mavproxy.send(f"rally load {rally_file}")
        mavproxy.expect(r"Loaded 2 rally items", 15)
        while list_count(api, RALLY) != 2:
            assert time.monotonic() < deadline + 15, "the rally points never arrived"

        mavproxy.send("fence list")
        mavproxy.expect(r"Requesting 5 fence items", 10)
        mavproxy.expect(rf"{INCLUSION} 0 \S+ \S+", 10)
        mavproxy.send("rally list")
        mavproxy.expect(r"Requesting 2 rally items", 10)

        setpoint(api, n + 40, e, d)
        assert "outside polygon #1" in api.wait_text("Target refused")
        mavproxy.send("fence clear")
        deadline = time.monotonic() + 15
        while list_count(api, FENCE):
            assert time.monotonic() < deadline, "the fence was never cleared"
    finally:
        mavproxy.close()
