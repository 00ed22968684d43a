"""The ground-station link against pymavlink clients: one real SITL (bluerov2-heavy, ArduSub identity,
speed-up max) shared by the module; every request checked by what comes back on the wire."""

import itertools
import math
import socket
import struct
import time

import pytest
from gcs_support import Client, Sitl, ground_station, mavlink
from pymavlink.dialects.v20 import development as dialect

from autopilot.gcs_link.geodetic import Origin
from sim.model.pressure import pressure_hpa as water_pressure_hpa
from sim.model.vehicle import load_vehicle
from sim.wire.position_target import ACCELERATION_IGNORE, MASK_POSITION_YAW, MASK_VELOCITY

GUIDED, POSHOLD, ALT_HOLD, AUTO, MANUAL = 4, 16, 2, 3, 19


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    """One SITL for the module. Its GCS failsafe is off: these scripts send no heartbeat, but SYSID_MYGCS's
    sticks count as one (as ArduSub's), and their silence would disarm the vehicle in the tests after them
    (tests/test_failsafes.py tests the failsafe)."""
    params = tmp_path_factory.mktemp("params") / "params.parm"
    params.write_text("FS_GCS_ENABLE 0\n")
    with Sitl(autopilot_args=("--controller", "coc-paper", "--param-file", str(params))) as s:
        yield s


@pytest.fixture
def gcs(sitl):
    with ground_station(sitl.gcs_port) as c:
        yield c


def development(unknown):
    """A message of pymavlink's development dialect, received as unknown by the common one."""
    return dialect.MAVLink(None).decode(bytearray(unknown.get_msgbuf()))


def position(c: Client):
    p = c.wait("LOCAL_POSITION_NED")
    return p.x, p.y, p.z


def test_heartbeat_identifies_an_ardusub_autopilot_at_1_hz(gcs):
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.system_status in (mavlink.MAV_STATE_STANDBY, mavlink.MAV_STATE_ACTIVE)
    gcs.drain()  # heartbeats already waiting would arrive all at once
    gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    t0, heartbeats, sim_ms = time.monotonic(), 0, []
    while heartbeats < 3 and time.monotonic() < t0 + 30:
        m = gcs.recv(0.2)
        kind = m and m.get_type()
        heartbeats += kind == "HEARTBEAT" and m.get_srcComponent() == 1
        if kind == "SYSTEM_TIME":
            sim_ms.append(m.time_boot_ms)
    # 1 Hz on the wall clock, not the sim's: three periods take at least 1.5 s (a loaded machine only delays
    # them), and hold the 2 Hz SYSTEM_TIME stream's six, paced by the same wall-clock timer, however fast
    # the sim runs (its boot time, sim time, advances meanwhile at the speed-up)
    assert heartbeats == 3 and time.monotonic() - t0 > 1.5
    assert 4 <= len(sim_ms) <= 8 and sim_ms == sorted(sim_ms), sim_ms


def test_default_streams_arrive_and_no_hil_traffic(gcs):
    wanted = [
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "SYS_STATUS",
        "EXTENDED_SYS_STATE",
        "BATTERY_STATUS",
        "SCALED_PRESSURE",
        "SERVO_OUTPUT_RAW",
        "ACTUATOR_OUTPUT_STATUS",
        "GPS_GLOBAL_ORIGIN",
        "HOME_POSITION",
    ]
    deadline = time.monotonic() + 10
    while not set(wanted) <= gcs.seen and time.monotonic() < deadline:
        gcs.recv(0.2)
    assert set(wanted) <= gcs.seen
    assert not {t for t in gcs.seen if t.startswith("HIL_") or t == "ODOMETRY"}
    servo = gcs.wait("SERVO_OUTPUT_RAW")
    pwm = [getattr(servo, f"servo{i}_raw") for i in range(1, 9)]
    assert all(1100 <= p <= 1900 for p in pwm)  # the 8 thrusters in ArduSub order, µs
    # The depth sensor against the position of the same instant (the sim may run many times real time)
    depth_m, pressure_hpa = {}, {}
    deadline = time.monotonic() + 10
    while not depth_m.keys() & pressure_hpa.keys():
        assert time.monotonic() < deadline, "no SCALED_PRESSURE and LOCAL_POSITION_NED of the same instant"
        m = gcs.recv(0.2)
        if m is not None and m.get_type() == "LOCAL_POSITION_NED":
            depth_m[m.time_boot_ms] = m.z
        elif m is not None and m.get_type() == "SCALED_PRESSURE":
            pressure_hpa[m.time_boot_ms] = m.press_abs
    t = min(depth_m.keys() & pressure_hpa.keys())
    gravity_m_s2 = load_vehicle("bluerov2-heavy").gravity_m_s2  # the sim's, from the preset
    assert pressure_hpa[t] == pytest.approx(water_pressure_hpa(depth_m[t], gravity_m_s2), abs=0.01)


