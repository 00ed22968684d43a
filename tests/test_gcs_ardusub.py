"""Tidehold driven as ArduSub's own autotest (Tools/autotest/ardusub.py) and QGroundControl drive a sub: one
real SITL (bluerov2-heavy, ArduSub identity, speed-up max) shared by the module.

Timeouts in sim seconds are ardusub.py's, measured on the vehicle's own clock (time_boot_ms), so the tests
take a few wall seconds at the SITL's speed-up. Adaptations are noted where they are made.
"""

import math
import threading
from pathlib import Path

import pytest
from gcs_support import Client, Launched, Sitl, TrueState, armed, ground_station, mavlink, stop, upload_list
from pymavlink.dialects.v20 import ardupilotmega

from autopilot.gcs_link.geodetic import Origin
from gcs import wpl
from sim.model.kinematics import quat_from_euler
from sim.wire.position_target import MASK_POSITION_YAW, MASK_VELOCITY

GUIDED, POSHOLD, ALT_HOLD, MANUAL, AUTO, STABILIZE = 4, 16, 2, 19, 3, 0
ORIGIN = Origin(47.0, 8.0, 0.0)  # the ORIGIN_* defaults
# A bounded speed-up: the sticks' timeout runs on the wall clock and the tests sample the telemetry, so at
# --speedup max their sim time per wall second (and so the outcome) would depend on the machine's load.
SPEEDUP = "8"


@pytest.fixture(scope="module")
def sitl():
    """A SITL with ArduSub's default of no fence (FENCE_ENABLE 0): the autotest flies 2 km legs, beyond
    Tidehold's default limits (docs/safety.md)."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        assert c.set_param("FENCE_ENABLE", 0.0).param_value == 0.0
        c.close()
        yield s


@pytest.fixture
def gcs(sitl):
    with ground_station(sitl.gcs_port) as c:
        yield c


def set_mode(c: Client, mode: int) -> None:
    assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, mode).result == mavlink.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: m.custom_mode == mode, 3)


def arm(c: Client) -> None:
    assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED, (
        c.statustexts
    )


def wait_position(c: Client, ned, accuracy_m: float, timeout_sim_s: float):
    """The first LOCAL_POSITION_NED within accuracy_m of ned, within timeout_sim_s of the vehicle's clock."""
    start_ms = c.wait("LOCAL_POSITION_NED").time_boot_ms

    def there(m):
        if (m.time_boot_ms - start_ms) * 1e-3 > timeout_sim_s:
            raise AssertionError(f"not within {accuracy_m} m of {ned} in {timeout_sim_s} sim s: {m}")
        return math.dist((m.x, m.y, m.z), ned) <= accuracy_m

    return c.wait("LOCAL_POSITION_NED", there, timeout_s=120)


def global_of(ned) -> tuple[int, int]:
    lat, lon, _ = ORIGIN.to_geodetic(ned)
    return round(lat * 1e7), round(lon * 1e7)


def test_do_reposition_as_command_int_flies_there(gcs):
    """ardusub.py MAV_CMD_DO_REPOSITION (its relative-altitude half; the terrain-frame half needs a
    rangefinder): 10 m north and east at 25 m depth, reached within wait_location's 5 m in 120 s. Tighter
    here: within 1 m."""
    set_mode(gcs, POSHOLD)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    goal = (p.x + 10, p.y + 10, 25.0)
    lat, lon = global_of(goal)
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    def reposition(flags):
        gcs.statustexts.clear()
        gcs.mav.command_int_send(
            gcs.sysid, 1, frame, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, flags, 0, math.nan, lat, lon, -25.0
        )
        return gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION).result

    # not in GUIDED and no CHANGE_MODE flag: ArduSub denies
    assert reposition(0) == mavlink.MAV_RESULT_DENIED
    gcs.wait_text("not in GUIDED")
    assert gcs.heartbeat.custom_mode == POSHOLD
    assert reposition(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE) == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == GUIDED, 3)
    wait_position(gcs, goal, 1.0, 120)


def test_do_reposition_refusals_are_denied(gcs):
    set_mode(gcs, GUIDED)
    for x, y, frame in (
        (0, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT),  # Location::sanitize: 0, 0 is "not given"
        (91 * 10**7, 0, mavlink.MAV_FRAME_GLOBAL_INT),  # not a latitude
        (*global_of((1, 1, 1)), mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT),  # no rangefinder for terrain
    ):
        gcs.mav.command_int_send(
            gcs.sysid, 1, frame, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0, x, y, 5
        )
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION)
        assert ack.result == mavlink.MAV_RESULT_DENIED


def test_do_reposition_as_command_long_is_read_amsl_in_degrees(gcs):
    """COMMAND_LONG as ArduPilot converts it: lat/lon degrees, altitude AMSL (MAV_FRAME_GLOBAL)."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    goal = (p.x - 4, p.y + 3, p.z + 2)
    lat, lon, alt = ORIGIN.to_geodetic(goal)
    ack = gcs.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, lat, lon, alt)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    wait_position(gcs, goal, 1.0, 60)  # float32 degrees: ~1 m resolution at this latitude


def guided_item(c: Client, ned, current: int = 2, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT):
    """QGroundControl's fallback for "Go to location": a MISSION_ITEM (float lat/lon) with current = 2."""
    lat, lon, _ = ORIGIN.to_geodetic(ned)
    c.mav.mission_item_send(
        c.sysid, 1, 0, frame, mavlink.MAV_CMD_NAV_WAYPOINT, current, 1, 0, 0, 0, 0, lat, lon, -ned[2], 0
    )
    return c.wait("MISSION_ACK").type


def test_guided_mission_item_is_acknowledged_and_flown(gcs):
    set_mode(gcs, POSHOLD)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    goal = (p.x + 6, p.y - 5, 12.0)
    assert guided_item(gcs, goal) == mavlink.MAV_MISSION_ERROR  # Sub::do_guided: GUIDED only
    set_mode(gcs, GUIDED)
    assert guided_item(gcs, goal) == mavlink.MAV_MISSION_ACCEPTED
    wait_position(gcs, goal, 1.0, 120)
    # current = 3: only the depth changes
    assert guided_item(gcs, (0.0, 0.0, 8.0), current=3) == mavlink.MAV_MISSION_ACCEPTED
    wait_position(gcs, (goal[0], goal[1], 8.0), 1.0, 60)
    # the guided item is not stored as a mission
    gcs.mav.mission_request_list_send(gcs.sysid, 1, 0)
    assert gcs.wait("MISSION_COUNT").count <= 1  # the home item only (or an earlier mission, never this)


def test_condition_yaw_turns_to_absolute_and_relative_headings(gcs):
    """ardusub.py MAV_CMD_CONDITION_YAW, both as COMMAND_LONG and COMMAND_INT: wait_heading's ±5° for 2 s."""
    set_mode(gcs, GUIDED)
    arm(gcs)

    def wait_heading(deg: float, timeout_sim_s: float = 60):
        start_ms, held_from = gcs.wait("ATTITUDE").time_boot_ms, None
        while True:
            m = gcs.wait("ATTITUDE")
            assert (m.time_boot_ms - start_ms) * 1e-3 < timeout_sim_s, f"heading {deg} not held: {m}"
            error = (math.degrees(m.yaw) - deg + 180) % 360 - 180
            if abs(error) > 5:
                held_from = None
            elif held_from is None:
                held_from = m.time_boot_ms
            elif m.time_boot_ms - held_from >= 2000:
                return

    for send_int in (False, True):
        for angle in (5, 30, 60, 10):
            if send_int:
                gcs.mav.command_int_send(
                    gcs.sysid, 1, 0, mavlink.MAV_CMD_CONDITION_YAW, 0, 0, angle, 10, 1, 0, 0, 0, 0
                )
                ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_CONDITION_YAW)
            else:
                ack = gcs.command(mavlink.MAV_CMD_CONDITION_YAW, angle, 10, 1, 0)
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED
            wait_heading(angle)
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 20, 10, 1, 1).result == mavlink.MAV_RESULT_ACCEPTED
    wait_heading(30)  # 20° clockwise from 10°
    assert gcs.command(mavlink.MAV_CMD_CONDITION_YAW, 400, 10, 1, 0).result == mavlink.MAV_RESULT_DENIED