def test_arm_disarm_acknowledged_and_shown_in_the_heartbeat(gcs):
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, gcs.statustexts
    assert (ack.target_system, ack.target_component) == (255, mavlink.MAV_COMP_ID_MISSIONPLANNER)
    gcs.wait(
        "HEARTBEAT",
        lambda m: (
            m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and m.system_status == mavlink.MAV_STATE_ACTIVE
        ),
        3,
    )
    gcs.wait_text("Armed")
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 3)


def test_refused_and_unknown_commands_get_the_right_ack(gcs):
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 7).result == mavlink.MAV_RESULT_DENIED
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF).result == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 99).result == mavlink.MAV_RESULT_DENIED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 0, GUIDED).result == mavlink.MAV_RESULT_DENIED
    gcs.mav.mission_clear_all_send(gcs.sysid, 1, 0)
    gcs.wait("MISSION_ACK")
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO)  # AUTO without a mission: the core refuses
    assert ack.result == mavlink.MAV_RESULT_FAILED
    gcs.wait_text("no mission")
    assert gcs.heartbeat.custom_mode != AUTO


def test_modes_by_command_long_command_int_and_set_mode(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, ALT_HOLD).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == ALT_HOLD, 3)
    gcs.mav.command_int_send(gcs.sysid, 1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 1, MANUAL, 0, 0, 0, 0, 0)
    ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == MANUAL, 3)
    gcs.mav.set_mode_send(gcs.sysid, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, POSHOLD)
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == POSHOLD, 3)
    cm = development(gcs.wait("UNKNOWN_436", timeout_s=5))  # CURRENT_MODE: development dialect in pymavlink
    assert (cm.custom_mode, cm.standard_mode) == (POSHOLD, 1)  # MAV_STANDARD_MODE_POSITION_HOLD


def test_request_message_interval_and_capabilities(gcs):
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    caps = gcs.wait("AUTOPILOT_VERSION").capabilities
    for bit in (
        "MAVLINK2",
        "MISSION_INT",
        "COMMAND_INT",
        "PARAM_FLOAT",
        "SET_POSITION_TARGET_LOCAL_NED",
        "PARAM_ENCODE_C_CAST",
        "MISSION_FENCE",  # QGroundControl offers its fence editor only then
        "MISSION_RALLY",
    ):
        assert caps & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{bit}")
    assert not caps & (mavlink.MAV_PROTOCOL_CAPABILITY_FTP | mavlink.MAV_PROTOCOL_CAPABILITY_TERRAIN)
    assert (
        gcs.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == mavlink.MAV_RESULT_ACCEPTED
    )
    gcs.wait("AUTOPILOT_VERSION")
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 9999).result == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION).result == mavlink.MAV_RESULT_ACCEPTED
    home = gcs.wait("HOME_POSITION")
    origin = gcs.wait("GPS_GLOBAL_ORIGIN")
    assert (home.latitude, home.longitude) == (origin.latitude, origin.longitude)
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 435, 0).result == mavlink.MAV_RESULT_ACCEPTED
    modes = [development(gcs.wait("UNKNOWN_435")) for _ in range(8)]  # AVAILABLE_MODES, one per mode
    assert sorted((m.mode_index, m.custom_mode, m.mode_name) for m in modes) == [
        (1, 0, "STABILIZE"),
        (2, 2, "ALT_HOLD"),
        (3, 3, "AUTO"),
        (4, 4, "GUIDED"),
        (5, 7, "CIRCLE"),
        (6, 9, "SURFACE"),
        (7, 16, "POSHOLD"),
        (8, 19, "MANUAL"),
    ]