ARDUSUB_STREAMS = {
    "SYSTEM_TIME": mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
    "VFR_HUD": mavlink.MAVLINK_MSG_ID_VFR_HUD,
    "GPS_RAW_INT": mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    "UNKNOWN_193": 193,  # EKF_STATUS_REPORT: ArduPilot's dialect, unknown to a common-dialect client
    "RC_CHANNELS": mavlink.MAVLINK_MSG_ID_RC_CHANNELS,
    "NAV_CONTROLLER_OUTPUT": mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
    "SCALED_PRESSURE2": mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2,
}


def ekf_flags(c: Client) -> int:
    raw = c.wait("UNKNOWN_193", timeout_s=5)
    return ardupilotmega.MAVLink(None).decode(bytearray(raw.get_msgbuf())).flags


def test_ardusub_streams_arrive_and_answer_interval_and_request(gcs):
    seen = {}
    while set(seen) != set(ARDUSUB_STREAMS):
        m = gcs.recv(5)
        assert m is not None, f"missing: {set(ARDUSUB_STREAMS) - set(seen)}"
        if m.get_type() in ARDUSUB_STREAMS:
            seen[m.get_type()] = m
    p = gcs.wait("LOCAL_POSITION_NED")
    assert seen["VFR_HUD"].alt == pytest.approx(-p.z, abs=0.5)  # altitude AMSL = minus the depth
    assert seen["GPS_RAW_INT"].fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
    assert seen["SCALED_PRESSURE2"].press_abs > 1013.25
    assert seen["RC_CHANNELS"].chan5_raw == 1500  # forward stick neutral
    assert ekf_flags(gcs) & ardupilotmega.EKF_POS_HORIZ_ABS
    for msg_id in (*ARDUSUB_STREAMS.values(), mavlink.MAVLINK_MSG_ID_UTM_GLOBAL_POSITION):
        ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 250000)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, msg_id
        assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id).result == mavlink.MAV_RESULT_ACCEPTED
    # ardusub.py UTMGlobalPosition: flight state unknown, a UAS id, its flag set
    utm = gcs.wait("UTM_GLOBAL_POSITION")
    assert utm.flight_state == mavlink.UTM_FLIGHT_STATE_UNKNOWN and any(utm.uas_id)
    assert utm.flags & mavlink.UTM_DATA_AVAIL_FLAGS_UAS_ID_AVAILABLE
    for msg_id in ARDUSUB_STREAMS.values():
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 0).result == 0
    gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_UTM_GLOBAL_POSITION, -1)


def test_pymavlink_location_and_sim_clock_do_not_block(gcs):
    """pymavlink's `location()` waits for VFR_HUD and a 3D GPS_RAW_INT; autotest's clock is SYSTEM_TIME."""
    result = {}
    worker = threading.Thread(target=lambda: result.update(loc=gcs.conn.location()), daemon=True)
    worker.start()
    worker.join(10)
    assert "loc" in result, "mavutil.location() blocked"
    p = gcs.wait("GLOBAL_POSITION_INT")
    assert result["loc"].lat == pytest.approx(p.lat * 1e-7, abs=1e-4)
    t0 = gcs.wait("SYSTEM_TIME")
    t1 = gcs.wait("SYSTEM_TIME", lambda m: m.time_boot_ms > t0.time_boot_ms)
    assert t1.time_unix_usec > 1.7e15  # a Unix time in µs, after 2023


def test_sys_status_health_bits_and_prearm(gcs):
    s = gcs.wait("SYS_STATUS")
    for bit in ("SENSOR_3D_GYRO", "SENSOR_3D_ACCEL", "SENSOR_ABSOLUTE_PRESSURE", "SENSOR_GPS", "AHRS"):
        flag = getattr(mavlink, f"MAV_SYS_STATUS_{bit}")
        assert s.onboard_control_sensors_present & flag and s.onboard_control_sensors_health & flag, bit
    assert s.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK


def test_long_statustext_is_chunked_as_mavlink2_defines(gcs):
    set_mode(gcs, GUIDED)
    ignore_all_but_acceleration = 0b110000111111 & ~0x1C0
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, ignore_all_but_acceleration, *[0.0] * 11
    )
    chunks = []
    while not chunks or len(chunks[-1].text.encode()) == 50:
        m = gcs.wait("STATUSTEXT", lambda m: m.id != 0 and (not chunks or m.id == chunks[0].id))
        chunks.append(m)
    assert [m.chunk_seq for m in chunks] == list(range(len(chunks)))
    assert "".join(m.text for m in chunks) == "Setpoint refused: neither position nor velocity set"


def test_health_follows_the_sim_link():
    """Sensors, position fix, estimator and pre-arm healthy while the sim's state flows; all lost with it."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            c.wait("GPS_RAW_INT", lambda m: m.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX, 30)
            stop(s.sim)
            c.wait("HEARTBEAT", lambda m: m.system_status == mavlink.MAV_STATE_CRITICAL, 10)
            status = c.wait("SYS_STATUS")
            lost_with_the_sim = (
                mavlink.MAV_SYS_STATUS_SENSOR_GPS,
                mavlink.MAV_SYS_STATUS_PREARM_CHECK,
                mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO,  # no HIL_SENSOR either
                mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
            )
            for flag in lost_with_the_sim:
                assert status.onboard_control_sensors_present & flag
                assert not status.onboard_control_sensors_health & flag
            assert c.wait("GPS_RAW_INT").fix_type == mavlink.GPS_FIX_TYPE_NO_FIX
            assert ekf_flags(c) == ardupilotmega.EKF_UNINITIALIZED
        finally:
            c.close()


CIRCLE, SURFACE = 7, 9


def run_cmd_both(c: Client, command: int, *params: float):
    """ardusub.py's `run_cmd` and `run_cmd_int`: the command as COMMAND_LONG, then as COMMAND_INT."""
    yield c.command(command, *params).result
    p = [*params, *[0.0] * (7 - len(params))]
    c.mav.command_int_send(c.sysid, 1, 0, command, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6])
    yield c.wait("COMMAND_ACK", lambda m: m.command == command).result


@pytest.mark.parametrize(
    ("command", "mode"), [(mavlink.MAV_CMD_NAV_LOITER_UNLIM, POSHOLD), (mavlink.MAV_CMD_NAV_LAND, SURFACE)]
)
def test_nav_loiter_unlim_and_land_change_mode_as_ardusub(gcs, command, mode):
    """ardusub.py MAV_CMD_NAV_LOITER_UNLIM / MAV_CMD_NAV_LAND: from CIRCLE to POSHOLD / SURFACE."""
    for _ in range(2):
        set_mode(gcs, CIRCLE)
    for result in run_cmd_both(gcs, command):
        assert result == mavlink.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda m: m.custom_mode == mode, 3)
        set_mode(gcs, CIRCLE)


def test_double_circle_and_circle_flies_round(gcs):
    """ardusub.py DoubleCircle: CIRCLE disarmed, arm, STABILIZE, CIRCLE again. Then it circles: 10 m radius
    round a centre 10 m ahead at CIRCLE_RATE (3 deg/s) for 30 sim s."""
    set_mode(gcs, CIRCLE)
    arm(gcs)
    set_mode(gcs, 0)
    att, p0 = gcs.wait("ATTITUDE"), gcs.wait("LOCAL_POSITION_NED")
    set_mode(gcs, CIRCLE)
    center = (p0.x + 10 * math.cos(att.yaw), p0.y + 10 * math.sin(att.yaw))
    start_ms, radii = p0.time_boot_ms, []
    while (p := gcs.wait("LOCAL_POSITION_NED")).time_boot_ms - start_ms < 30000:
        radii.append(math.dist((p.x, p.y), center))
    assert math.dist((p.x, p.y), (p0.x, p0.y)) > 5  # it moved round
    assert min(radii) > 9 and max(radii) < 11


def test_surface_mode_surfaces_then_holds_its_depth_in_alt_hold(gcs):
    """SURFACE climbs; at the surface it hands over to ALT_HOLD, holding the depth there (ArduSub's
    `ModeSurface::run`, ModeReason SURFACE_COMPLETE)."""
    set_mode(gcs, POSHOLD)
    arm(gcs)
    set_mode(gcs, SURFACE)
    wait_position_z = gcs.wait("LOCAL_POSITION_NED", lambda m: m.z < 0.5, timeout_s=60)
    assert wait_position_z.z > -0.5
    gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == ALT_HOLD, timeout_s=10)
    assert abs(gcs.wait("LOCAL_POSITION_NED").z) < 0.5


def test_return_to_launch_and_set_home(gcs):
    """NAV_RETURN_TO_LAUNCH: home at the surface, in GUIDED. DO_SET_HOME moves home (at the surface)."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    assert gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 1).result == mavlink.MAV_RESULT_ACCEPTED
    home = gcs.wait("HOME_POSITION")
    assert (home.x, home.y, home.z) == pytest.approx((p.x, p.y, 0.0), abs=0.3)
    lat, lon, _ = ORIGIN.to_geodetic((p.x + 5, p.y, 0))
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, 0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("HOME_POSITION").x == pytest.approx(p.x + 5, abs=1.0)
    set_mode(gcs, POSHOLD)
    assert gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == GUIDED, 3)
    wait_position(gcs, (p.x + 5, p.y, 0.0), 1.0, 120)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_HOME, 1).result == mavlink.MAV_RESULT_ACCEPTED


def test_do_change_speed_sets_the_speed_over_ground(gcs):
    """ardusub.py MAV_CMD_DO_CHANGE_SPEED, in GUIDED towards a far target (the autotest uses AUTO): ground
    speed within ±0.2 m/s of the speed asked for 2 s, each within 60 s. The autotest asks 1, 1.5, 0.5 m/s;
    bluerov2-heavy's top speed is about 0.9 m/s (docs/mavlink.md), so 0.6, 0.8, 0.4 here."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, p.x + 2000, p.y, p.z, *[0.0] * 8
    )
    for send_int in (False, True):
        for speed in (0.6, 0.8, 0.4):
            if send_int:
                gcs.mav.command_int_send(
                    gcs.sysid, 1, 0, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 1, speed, -1, 0, 0, 0, 0
                )
                result = gcs.wait(
                    "COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_CHANGE_SPEED
                ).result
            else:
                result = gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, speed, -1).result
            assert result == mavlink.MAV_RESULT_ACCEPTED
            wait_groundspeed(gcs, speed - 0.2, speed + 0.2, 2, 60)
    assert gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, -1).result == mavlink.MAV_RESULT_DENIED
    gcs.mav.param_set_send(gcs.sysid, 1, b"WP_SPD", 0.0, mavlink.MAV_PARAM_TYPE_REAL32)  # unlimited again
    gcs.wait("PARAM_VALUE", lambda m: m.param_id == "WP_SPD")


def wait_groundspeed(c: Client, low: float, high: float, minimum_duration_s: float, timeout_sim_s: float):
    """ardusub.py's wait_groundspeed, on LOCAL_POSITION_NED's velocity and the vehicle's clock."""
    start_ms, since = c.wait("LOCAL_POSITION_NED").time_boot_ms, None
    while True:
        m = c.wait("LOCAL_POSITION_NED")
        assert (m.time_boot_ms - start_ms) * 1e-3 < timeout_sim_s, f"ground speed not in {low}..{high}"
        if low <= math.hypot(m.vx, m.vy) <= high:
            since = m.time_boot_ms if since is None else since
            if m.time_boot_ms - since >= minimum_duration_s * 1000:
                return
        else:
            since = None


def test_set_gps_global_origin_moves_the_origin(gcs):
    """ardusub.py SetGlobalOrigin: the origin set, and GPS_GLOBAL_ORIGIN sent."""
    gcs.mav.set_gps_global_origin_send(gcs.sysid, int(47.607584 * 1e7), int(-122.343911 * 1e7), 0)
    o = gcs.wait("GPS_GLOBAL_ORIGIN", lambda m: m.latitude == 476075840, timeout_s=5)
    assert o.longitude == -1223439110
    gcs.mav.set_gps_global_origin_send(gcs.sysid, int(ORIGIN.lat_deg * 1e7), int(ORIGIN.lon_deg * 1e7), 0)
    gcs.wait("GPS_GLOBAL_ORIGIN", lambda m: m.latitude == 470000000, timeout_s=5)


def upload_relhome(c: Client, items) -> int:
    """ardusub.py's upload_simple_relhome_mission: (command, north m, east m, altitude m[, p1, p2]) from the
    origin, after the home item; the final MISSION_ACK type."""
    home = mavlink.MAVLink_mission_item_int_message(
        c.sysid, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 470000000, 80000000, 0, 0
    )
    msgs = [home]
    for seq, (command, n, e, alt, *p12) in enumerate(items, 1):
        lat, lon = global_of((n, e, -alt)) if (n, e) != (0, 0) else (0, 0)
        p1, p2 = (*p12, 0.0, 0.0)[:2]
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        msgs.append(
            mavlink.MAVLink_mission_item_int_message(
                c.sysid, 1, seq, frame, command, 0, 1, p1, p2, 0, 0, lat, lon, alt, 0
            )
        )
    c.mav.mission_count_send(c.sysid, 1, len(msgs), 0)
    while True:
        m = c.recv(5)
        assert m is not None, "mission upload stalled"
        if m.get_type() == "MISSION_ACK":
            return m.type
        if m.get_type() == "MISSION_REQUEST_INT":
            c.mav.send(msgs[m.seq])