def rate_hz(c: Client, kind: str, duration_s: float = 2.0) -> float:
    c.drain()
    c.wait(kind)
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < duration_s:
        m = c.recv(0.1)
        n += m is not None and m.get_type() == kind
    return n / duration_s


def test_set_message_interval_is_per_peer(sitl, gcs):
    other = Client(sitl.api_port)
    try:
        ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 40000)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert rate_hz(gcs, "ATTITUDE") > 17  # 25 Hz asked
        assert rate_hz(other, "ATTITUDE") < 14  # the other ground station keeps the default 10 Hz
        ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, -1)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        gcs.recv(0.3)
        assert gcs.absent("ATTITUDE", duration_s=1.5)
        assert (
            gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 0).result == 0
        )
        gcs.wait("ATTITUDE", timeout_s=3)
        assert (
            gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000).result
            == mavlink.MAV_RESULT_UNSUPPORTED
        )
    finally:
        other.close()


def read_param(c: Client, name: str):
    c.mav.param_request_read_send(c.sysid, 1, name.encode(), -1)
    return c.wait("PARAM_VALUE", lambda m: m.param_id == name)


def test_parameters_list_read_set_and_refusals(gcs):
    gcs.mav.param_request_list_send(gcs.sysid, 1)
    values = {}
    first = gcs.wait("PARAM_VALUE")
    values[first.param_index] = first
    while len(values) < first.param_count:
        m = gcs.wait("PARAM_VALUE", timeout_s=3)
        values[m.param_index] = m
    names = [values[i].param_id for i in range(first.param_count)]
    for name in (
        "CTRL_TYPE",
        "LQR_Q_X",
        "LQR_R",
        "SMC_C",
        "SMC_RHO",
        "SMC_BLAYER",
        "COC_WINDOW",
        "COC_DET_LOG10",
        "THR_MAX_N",
        "FS_SIM_TMO_S",
        "FS_PILOT_TMO_S",
        "ORIGIN_LAT",
        "WP_RADIUS_M",
    ):
        assert name in names
    assert all(len(n) <= 16 for n in names)
    gcs.mav.param_request_read_send(gcs.sysid, 1, b"", 3)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_index == 3).param_id == names[3]

    gcs.mav.param_set_send(gcs.sysid, 1, b"SMC_RHO", 0.5, mavlink.MAV_PARAM_TYPE_REAL32)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_RHO").param_value == pytest.approx(0.5)
    for bad in (500.0, math.nan, math.inf):
        gcs.statustexts.clear()
        gcs.mav.param_set_send(gcs.sysid, 1, b"SMC_RHO", bad, mavlink.MAV_PARAM_TYPE_REAL32)
        assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_RHO").param_value == pytest.approx(0.5)
        gcs.wait_text("SMC_RHO")
    assert read_param(gcs, "SMC_RHO").param_value == pytest.approx(0.5)
    ctrl = read_param(gcs, "CTRL_TYPE")
    assert ctrl.param_type == mavlink.MAV_PARAM_TYPE_INT32
    gcs.mav.param_set_send(gcs.sysid, 1, b"CTRL_TYPE", 1.5, mavlink.MAV_PARAM_TYPE_INT32)  # C-cast: not whole
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "CTRL_TYPE").param_value == ctrl.param_value
    gcs.statustexts.clear()
    gcs.mav.param_set_send(gcs.sysid, 1, b"NO_SUCH_PARAM", 1, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.wait_text("NO_SUCH_PARAM")


def test_q_change_resolves_gains_without_a_thrust_jump(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, POSHOLD).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    servo = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, servo, 20000).result == 0  # 50 Hz: fine sampling
    gcs.drain()
    before = [gcs.wait("SERVO_OUTPUT_RAW") for _ in range(5)]
    gcs.statustexts.clear()
    gcs.mav.param_set_send(gcs.sysid, 1, b"LQR_Q_X", 400.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "LQR_Q_X").param_value == 400.0
    gcs.wait_text("ettings")
    after = [gcs.wait("SERVO_OUTPUT_RAW") for _ in range(20)]
    gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, servo, 0)
    pwm = [[getattr(s, f"servo{i}_raw") for i in range(1, 9)] for s in before + after]
    jumps = [max(abs(a - b) for a, b in zip(p, q, strict=True)) for p, q in itertools.pairwise(pwm)]
    assert max(jumps) < 150  # µs between samples ~0.2 s of sim time apart: a crossfade, not a step


def mission_item(
    c,
    seq,
    n,
    e,
    d,
    frame=mavlink.MAV_FRAME_LOCAL_NED,
    command=mavlink.MAV_CMD_NAV_WAYPOINT,
    hold=0.0,
    radius=0.0,
    yaw=math.nan,
):
    scale = 1e4 if frame == mavlink.MAV_FRAME_LOCAL_NED else 1e7
    return mavlink.MAVLink_mission_item_int_message(
        c.sysid, 1, seq, frame, command, 0, 1, hold, radius, 0, yaw, round(n * scale), round(e * scale), d, 0
    )


def upload(c: Client, items) -> int:
    """Upload `items` answering each request; the final MISSION_ACK type."""
    c.mav.mission_count_send(c.sysid, 1, len(items), 0)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        m = c.recv(0.2)
        if m is not None and m.get_type() == "MISSION_ACK":
            return m.type
        if m is not None and m.get_type() == "MISSION_REQUEST_INT":
            c.mav.send(items[m.seq])
    raise AssertionError("mission upload never finished")


def download(c: Client) -> list:
    c.mav.mission_request_list_send(c.sysid, 1, 0)
    count = c.wait("MISSION_COUNT").count
    items = []
    for seq in range(count):
        c.mav.mission_request_int_send(c.sysid, 1, seq, 0)
        items.append(c.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
    c.mav.mission_ack_send(c.sysid, 1, 0, 0)
    return items


def test_mission_upload_download_and_malformed_uploads(gcs):
    home = mission_item(gcs, 0, 47.0, 8.0, 0.0, mavlink.MAV_FRAME_GLOBAL)
    good = [
        home,
        mission_item(gcs, 1, 1.0, 2.0, 3.0, hold=2.0, radius=0.4),
        mission_item(gcs, 2, 47.00001, 8.00001, -2.0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT),
    ]
    assert upload(gcs, good) == mavlink.MAV_MISSION_ACCEPTED
    stored = download(gcs)
    assert len(stored) == 3
    assert (stored[1].x, stored[1].y, stored[1].z, stored[1].param1, stored[1].current) == (
        10000,
        20000,
        3.0,
        2.0,
        1,
    )
    assert stored[2].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    bad_command = [home, mission_item(gcs, 1, 1, 2, 3, command=mavlink.MAV_CMD_NAV_TAKEOFF)]
    bad_frame = [home, mission_item(gcs, 1, 1, 2, 3, frame=mavlink.MAV_FRAME_BODY_FRD)]
    bad_param = [home, mission_item(gcs, 1, 1, 2, 3, hold=math.nan)]
    bad_radius = [home, mission_item(gcs, 1, 1, 2, 3, radius=-1)]
    bad_z = [home, mission_item(gcs, 1, 1, 2, math.inf)]
    gcs.statustexts.clear()
    assert upload(gcs, bad_command) == mavlink.MAV_MISSION_UNSUPPORTED
    gcs.wait_text("Mission item 1 NAV_TAKEOFF: UNSUPPORTED")
    assert upload(gcs, bad_frame) == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert upload(gcs, bad_param) == mavlink.MAV_MISSION_INVALID_PARAM1
    assert upload(gcs, bad_radius) == mavlink.MAV_MISSION_INVALID_PARAM2
    assert upload(gcs, bad_z) == mavlink.MAV_MISSION_INVALID_PARAM7
    gcs.mav.mission_count_send(gcs.sysid, 1, 3, 0)
    gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 0)
    gcs.mav.send(mission_item(gcs, 2, 1, 2, 3))  # skips items 0 and 1
    assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert [(i.x, i.y, i.z) for i in download(gcs)] == [(i.x, i.y, i.z) for i in stored]  # unchanged

    gcs.mav.mission_request_list_send(gcs.sysid, 1, mavlink.MAV_MISSION_TYPE_FENCE)
    assert gcs.wait("MISSION_COUNT", lambda m: m.mission_type == mavlink.MAV_MISSION_TYPE_FENCE).count == 0
    gcs.mav.mission_request_list_send(gcs.sysid, 1, mavlink.MAV_MISSION_TYPE_RALLY)
    assert gcs.wait("MISSION_COUNT", lambda m: m.mission_type == mavlink.MAV_MISSION_TYPE_RALLY).count == 0