def test_mission_start_from_circle_enters_auto(gcs):
    """ardusub.py MAV_CMD_MISSION_START: a waypoint 2000 m north and RTL; from CIRCLE, MISSION_START (as
    COMMAND_LONG and COMMAND_INT) switches to AUTO."""
    items = [(mavlink.MAV_CMD_NAV_WAYPOINT, 2000, 0, 0), (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0)]
    assert upload_relhome(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    arm(gcs)
    for result in run_cmd_both(gcs, mavlink.MAV_CMD_MISSION_START):
        assert result == mavlink.MAV_RESULT_ACCEPTED
        gcs.wait("HEARTBEAT", lambda m: m.custom_mode == 3, 3)
        set_mode(gcs, CIRCLE)
    set_mode(gcs, POSHOLD)
    gcs.mav.mission_clear_all_send(gcs.sysid, 1, 0)
    gcs.wait("MISSION_ACK")


def test_mission_items_flown_with_current_and_reached(gcs):
    """A mission of ArduSub's items: waypoint, speed change, loiter, a jump back once, surface.
    MISSION_CURRENT
    follows the items (the jump's target again) and MISSION_ITEM_REACHED names each NAV item once."""
    set_mode(gcs, POSHOLD)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    n0, e0 = p.x, p.y
    items = [
        (mavlink.MAV_CMD_NAV_WAYPOINT, n0 + 3, e0, -5),  # seq 1
        (mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 0, 1, 0.5),  # 2: 0.5 m/s
        (mavlink.MAV_CMD_NAV_LOITER_TIME, n0 + 3, e0 + 3, -5, 2),  # 3: 2 s
        (mavlink.MAV_CMD_DO_JUMP, 0, 0, 0, 1, 1),  # 4: back to seq 1, once
        (mavlink.MAV_CMD_NAV_LAND, 0, 0, 0),  # 5: surface where it is
    ]
    assert upload_relhome(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    set_mode(gcs, 3)
    reached, currents = [], []
    start_ms = gcs.wait("LOCAL_POSITION_NED").time_boot_ms
    while 5 not in reached:
        m = gcs.recv(5)
        assert m is not None
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif m.get_type() == "MISSION_CURRENT" and (not currents or currents[-1] != m.seq):
            currents.append(m.seq)
        elif m.get_type() == "LOCAL_POSITION_NED":
            assert m.time_boot_ms - start_ms < 240_000, (reached, currents)
    assert reached == [1, 3, 1, 3, 5]
    # the first MISSION_CURRENT (1, sent as AUTO starts) may come before the recording does
    assert currents[-5:] == [1, 3, 1, 3, 5] or currents == [3, 1, 3, 5]
    assert gcs.wait("LOCAL_POSITION_NED").z < 1.0  # surfaced


SUB_MISSION = Path(__file__).parent / "ardusub" / "sub_mission.txt"  # ArduPilot's file, unchanged
ARDUSUB_HOME = Origin(33.810313, -118.393867, 0.0)  # ardusub.py's SITL home, where the mission is laid out
# Item 4 is one turn of 50 m radius plus the 100 m to it: 420 m, beyond 400 s at bluerov2-heavy's ~0.9 m/s
# (ArduSub SITL's vectored frame is faster); twice the autotest's 400 s for it.
LOITER_TURN_TIMEOUT_S = 800


def test_dive_mission_flies_ardusubs_sub_mission():
    """ardusub.py DiveMission: ArduSub's own sub_mission.txt (three waypoints 50 m deep, one loiter turn of
    50 m radius at 25 m, NAV_LAND: surface at a location), armed, AUTO, `wait_waypoint(1, 5, max_dist=5)`:
    MISSION_CURRENT steps on through the items, each within 400 sim s of the one before, in AUTO throughout,
    until item 5 is current with NAV_CONTROLLER_OUTPUT's wp_dist under 5 m. Adapted: the vehicle is put at
    ArduSub's SITL home by moving the origin (SET_GPS_GLOBAL_ORIGIN) and setting home there; the loiter
    turn gets 800 s (LOITER_TURN_TIMEOUT_S); Tidehold's default limits stay on (the mission keeps within
    300 m of home). Its own SITL at full speed: nothing here runs on the wall clock."""
    with Sitl() as sitl, ground_station(sitl.gcs_port) as c:
        p = c.wait("LOCAL_POSITION_NED")
        lat, lon, _ = ARDUSUB_HOME.to_geodetic((-p.x, -p.y, 0.0))  # the origin that puts the vehicle there
        c.mav.set_gps_global_origin_send(c.sysid, round(lat * 1e7), round(lon * 1e7), 0)
        c.wait("GPS_GLOBAL_ORIGIN", lambda m: m.latitude == round(lat * 1e7), timeout_s=5)
        assert c.command(mavlink.MAV_CMD_DO_SET_HOME, 1).result == mavlink.MAV_RESULT_ACCEPTED
        items = wpl.read(SUB_MISSION)
        messages = [item.message((c.sysid, 1), seq, seq == 0) for seq, item in enumerate(items)]
        assert upload_list(c, messages, mavlink.MAV_MISSION_TYPE_MISSION).type == mavlink.MAV_MISSION_ACCEPTED
        arm(c)
        set_mode(c, AUTO)
        current, started_ms, timeline = 0, c.wait("SYSTEM_TIME").time_boot_ms, []
        while True:
            m = c.recv(5)
            assert m is not None, "telemetry stopped"
            kind = m.get_type()
            if kind == "HEARTBEAT":
                assert m.custom_mode == AUTO, f"left AUTO: {m.custom_mode}, {timeline}"
            elif kind == "SYSTEM_TIME":
                timeout_s = LOITER_TURN_TIMEOUT_S if current == 4 else 400
                assert m.time_boot_ms - started_ms < timeout_s * 1000, f"item {current + 1}: {timeline}"
            elif kind == "MISSION_CURRENT" and m.seq > current:
                current, started_ms = m.seq, c.wait("SYSTEM_TIME").time_boot_ms
                timeline.append((current, started_ms))
            elif kind == "NAV_CONTROLLER_OUTPUT" and current == 5 and m.wp_dist < 5:
                break
        assert [seq for seq, _ in timeline] == [1, 2, 3, 4, 5]


def test_set_position_target_global_int_moves_the_vehicle(gcs):
    """ardusub.py SET_POSITION_TARGET_GLOBAL_INT: lat, lon 5 degE7 (thousands of km away), 10 m deep, mask
    0b1111111111111000: moved more than 10 m within 200 s."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    start = gcs.wait("GLOBAL_POSITION_INT")
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    gcs.mav.set_position_target_global_int_send(
        0, gcs.sysid, 1, frame, 0b1111111111111000, 5, 5, -10, *[0] * 8
    )
    origin_of_start = Origin(start.lat * 1e-7, start.lon * 1e-7, 0.0)

    def moved(m):
        assert m.time_boot_ms - start.time_boot_ms < 200_000, "did not move far enough"
        return math.hypot(*origin_of_start.to_ned(m.lat * 1e-7, m.lon * 1e-7, 0.0)[:2]) > 10

    gcs.wait("GLOBAL_POSITION_INT", moved, timeout_s=120)
    set_mode(gcs, MANUAL)


def test_guided_pos_vel_accel_runs_back_and_forth(gcs):
    """ardusub.py GuidedPosVelAccel: WP_SPD 0.5 m/s, 15 m deep, SET_POSITION_TARGET_LOCAL_NED with position
    30 m south then back north, velocity 0 and an acceleration of 0.2 m/s² along the leg (yaw and yaw rate
    ignored); each leg reached within 0.5 m in distance / speed + 20 s. The acceleration is a feed-forward
    Tidehold's hover controllers do not use (docs/mavlink.md)."""
    speed, distance = 0.5, 30.0
    gcs.mav.param_request_read_send(gcs.sysid, 1, b"WP_SPD", -1)
    default = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "WP_SPD").param_value
    assert gcs.set_param("WP_SPD", speed).param_value == pytest.approx(speed)
    set_mode(gcs, GUIDED)
    arm(gcs)
    p = gcs.wait("LOCAL_POSITION_NED")
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, p.x, p.y, 15.0, *[0] * 8
    )
    wait_position(gcs, (p.x, p.y, 15.0), 0.5, 60)  # the autotest's dive(-15)
    pva_mode = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    for bearing in (180, 0):
        p = gcs.wait("LOCAL_POSITION_NED")
        cos, sin = math.cos(math.radians(bearing)), math.sin(math.radians(bearing))
        dest = (p.x + distance * cos, p.y + distance * sin, 15.0)
        accel = (0.2 * cos, 0.2 * sin, 0.0)
        gcs.mav.set_position_target_local_ned_send(
            0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, pva_mode, *dest, 0, 0, 0, *accel, 0, 0
        )
        wait_position(gcs, dest, 0.5, distance / speed + 20)
    set_mode(gcs, MANUAL)
    gcs.set_param("WP_SPD", default)


def test_a_velocity_setpoint_moves_the_target_for_3_sim_seconds_at_a_speed_up(gcs):
    """ArduSub's GUIDED velocity timeout (GUIDED_VEL_TIMEOUT_MS, 3 s) on the vehicle's clock at --speedup 8:
    one 0.5 m/s setpoint, north in LOCAL_NED then east in GLOBAL_INT, moves the target 1.5 m (3 sim s, to a
    step), not 3 wall s of sim time (12 m at 8×). The target is read 6 sim s after the setpoint."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    target_id = mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, target_id, 20_000).result == 0  # 50 Hz
    north = mavlink.MAVLink_set_position_target_local_ned_message(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_VELOCITY, 0, 0, 0, 0.5, 0, 0, *[0] * 5
    )
    east = mavlink.MAVLink_set_position_target_global_int_message(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_GLOBAL_INT, MASK_VELOCITY, 0, 0, 0, 0, 0.5, 0, *[0] * 5
    )
    for setpoint, direction in ((north, (1, 0)), (east, (0, 1))):
        before = gcs.wait("POSITION_TARGET_LOCAL_NED")
        gcs.mav.send(setpoint)
        later_ms = before.time_boot_ms + 6000
        after = gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: m.time_boot_ms > later_ms, 30)  # noqa: B023
        moved = (after.x - before.x, after.y - before.y, after.z - before.z)
        assert moved == pytest.approx((1.5 * direction[0], 1.5 * direction[1], 0.0), abs=0.02), moved


def delay_sim(c: Client, seconds: float) -> None:
    """ardusub.py's delay_sim_time: until the vehicle's clock has advanced `seconds` (time_boot_ms of the
    10 Hz LOCAL_POSITION_NED, the same clock as SYSTEM_TIME's, sent more often)."""
    t0 = c.wait("LOCAL_POSITION_NED").time_boot_ms
    c.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms - t0 >= seconds * 1000, timeout_s=30)