def test_partial_upload_times_out_and_keeps_the_mission(gcs):
    home = mission_item(gcs, 0, 47.0, 8.0, 0.0, mavlink.MAV_FRAME_GLOBAL)
    assert upload(gcs, [home, mission_item(gcs, 1, 4, 4, 4)]) == mavlink.MAV_MISSION_ACCEPTED
    gcs.mav.mission_count_send(gcs.sysid, 1, 5, 0)
    gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 0)
    gcs.mav.send(home)
    gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 1)
    ack = gcs.wait("MISSION_ACK", timeout_s=15)  # we stop answering: re-requests, then a cancel
    assert ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert [(i.x, i.z) for i in download(gcs)][1] == (40000, 4.0)


def test_auto_flies_the_mission_and_reports_reached(gcs):
    x, y, z = position(gcs)
    home = mission_item(gcs, 0, 47.0, 8.0, 0.0, mavlink.MAV_FRAME_GLOBAL)
    wps = [home, mission_item(gcs, 1, x + 1.0, y, z, radius=0.5), mission_item(gcs, 2, x + 1.0, y + 1.0, z)]
    assert upload(gcs, wps) == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.command(mavlink.MAV_CMD_MISSION_START).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == AUTO, 3)
    gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 1, 60)
    gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2, 10)
    gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 2, 60)
    gcs.mav.mission_clear_all_send(gcs.sysid, 1, 0)
    assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_DENIED  # not while flying it


def still_position(c: Client, near=None):
    """Where the vehicle is once it holds still (and, given `near`, within 0.1 m of it): offset setpoints
    add to the autopilot's own position, which must not move meanwhile."""

    def still(m):
        there = near is None or math.dist((m.x, m.y, m.z), near) < 0.1
        return there and math.hypot(m.vx, m.vy, m.vz) < 0.02

    c.wait("LOCAL_POSITION_NED", still, 60)
    c.drain()
    return position(c)


def test_guided_position_and_velocity_setpoints(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    x, y, z = still_position(gcs)
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, MASK_POSITION_YAW, 1, -1, 0.5, *[0] * 6, 0.3, 0
    )
    target = (x + 1.0, y - 1.0, z + 0.5)
    t = gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: math.dist((m.x, m.y, m.z), target) < 0.05, 3)
    assert t.yaw == pytest.approx(0.3)
    gcs.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), target) < 0.3, 60)
    gcs.mav.set_position_target_local_ned_send(
        0,
        gcs.sysid,
        1,
        mavlink.MAV_FRAME_LOCAL_NED,
        MASK_VELOCITY,
        0,
        0,
        0,
        0.0,
        0.0,
        0.5,
        0,
        0,
        0,
        0,
        0,
    )  # sink at 0.5 m/s
    gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: m.z > target[2] + 0.5, 10)
    gcs.statustexts.clear()
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW & ~ACCELERATION_IGNORE,
        9, 9, 9, 0, 0, 0, 1, 1, 1, 0, 0,
    )  # acceleration: refused
    gcs.wait_text("acceleration")
    gcs.statustexts.clear()
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, math.nan, *[0] * 10
    )
    gcs.wait_text("not finite")
    assert gcs.wait("POSITION_TARGET_LOCAL_NED").x < 8  # neither moved the target to 9 or nan