def test_mode_changes_keep_the_depth(gcs):
    """ardusub.py ModeChanges: ALT_HOLD, POSHOLD, STABILIZE, ALT_HOLD, STABILIZE, ALT_HOLD, 2 s each, then
    MANUAL and disarm: the depth within 0.2 m of where it started. Adapted: the autotest makes the sub
    neutrally buoyant (SIM_BUOYANCY 0); bluerov2-heavy is 0.98 N heavy and STABILIZE holds no depth (nor does
    ArduSub's), so it sinks there (~5 cm/s). So: each depth-holding period within 0.05 m, and the whole within
    0.2 m plus what the STABILIZE periods sank. SURFTRAK (21) does not exist here."""
    set_mode(gcs, POSHOLD)
    arm(gcs)
    delay_sim(gcs, 3)  # the autotest's "vehicle to settle"
    start = before = gcs.wait("VFR_HUD").alt
    sank_m = 0.0
    for mode in (ALT_HOLD, POSHOLD, 0, ALT_HOLD, 0, ALT_HOLD):
        set_mode(gcs, mode)
        delay_sim(gcs, 2)
        after = gcs.wait("VFR_HUD").alt
        if mode == 0:
            sank_m += before - after
        else:
            assert after == pytest.approx(before, abs=0.05), f"mode {mode} moved the depth"
        before = after
    # the depth is read before MANUAL: there the heavy vehicle sinks for as long as the disarm's round trip
    # lasts in sim time, which at --speedup max depends on the machine's load
    assert before == pytest.approx(start - sank_m, abs=0.2)
    set_mode(gcs, MANUAL)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED


def manual_control(c: Client, x=0, y=0, z=500, r=0) -> None:
    c.mav.manual_control_send(c.sysid, x, y, z, r, 0)


def hold_sticks(c: Client, seconds: float, **sticks):
    """MANUAL_CONTROL with `sticks` at each LOCAL_POSITION_NED for `seconds` of sim time, then neutral; the
    last position."""
    t0 = c.wait("LOCAL_POSITION_NED").time_boot_ms
    while (p := c.wait("LOCAL_POSITION_NED")).time_boot_ms - t0 < seconds * 1000:
        manual_control(c, **sticks)
    manual_control(c)
    return p


def test_position_hold_holds_and_the_sticks_move_it():
    """ardusub.py PositionHold: POSHOLD facing north, throttle 1300 for 3 s (a dive), settle 2 s; hold 10 s
    within 1 m; forward 1600 (25 %) for 10 s moves it at least 2 m within 30° of north. The 1 m/s current
    part (SIM_WIND_*) has no equivalent parameter here. RC 1300 µs = 1000 · (1300 − 1500) / 400 … as
    MANUAL_CONTROL z 250 (down), 1600 µs as x 250. Own SITL: the sticks' 3 s pilot timeout would leak into
    the module's tests."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            set_mode(c, POSHOLD)
            arm(c)
            surface_side = c.wait("LOCAL_POSITION_NED").z
            hold_sticks(c, 3, z=250)
            delay_sim(c, 2)
            start = c.wait("LOCAL_POSITION_NED")
            assert start.z > surface_side + 0.5  # dived: z stick down at half is 0.25 m/s
            delay_sim(c, 10)
            p = c.wait("LOCAL_POSITION_NED")
            assert math.dist((p.x, p.y), (start.x, start.y)) < 1
            p = hold_sticks(c, 10, x=250)
            north, east = p.x - start.x, p.y - start.y
            heading = math.degrees(math.atan2(east, north))
            assert math.hypot(north, east) >= 2 and abs(heading - math.degrees(c.wait("ATTITUDE").yaw)) < 30
        finally:
            c.close()


RATES_IGNORED = 0b00000111  # ATTITUDE_TARGET_TYPEMASK_BODY_{ROLL,PITCH,YAW}_RATE_IGNORE
THROTTLE_IGNORED = RATES_IGNORED | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE


def send_attitude(c: Client, roll_deg, yaw_deg, thrust=0.5, type_mask=RATES_IGNORED, q=None) -> None:
    q = quat_from_euler(math.radians(roll_deg), 0.0, math.radians(yaw_deg)) if q is None else q
    c.mav.set_attitude_target_send(0, c.sysid, 1, type_mask, list(q), 0, 0, 0, thrust)


def wait_roll(c: Client, roll_deg, send, accuracy_deg=5, timeout_sim_s=30, hold_sim_s=2) -> None:
    """ardusub.py's wait_roll(absolute_value=True, minimum_duration=hold_sim_s, called_function=send): |roll|
    within accuracy_deg of roll_deg for hold_sim_s, within timeout_sim_s of the vehicle's clock, calling
    send() at every ATTITUDE."""
    start_ms = c.wait("ATTITUDE").time_boot_ms
    since_ms = None
    while True:
        send()
        m = c.wait("ATTITUDE")
        assert (m.time_boot_ms - start_ms) * 1e-3 <= timeout_sim_s, f"roll {math.degrees(m.roll):.1f}°"
        if abs(abs(math.degrees(m.roll)) - roll_deg) > accuracy_deg:
            since_ms = None
        elif since_ms is None:
            since_ms = m.time_boot_ms
        elif (m.time_boot_ms - since_ms) * 1e-3 >= hold_sim_s:
            return


def dive_below(c: Client, depth_m: float) -> None:
    """In GUIDED, to depth_m if shallower (earlier tests may have left the vehicle at the surface)."""
    p = c.wait("LOCAL_POSITION_NED")
    c.mav.set_position_target_local_ned_send(
        0, c.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, p.x, p.y, max(p.z, depth_m),
        *[0] * 6, 0.0, 0
    )
    wait_position(c, (p.x, p.y, max(p.z, depth_m)), 0.5, 60)


def test_set_attitude_target_in_guided_heading_climb_and_roll(gcs):
    """SET_ATTITUDE_TARGET as ArduSub's GUIDED takes it (attitude and thrust, `guided_set_angle`): heading 45°
    held, thrust 0.25 sinks (earlier tests may have left the vehicle at the surface); a 45° roll held ±5°
    for 2 s while streamed, 90° scaled to ArduSub's ANGLE_MAX 45°; level again within 1 + 5 s of the last
    one (GUIDED_ATTITUDE_TIMEOUT_MS), the heading kept."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    send_attitude(gcs, 0, 45)
    gcs.wait("ATTITUDE", lambda m: abs(math.degrees(m.yaw) - 45) < 5, timeout_s=30)
    depth = gcs.wait("LOCAL_POSITION_NED").z
    deadline_ms = gcs.wait("LOCAL_POSITION_NED").time_boot_ms + 10_000
    while (p := gcs.wait("LOCAL_POSITION_NED")).z < depth + 1:
        assert p.time_boot_ms < deadline_ms, "did not sink 1 m in 10 s"
        send_attitude(gcs, 0, 45, 0.25)
    send_attitude(gcs, 0, 45, 0.5)
    wait_roll(gcs, 45, lambda: send_attitude(gcs, 45, 45))
    wait_roll(gcs, 45, lambda: send_attitude(gcs, 90, 45))
    last_ms = gcs.wait("ATTITUDE").time_boot_ms
    level = gcs.wait("ATTITUDE", lambda m: abs(math.degrees(m.roll)) < 5, timeout_s=30)
    assert level.time_boot_ms - last_ms < 6000
    assert abs(math.degrees(level.yaw) - 45) < 5


def test_an_attitude_targets_climb_lasts_one_sim_second(gcs):
    """ArduSub's guided_set_angle climb rate ends with its angle target (GUIDED_ATTITUDE_TIMEOUT_MS, 1 s): one
    SET_ATTITUDE_TARGET at thrust 0 (full down) moves the depth target PILOT_DEPTH_RATE down for 1 s of sim
    time, then the target holds."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    dive_below(gcs, 5.0)
    assert gcs.set_param("PILOT_DEPTH_RATE", 0.4).param_value == pytest.approx(0.4)
    try:
        before = gcs.wait("POSITION_TARGET_LOCAL_NED")
        send_attitude(gcs, 0, math.degrees(gcs.wait("ATTITUDE").yaw), thrust=0.0)
        later_ms = before.time_boot_ms + 4000
        after = gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: m.time_boot_ms > later_ms, timeout_s=30)
        assert after.z - before.z == pytest.approx(0.4, abs=0.02)  # 1 s at 0.4 m/s, not 3 s
    finally:
        assert gcs.set_param("PILOT_DEPTH_RATE", 0.5).param_value == 0.5


def test_upside_down(gcs):
    """ardusub.py UpsideDown: in ALT_HOLD, SET_ATTITUDE_TARGET with the body rates and the thrust ignored,
    streamed at every ATTITUDE: roll 45°, 90°, 120°, 180°, each back to 0°, each |roll| within 5° for 2 s
    within 30 sim s. Adapted: bluerov2-heavy instead of SITL's vectored_6dof frame, and first a dive to 5 m
    in GUIDED (the autotest starts under water; here earlier tests may have left the vehicle at the
    surface)."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    dive_below(gcs, 5.0)
    set_mode(gcs, ALT_HOLD)
    depth = gcs.wait("LOCAL_POSITION_NED").z
    for roll_deg in (45, 90, 120, 180):
        for target_deg in (roll_deg, 0):
            send = lambda t=target_deg: send_attitude(gcs, t, 0, type_mask=THROTTLE_IGNORED)  # noqa: E731
            wait_roll(gcs, target_deg, send)
    assert gcs.wait("LOCAL_POSITION_NED").z == pytest.approx(depth, abs=0.5)  # ALT_HOLD kept the depth
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED


def told(c: Client) -> str:
    """The STATUSTEXTs since the last clear, joined: a long one comes in 50-character chunks."""
    return "".join(c.statustexts)


def test_bad_attitude_targets_are_refused_and_change_nothing(gcs):
    """A SET_ATTITUDE_TARGET for a 60° roll that is not a unit quaternion (NaN, twice its length), has its
    thrust outside 0..1 (or NaN) in GUIDED, or its thrust set in ALT_HOLD, or comes in POSHOLD, is refused
    with a STATUSTEXT saying why (once a wall second per reason: streamed until it is told, at least 2 sim
    s), and the vehicle stays level on its heading."""
    set_mode(gcs, GUIDED)
    arm(gcs)
    heading = gcs.wait("ATTITUDE").yaw
    q = quat_from_euler(math.radians(60), 0.0, heading)
    cases = [
        (GUIDED, dict(q=[math.nan, 0, 0, 0]), "not a unit quaternion"),
        (GUIDED, dict(q=2 * q), "not a unit quaternion"),
        (GUIDED, dict(q=q, thrust=1.5), "thrust not in 0..1"),
        (GUIDED, dict(q=q, thrust=math.nan), "thrust not in 0..1"),
        (GUIDED, dict(q=q, type_mask=THROTTLE_IGNORED), "attitude and thrust must both be set"),
        (ALT_HOLD, dict(q=q), "thrust must be ignored, attitude set"),
        (POSHOLD, dict(q=q, type_mask=THROTTLE_IGNORED), "not in GUIDED or ALT_HOLD"),
    ]
    for mode, fields, reason in cases:
        set_mode(gcs, mode)
        gcs.statustexts.clear()
        start_ms = gcs.wait("ATTITUDE").time_boot_ms
        while (m := gcs.wait("ATTITUDE")).time_boot_ms - start_ms < 2000 or reason not in told(gcs):
            assert m.time_boot_ms - start_ms < 20_000, (reason, gcs.statustexts)
            send_attitude(gcs, 0, 0, **fields)
            assert abs(math.degrees(m.roll)) < 3, (reason, math.degrees(m.roll))
            assert abs(math.degrees(math.remainder(m.yaw - heading, math.tau))) < 3, reason
    set_mode(gcs, MANUAL)


def test_poshold_bounce_back():
    """ardusub.py PosHoldBounceBack: POSHOLD after a 3 s dive; forward stick for 3 s, then release: measured
    every sim second, it never comes back more than 0.2 m from the farthest point and stops (< 0.1 m a
    second) within 10 s. The autotest's grid is PILOT_SPEED 50, 150, 250 cm/s × 1700, 1800, 1900 µs; its
    extremes here (50 × 1700 µs, 250 × 1900 µs: x 500 and 1000), to keep the test short."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            set_mode(c, POSHOLD)
            arm(c)
            hold_sticks(c, 3, z=250)
            delay_sim(c, 2)
            for pilot_speed, x in ((50, 500), (250, 1000)):
                c.mav.param_set_send(c.sysid, 1, b"PILOT_SPEED", pilot_speed, mavlink.MAV_PARAM_TYPE_REAL32)
                c.wait("PARAM_VALUE", lambda m: m.param_id == "PILOT_SPEED")
                start = c.wait("LOCAL_POSITION_NED")
                hold_sticks(c, 3, x=x)
                farthest = previous = 0.0
                for second in range(11):
                    assert second < 10, f"PILOT_SPEED {pilot_speed}, x {x}: took too long to stop"
                    delay_sim(c, 1)
                    p = c.wait("LOCAL_POSITION_NED")
                    now = math.dist((p.x, p.y), (start.x, start.y))
                    assert now - farthest > -0.2, f"bounced back from {farthest:.2f} to {now:.2f} m"
                    farthest = max(farthest, now)
                    if abs(now - previous) < 0.1:
                        break
                    previous = now
        finally:
            c.close()


def test_utm_global_position_next_waypoint_in_auto(gcs):
    """ardusub.py UTMGlobalPositionWaypoint: a waypoint 50 m north at 10 m depth and RTL; in AUTO the next
    waypoint fields are item 1's lat/lon (±1 degE7) with NEXT_WAYPOINT_AVAILABLE."""
    items = [(mavlink.MAV_CMD_NAV_WAYPOINT, 50, 0, -10), (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0)]
    assert upload_relhome(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    gcs.mav.mission_request_int_send(gcs.sysid, 1, 1, 0)
    wp = gcs.wait("MISSION_ITEM_INT", lambda m: m.seq == 1)
    arm(gcs)
    set_mode(gcs, 3)
    assert gcs.command(mavlink.MAV_CMD_MISSION_START).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("MISSION_CURRENT", lambda m: m.seq == 1, timeout_s=30)
    assert (
        gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_UTM_GLOBAL_POSITION).result == 0
    )
    utm = gcs.wait("UTM_GLOBAL_POSITION")
    assert abs(utm.next_lat - wp.x) <= 1 and abs(utm.next_lon - wp.y) <= 1
    assert utm.flags & mavlink.UTM_DATA_AVAIL_FLAGS_NEXT_WAYPOINT_AVAILABLE
    set_mode(gcs, POSHOLD)
    gcs.mav.mission_clear_all_send(gcs.sysid, 1, 0)
    gcs.wait("MISSION_ACK")


def test_reboot_restarts_the_autopilot_keeping_parameters_and_mission():
    """PREFLIGHT_REBOOT_SHUTDOWN p1 1: refused while armed (as ArduPilot); disarmed, accepted: the autopilot
    process stops and tidehold-sitl starts it again, disarmed, with the parameter and mission it had."""
    with Launched(launcher_args=("--identity", "ardusub")) as launched:
        c = Client(launched.gcs_port, timeout_s=60)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            reboot = mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
            assert c.command(reboot, 1).result == mavlink.MAV_RESULT_FAILED  # it starts armed
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
            c.mav.param_set_send(c.sysid, 1, b"SMC_RHO", 0.4, mavlink.MAV_PARAM_TYPE_REAL32)
            c.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_RHO")
            items = [(mavlink.MAV_CMD_NAV_WAYPOINT, 3, 4, -5), (mavlink.MAV_CMD_NAV_LAND, 0, 0, 0)]
            assert upload_relhome(c, items) == mavlink.MAV_MISSION_ACCEPTED
            assert c.heartbeat.custom_mode == GUIDED  # tidehold-sitl starts it armed in GUIDED
            assert c.command(reboot, 1).result == mavlink.MAV_RESULT_ACCEPTED
            # restarted without the launcher's start-up requests: disarmed, in the default POSHOLD
            hb = c.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == POSHOLD, 30)
            assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            c.mav.param_request_read_send(c.sysid, 1, b"SMC_RHO", -1)
            assert c.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_RHO").param_value == pytest.approx(0.4)
            c.mav.mission_request_list_send(c.sysid, 1, 0)
            assert c.wait("MISSION_COUNT").count == 3  # home and the two items
            c.mav.mission_request_int_send(c.sysid, 1, 2, 0)
            assert c.wait("MISSION_ITEM_INT", lambda m: m.seq == 2).command == mavlink.MAV_CMD_NAV_LAND
        finally:
            c.close()


def rc_throttle(pwm: int) -> int:
    """MANUAL_CONTROL z of an ArduSub RC throttle pulse: 1500 µs neutral, ±400 µs full (z 0..1000, 500
    neutral, up positive)."""
    return max(0, min(1000, round(500 + (pwm - 1500) * 500 / 400)))


def wait_altitude(c: Client, low: float, high: float, pwm: int, timeout_sim_s: float = 120) -> None:
    """ardusub.py's wait_altitude (AMSL: minus the depth, the origin at sea level) with the throttle held at
    `pwm`, then neutral. Adapted: reached when the altitude is in low..high or passed through it between two
    samples (at --speedup max a sample can be seconds of sim time apart on a loaded machine)."""
    first = c.wait("LOCAL_POSITION_NED")
    before = -first.z
    while True:
        m = c.wait("LOCAL_POSITION_NED")
        now = -m.z
        if min(before, now) <= high and max(before, now) >= low:
            break
        assert (m.time_boot_ms - first.time_boot_ms) * 1e-3 < timeout_sim_s, (
            f"altitude {now:.2f} never in {low}..{high}"
        )
        c.mav.manual_control_send(c.sysid, 0, 0, rc_throttle(pwm), 0, 0)
        before = now
    c.mav.manual_control_send(c.sysid, 0, 0, 500, 0, 0)


def watch_altitude_maintained(c: Client, delta_m: float = 0.3, timeout_sim_s: float = 5.0) -> None:
    """ardusub.py's watch_altitude_maintained: the altitude for 5 sim s within 0.3 m of the first."""
    first = c.wait("LOCAL_POSITION_NED")
    while (m := c.wait("LOCAL_POSITION_NED")).time_boot_ms - first.time_boot_ms < timeout_sim_s * 1000:
        c.mav.manual_control_send(c.sysid, 0, 0, 500, 0, 0)
        assert abs(m.z - first.z) <= delta_m, f"altitude not maintained: {-first.z:.2f} → {-m.z:.2f}"