def forward_push_us(c: Client, x: int, sends: int = 1) -> int:
    """MANUAL_CONTROL forward stick x (`sends` times) from the client's system id; the largest horizontal
    thruster offset from 1500 µs in the next SERVO_OUTPUT_RAW."""
    for _ in range(sends):
        c.mav.manual_control_send(c.sysid, x, 0, 500, 0, 0)
    s = c.wait("SERVO_OUTPUT_RAW")
    return max(abs(getattr(s, f"servo{i}_raw") - 1500) for i in range(1, 5))


def push_until(c: Client, x: int, pushed: bool, timeout_s: float = 5.0) -> None:
    """Forward stick x until the horizontal thrusters are pushed (at least 100 µs off neutral) or not."""
    deadline = time.monotonic() + timeout_s
    while (forward_push_us(c, x) >= 100) != pushed:
        assert time.monotonic() < deadline, f"stick {x} from {c.mav.srcSystem}: never pushed={pushed}"


def test_manual_control_drives_the_thrusters_in_manual(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, MANUAL).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    push_until(gcs, 800, pushed=True)  # full forward reaches the horizontal thrusters
    gcs.statustexts.clear()
    gcs.mav.manual_control_send(gcs.sysid, 5000, 0, 500, 0, 0)  # out of range: refused
    gcs.wait_text("Pilot input refused")


def target(c: Client) -> tuple[float, float, float]:
    t = c.wait("POSITION_TARGET_LOCAL_NED")
    return t.x, t.y, t.z


def ignored_from(c: Client, stranger: int, my_gcs: int) -> None:
    """c's full forward stick from system `stranger` never reaches the thrusters (12 SERVO_OUTPUT_RAW, three
    MANUAL_CONTROL before each), and why is told at most once a second, not per message."""
    c.mav.srcSystem = my_gcs
    push_until(c, 0, pushed=False)  # neutral from the permitted ground station first
    c.mav.srcSystem = stranger
    c.statustexts.clear()
    start_s = time.monotonic()
    assert max(forward_push_us(c, 800, sends=3) for _ in range(12)) < 100
    told = [t for t in c.statustexts if t == f"Pilot input from {stranger} ignored: SYSID_MYGCS {my_gcs}"]
    assert 1 <= len(told) <= time.monotonic() - start_s + 1 < 36


def test_manual_control_steers_only_from_sysid_mygcs(gcs):
    """ArduSub's GCS_MAVLINK_Sub::handle_message takes MANUAL_CONTROL only from system SYSID_MYGCS (default
    255): a stranger's stick (254) is ignored in MANUAL and POSHOLD, 255's drives; SYSID_MYGCS 254 moves the
    permission to 254."""
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, MANUAL).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    try:
        ignored_from(gcs, 254, 255)
        gcs.mav.srcSystem = 255
        push_until(gcs, 800, pushed=True)  # the same stick from 255 drives
        assert gcs.set_param("SYSID_MYGCS", 254).param_value == 254
        ignored_from(gcs, 255, 254)
        gcs.mav.srcSystem = 254
        push_until(gcs, 800, pushed=True)
        push_until(gcs, 0, pushed=False)
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, POSHOLD).result == 0
        held = target(gcs)
        gcs.mav.srcSystem = 255
        for _ in range(10):  # 2 s of a stranger's full forward stick: the held target stays
            forward_push_us(gcs, 1000, sends=3)
        assert target(gcs) == held
        gcs.mav.srcSystem = 254
        deadline = time.monotonic() + 5
        while math.dist(target(gcs)[:2], held[:2]) < 0.1:  # SYSID_MYGCS's stick moves it (along the heading)
            assert time.monotonic() < deadline, "the stick of SYSID_MYGCS did not move the POSHOLD target"
            forward_push_us(gcs, 1000)
        forward_push_us(gcs, 0)
    finally:
        gcs.mav.srcSystem = 255
        assert gcs.set_param("SYSID_MYGCS", 255).param_value == 255