def test_altitude_hold_follows_the_throttle_and_holds():
    """ardusub.py AltitudeHold in ALT_HOLD: to −5 m, full down to −20…−19, up (1900) to −14…−13, the altitude
    maintained ±0.3 m for 5 s after each. Adapted: its last leg (up to −5…−4) is left out to keep the test
    short, the settling after a stick is 2 s instead of 1 (the joystick is released in wall time, so at the
    SITL's speed-up the depth target stops late by a varying amount of sim time), and its SIM_BUOYANCY part
    has no equivalent here. Own SITL: the joystick's 3 s pilot timeout would leak into the module's tests."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            set_mode(c, ALT_HOLD)
            arm(c)
            wait_altitude(c, -6, -5, 1700 if c.wait("LOCAL_POSITION_NED").z > 5 else 1300)
            delay_sim(c, 1)
            watch_altitude_maintained(c)
            for low, high, pwm in ((-20, -19, 1000), (-14, -13, 1900)):
                wait_altitude(c, low, high, pwm)
                delay_sim(c, 2)  # "vehicle to settle"
                watch_altitude_maintained(c)
        finally:
            c.close()


def gcs_heartbeat(c: Client) -> None:
    c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)


def wait_sim(c: Client, found, timeout_sim_s: float, heartbeats: bool):
    """The first message `found` accepts within timeout_sim_s of the vehicle's clock (LOCAL_POSITION_NED's
    time_boot_ms); with `heartbeats` a GCS heartbeat at each LOCAL_POSITION_NED (10 Hz of sim time, as
    ardusub.py's set_heartbeat_rate(speedup) keeps its 1 Hz in sim time), without them silence."""
    start_ms = None
    while True:
        m = c.recv(1.0)
        assert m is not None, "the vehicle fell silent"
        if found(m):
            return m
        if m.get_type() == "LOCAL_POSITION_NED":
            start_ms = m.time_boot_ms if start_ms is None else start_ms
            assert (m.time_boot_ms - start_ms) * 1e-3 <= timeout_sim_s, f"not within {timeout_sim_s} sim s"
            if heartbeats:
                gcs_heartbeat(c)


def vehicle_mode(mode: int):
    return lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and m.custom_mode == mode


def statustext(fragment: str):
    return lambda m: m.get_type() == "STATUSTEXT" and fragment in m.text


def surface_when_this_gcs_is_lost(c: Client) -> None:
    """The autotest's GCS failsafe set-up, once the state flows: this client's system is SYSID_MYGCS
    (ArduSub's MAV_GCS_SYSID), FS_GCS_ENABLE 4 (SURFACE)."""
    c.wait("LOCAL_POSITION_NED", timeout_s=30)
    assert c.set_param("SYSID_MYGCS", c.conn.mav.srcSystem).param_value == 255
    assert c.set_param("FS_GCS_ENABLE", 4).param_value == 4


def test_gcs_failsafe_surfaces_and_clears():
    """ardusub.py GCSFailsafe: armed, MAV_GCS_SYSID (ArduSub's new name of SYSID_MYGCS, Tidehold's name) the
    autotest's own system, FS_GCS_ENABLE 4, heartbeats stopped: SURFACE within 60 s; heartbeats again: "GCS
    Failsafe Cleared" within 60 s; disarm. Adapted: the parameters are set before the arm and the first
    heartbeat (the default action, disarm, could otherwise run in between at the SITL's speed-up), the
    autotest's MANUAL is entered first (its default mode), and FS_GCS_TIMEOUT (5 s, ArduSub's default) runs on
    the wall clock here, on the sim's in ArduSub's SITL: at --speedup 8 the 60 sim s are 7.5 wall s. Own
    SITL: a heard ground station's silence would disarm the module's later tests."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            surface_when_this_gcs_is_lost(c)
            set_mode(c, MANUAL)
            gcs_heartbeat(c)
            arm(c)
            wait_sim(c, vehicle_mode(SURFACE), 60, heartbeats=False)
            text = wait_sim(c, statustext("GCS Failsafe Cleared"), 60, heartbeats=True).text
            assert text == "GCS Failsafe Cleared"
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        finally:
            c.close()


DEPTH_SENSOR_FAILS_AT_S = 90.0  # sim time: after the dive to 9.5 m (about 20 sim s from the arm)


def test_surface_sensorless_rises_on_fixed_thrust():
    """ArduSub_Tests/SurfaceSensorless: armed in STABILIZE, MAV_GCS_SYSID the autotest's own system, throttle
    1100 until the altitude is −10…−9 m (60 s), 1500; FS_GCS_ENABLE 4; the depth sensor fails; heartbeats
    stopped: SURFACE; the altitude −1…0 m within 60 s; heartbeats again: "GCS Failsafe Cleared" within 60 s;
    disarm. The vehicle knows no depth in SURFACE and pushes up at SFC_NOBARO_THST (10 %, ArduSub's nobaro
    SURFACE). Adapted: the depth sensor fails at a sim time given to the sim (--depth-sensor-fails-at; the
    autotest's SIM_BARO_DISABLE is a parameter set when it wants), so the test waits for its "Depth sensor
    error!" with heartbeats, as the autotest's are until then; the surfacing is read from the sim's truth, the
    GCS having no depth from the vehicle any more (the autotest reads the vehicle's altitude); as
    GCSFailsafe's port, the parameters are set before the arm and the first heartbeat, the autotest's reboot
    is this test's own SITL, which starts 11 m deep: a climb to −3…−2 m stands in for the reboot's surface;
    FS_GCS_TIMEOUT runs on the wall clock."""
    fails_at = ("--depth-sensor-fails-at", repr(DEPTH_SENSOR_FAILS_AT_S))
    with Sitl(speedup=SPEEDUP, sim_args=fails_at) as s, TrueState(s.zenoh) as truth:
        c = Client(s.gcs_port)
        try:
            surface_when_this_gcs_is_lost(c)
            set_mode(c, STABILIZE)
            arm(c)
            wait_altitude(c, -3, -2, 1900, timeout_sim_s=60)  # the autotest's reboot to the surface
            wait_altitude(c, -10, -9, 1100, timeout_sim_s=60)
            assert not [t for t in c.statustexts if "Depth sensor" in t], "the depth failed during the dive"
            wait_sim(c, statustext("Depth sensor error!"), DEPTH_SENSOR_FAILS_AT_S, heartbeats=True)
            assert truth.depth_m() > 5.0  # still deep: STABILIZE at neutral throttle holds about its depth
            wait_sim(c, vehicle_mode(SURFACE), 60, heartbeats=False)
            wait_sim(c, lambda m: 0.0 <= truth.depth_m() <= 1.0, 60, heartbeats=False)
            text = wait_sim(c, statustext("GCS Failsafe Cleared"), 60, heartbeats=True).text
            assert text == "GCS Failsafe Cleared"
            assert 0.0 <= truth.depth_m() <= 1.0  # it stays at the surface
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        finally:
            c.close()


def test_pilot_input_failsafe_disabled_then_enabled_as_throttle_failsafe():
    """ardusub.py ThrottleFailsafe, on the pilot input Tidehold has: its RC receiver failsafe (RC_PROTOCOLS,
    SIM_RC_FAIL, FS_THR_ENABLE) has no counterpart here, the pilot's sticks being MANUAL_CONTROL, whose loss
    is FS_PILOT_INPUT's (ArduSub's failsafe_pilot_input_check, compiled out of ArduSub's SITL). As the case:
    GCS failsafe off, the input lost with its failsafe disabled (FS_PILOT_INPUT 0): no action; the action
    switched on while the input is still lost: it runs. Adapted: the vehicle is armed, and the action is
    disarm (FS_PILOT_INPUT 2; ArduSub's pilot input failsafe has no surface); FS_PILOT_TMO_S 0.5 s, on the
    wall clock (as the GCS failsafe's). Own SITL: the joystick's silence would leak into the module's."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            for name, value in (("FS_GCS_ENABLE", 0), ("FS_PILOT_INPUT", 0), ("FS_PILOT_TMO_S", 0.5)):
                assert c.set_param(name, value).param_value == value
            set_mode(c, MANUAL)
            arm(c)
            manual_control(c)  # the pilot is heard, then silent
            assert c.absent("STATUSTEXT", lambda m: "Lost manual control" in m.text, 2.0)
            assert armed(c.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1))
            assert c.set_param("FS_PILOT_INPUT", 2).param_value == 2
            c.wait_text("Lost manual control", 5)
            c.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and not armed(m), 5)
        finally:
            c.close()


def rc_stick(pwm: int) -> int:
    """MANUAL_CONTROL x, y or r of an ArduSub RC pulse: 1500 µs neutral, ±400 µs full (±1000)."""
    return round((pwm - 1500) * 1000 / 400)


class ManualDive:
    """ardusub.py's DiveManual pilot: the sticks resent at every LOCAL_POSITION_NED, the largest roll and
    pitch of every ATTITUDE kept, the timeouts on the vehicle's clock."""

    def __init__(self, c: Client):
        self.c = c
        self.max_tilt_deg = 0.0
        # 50 Hz of wall clock (the stream rates' clock): ~6 per sim second at the SITL's speed-up
        for msg_id in (mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_VFR_HUD):
            assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 20_000).result == 0

    def fly(self, sticks: dict, reached, timeout_sim_s: float) -> None:
        """Hold `sticks` until reached(LOCAL_POSITION_NED or VFR_HUD, the previous one of its kind or None) is
        true, from the LOCAL_POSITION_NED at which they are first sent."""
        first = self.c.wait("LOCAL_POSITION_NED")
        manual_control(self.c, **sticks)
        start_ms, previous = first.time_boot_ms, {"LOCAL_POSITION_NED": first}
        while True:
            m = self.c.recv(5)
            assert m is not None, "the vehicle went silent"
            kind = m.get_type()
            if kind == "ATTITUDE":
                tilt = max(abs(math.degrees(m.roll)), abs(math.degrees(m.pitch)))
                self.max_tilt_deg = max(self.max_tilt_deg, tilt)
            if kind not in ("LOCAL_POSITION_NED", "VFR_HUD"):
                continue
            if kind == "LOCAL_POSITION_NED":
                manual_control(self.c, **sticks)
                assert (m.time_boot_ms - start_ms) * 1e-3 <= timeout_sim_s, f"{sticks}: not reached in time"
            if reached(m, previous.get(kind)):
                return
            previous[kind] = m

    def distance(self, sticks: dict, distance_m: float, accuracy_m: float, timeout_sim_s: float, along_track):
        """wait_distance: the horizontal distance from here within distance_m ± accuracy_m, failing on an
        overshoot; straight from the start or, `along_track`, summed along the track."""
        start, travelled = None, 0.0

        def reached(m, before):
            nonlocal start, travelled
            if m.get_type() != "LOCAL_POSITION_NED":
                return False
            if start is None:
                start = before
            travelled += math.dist((m.x, m.y), (before.x, before.y))
            now = travelled if along_track else math.dist((m.x, m.y), (start.x, start.y))
            assert now <= distance_m + accuracy_m, f"overshoot: {now:.1f} m"
            return abs(now - distance_m) <= accuracy_m

        self.fly(sticks, reached, timeout_sim_s)

    def heading(self, sticks: dict, heading_deg: int = 0, accuracy_deg: int = 5, timeout_sim_s: float = 30):
        """wait_heading on VFR_HUD's heading (0..359), or its passing through heading ± accuracy between two
        samples: 1550 µs of yaw turns the vehicle at ~90 °/s, 15° from one sample to the next."""

        def reached(m, before):
            if m.get_type() != "VFR_HUD":
                return False
            if abs(m.heading - heading_deg) <= accuracy_deg:
                return True
            turned = (m.heading - before.heading) % 360 if before else 360  # yawing right
            return turned < 180 and (heading_deg - before.heading) % 360 <= turned

        self.fly(sticks, reached, timeout_sim_s)


def test_dive_manual_flies_its_legs_upright():
    """ardusub.py DiveManual in MANUAL: throttle 1600, forward 1600, lateral 1550 µs (MANUAL_CONTROL z 625,
    x 250, y 125) until 50 ± 7 m (200 s); yaw 1550 (r 125) to heading 0 (30 s); 50 ± 7 m again (100 s);
    heading 0; forward neutral, lateral 1100 (y −1000) until 75 ± 7 m (100 s). The vehicle stays upright all
    the way: the combined quarter sticks tilt it (Munk moments of the added mass against W·BG) less than 25°,
    the full lateral stick with the throttle up less than 45°. Adapted: the two 50 m legs are measured along
    the track. Their diagonal sticks make a Munk yaw moment (Y_v̇ − X_u̇) u v ≈ 0.08 N·m that only the
    preset's quadratic yaw damping opposes, so bluerov2-heavy turns at ~13°/s on a 2.3 m circle and never
    gets 43 m from where the leg began (ArduSub SITL's submarine has no added mass, so none of that). The
    heading counts as reached when VFR_HUD (asked for at 50 Hz: its default 4 Hz of wall clock is 0.5 Hz of
    sim time here) passes through it between two samples. ArduSub SITL starts at the surface, where throttle
    1600 holds it; here the vehicle starts 11 m deep and that throttle brings it up to the surface, where the
    lateral leg's 68 m take it ~95 s (test_surface has the leg in process). Its closing check of
    SCALED_PRESSURE3 (a TSYS01 temperature sensor at 40 °C) does not apply: there is no such sensor. Own
    SITL: the joystick's 3 s pilot timeout would leak into the module's tests."""
    with Sitl(speedup=SPEEDUP) as s:
        c = Client(s.gcs_port)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            assert c.set_param("FENCE_ENABLE", 0.0).param_value == 0.0  # the legs leave the default fence
            set_mode(c, MANUAL)
            arm(c)
            pilot = ManualDive(c)
            dive = {"x": rc_stick(1600), "y": rc_stick(1550), "z": rc_throttle(1600)}
            pilot.distance(dive, 50, 7, 200, along_track=True)
            pilot.heading({**dive, "r": rc_stick(1550)})
            pilot.distance(dive, 50, 7, 100, along_track=True)
            pilot.heading({**dive, "r": rc_stick(1550)})
            assert pilot.max_tilt_deg < 25, f"tilted {pilot.max_tilt_deg:.0f}°"
            pilot.distance({"y": rc_stick(1100), "z": rc_throttle(1600)}, 75, 7, 100, along_track=False)
            assert pilot.max_tilt_deg < 45, f"tilted {pilot.max_tilt_deg:.0f}°"
            manual_control(c)
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        finally:
            c.close()