def test_px4_identity_takes_manual_control_from_any_system():
    """PX4 (mavlink_receiver's MANUAL_CONTROL handler) takes the sticks from any system: MAVSDK's default
    system id 245 drives the thrusters in MANUAL, and so does 254."""
    with Sitl(autopilot_args=("--identity", "px4")) as s:
        c = Client(s.gcs_port, source_system=245)
        try:
            c.wait("LOCAL_POSITION_NED", timeout_s=30)
            assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 1).result == 0  # PX4's main mode MANUAL
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
            push_until(c, 800, pushed=True)
            push_until(c, 0, pushed=False)
            c.mav.srcSystem = 254
            push_until(c, 800, pushed=True)
            assert not [t for t in c.statustexts if "ignored" in t]
        finally:
            c.close()


def test_timesync_ping_ftp_nak(gcs):
    gcs.mav.timesync_send(0, 123456789)
    assert gcs.wait("TIMESYNC", lambda m: m.ts1 == 123456789).tc1 > 0
    gcs.mav.ping_send(42, 7, 0, 0)
    ping = gcs.wait("PING", lambda m: m.seq == 7)
    assert (ping.time_usec, ping.target_system) == (42, 255)
    request = list(struct.pack("<HBBBBBBI", 11, 0, 4, 16, 0, 0, 0, 0) + b"@PARAM/param.pck")  # OpenFileRO
    request += [0] * (251 - len(request))
    gcs.mav.file_transfer_protocol_send(0, gcs.sysid, 1, request)
    nak = gcs.wait("FILE_TRANSFER_PROTOCOL").payload
    assert (nak[0] | nak[1] << 8, nak[3], nak[5], nak[12]) == (12, 129, 4, 10)


def test_garbage_and_nonsense_never_hurt(sitl, gcs):
    autopilot = next(iter(gcs.conn.clients))  # where the autopilot writes from
    unknown_id = bytearray(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mavlink.MAVLink(None)))
    unknown_id[7] = 194  # an id the dialect lacks: pymavlink cannot check its CRC, and calls it id 0
    junk_sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for junk in (b"", b"\xfd" * 300, bytes(range(256)), b"\xfe\x09" + b"\x00" * 20, bytes(unknown_id)):
        junk_sender.sendto(junk, autopilot)
    gcs.mav.command_long_send(
        gcs.sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, math.nan, math.inf, 0, 0, 0, 0, 0
    )
    assert gcs.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_DENIED
    gcs.mav.command_long_send(
        gcs.sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, math.nan, 1e30, 0, 0, 0, 0, 0
    )
    assert gcs.wait("COMMAND_ACK").result == mavlink.MAV_RESULT_UNSUPPORTED
    gcs.mav.command_long_send(gcs.sysid, 1, mavlink.MAV_CMD_MISSION_START, 0, math.inf, 0, 0, 0, 0, 0, 0)
    assert gcs.wait("COMMAND_ACK").result != mavlink.MAV_RESULT_ACCEPTED
    gcs.statustexts.clear()
    gcs.mav.param_request_read_send(gcs.sysid, 1, b"", 9999)
    gcs.wait_text("unknown")
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
    assert sitl.autopilot.poll() is None
    # Junk makes no ground station: two heartbeat rounds later, nothing has come back to its sender.
    gcs.wait("HEARTBEAT")
    gcs.wait("HEARTBEAT")
    junk_sender.setblocking(False)
    with pytest.raises(BlockingIOError):
        junk_sender.recvfrom(2048)
    junk_sender.close()


def test_global_and_body_frame_setpoints(gcs):
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.drain()
    x, y, z = position(gcs)
    lat, lon, _ = Origin(47.0, 8.0, 0.0).to_geodetic([x + 1.0, y - 0.5, z])  # the ORIGIN_* defaults
    gcs.mav.set_position_target_global_int_send(
        0,
        gcs.sysid,
        1,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        0xDF8,
        round(lat * 1e7),
        round(lon * 1e7),
        -z,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    t = gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: abs(m.x - (x + 1.0)) < 0.05, 3)
    assert (t.y, t.z) == (pytest.approx(y - 0.5, abs=0.05), pytest.approx(z, abs=0.01))

    x, y, z = still_position(gcs, near=(t.x, t.y, t.z))
    heading = gcs.wait("ATTITUDE").yaw
    gcs.mav.set_position_target_local_ned_send(
        0, gcs.sysid, 1, mavlink.MAV_FRAME_BODY_OFFSET_NED, MASK_POSITION_YAW, 2.0, *[0] * 8, 0.0, 0
    )  # 2 m ahead, same heading
    t = gcs.wait(
        "POSITION_TARGET_LOCAL_NED",
        lambda m: (
            abs(m.yaw - heading) < 0.1
            and math.dist((m.x, m.y), (x + 2 * math.cos(heading), y + 2 * math.sin(heading))) < 0.2
        ),
        3,
    )
    assert t.z == pytest.approx(z, abs=0.2)


def test_mission_set_current(gcs):
    home = mission_item(gcs, 0, 47.0, 8.0, 0.0, mavlink.MAV_FRAME_GLOBAL)
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, POSHOLD)
    assert upload(gcs, [home, *(mission_item(gcs, i, i, 0, 5) for i in (1, 2, 3))]) == 0
    gcs.mav.mission_set_current_send(gcs.sysid, 1, 2)
    assert gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2, 3).total == 4
    gcs.statustexts.clear()
    gcs.mav.mission_set_current_send(gcs.sysid, 1, 9)
    gcs.wait_text("out of range")
    assert gcs.wait("MISSION_CURRENT").seq == 2
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 3).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("MISSION_CURRENT", lambda m: m.seq == 3, 3)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 7).result == mavlink.MAV_RESULT_DENIED


def test_standard_modes_and_message_interval_queries(gcs):
    alt_hold = 4  # MAV_STANDARD_MODE_ALTITUDE_HOLD: depth hold
    assert gcs.command(mavlink.MAV_CMD_DO_SET_STANDARD_MODE, alt_hold).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == ALT_HOLD, 3)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_STANDARD_MODE, 8).result == mavlink.MAV_RESULT_DENIED  # TAKEOFF
    ack = gcs.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    interval = gcs.wait(
        "MESSAGE_INTERVAL", lambda m: m.message_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    )
    assert interval.interval_us == 100000  # the default 10 Hz


def test_pilot_input_lost_sticks_go_neutral(gcs):
    gcs.mav.param_set_send(gcs.sysid, 1, b"FS_PILOT_TMO_S", 0.5, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.wait("PARAM_VALUE", lambda m: m.param_id == "FS_PILOT_TMO_S")
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, MANUAL).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.mav.manual_control_send(gcs.sysid, 0, 0, 500, 900, 0)  # yaw right, then silence
    gcs.wait_text("Lost manual control", 5)
    gcs.drain()
    s = gcs.wait("SERVO_OUTPUT_RAW")
    assert all(
        abs(getattr(s, f"servo{i}_raw") - 1500) <= 30 for i in range(1, 9)
    )  # MANUAL, neutral: no thrust


def test_sim_loss_is_a_critical_failsafe():
    with Sitl() as sitl:
        c = Client(sitl.gcs_port)
        try:
            c.wait("LOCAL_POSITION_NED")
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
            sitl.sim.kill()
            c.wait(
                "HEARTBEAT",
                lambda m: m.get_srcComponent() == 1 and m.system_status == mavlink.MAV_STATE_CRITICAL,
                10,
            )
            c.wait_text("Failsafe")
            assert (
                c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
            )  # armed
            c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_FAILED
        finally:
            c.close()


def test_system_id_is_settable_and_other_systems_are_not_answered():
    with Sitl(autopilot_args=("--sysid", "7")) as sitl:
        c = Client(sitl.gcs_port)
        try:
            assert (c.sysid, c.heartbeat.get_srcComponent()) == (7, 1)
            c.mav.command_long_send(3, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
            assert c.absent("COMMAND_ACK", duration_s=1.5)  # addressed to system 3: not us
            assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148).result == mavlink.MAV_RESULT_ACCEPTED
        finally:
            c.close()
