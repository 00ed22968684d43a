"""The limits on the wire, as a new user or a hostile script meets them: a real SITL (sim and autopilot), a
pymavlink ground station. Far, shallow and deep setpoints are refused with a STATUSTEXT naming the limit and
the target stays; vx = 3e38 is clamped to WPNAV_SPEED and telemetry goes on; a mission item 1,000 km away gets
MISSION_ACK INVALID_PARAM5_X and the stored mission stays; the limit parameters are ordinary parameters. A
yaw-rate setpoint turns the target for the 3 s a velocity setpoint lasts, clamped to 90°/s, and one streamed
in the body frame with a forward speed flies the vehicle round (MAVSDK's "fly a circle")."""

import itertools
import math

import pytest
from gcs_support import Client, Sitl, armed_in_guided, mavlink

from sim.wire.position_target import MASK_POSITION_YAW, MASK_VELOCITY, YAW_IGNORE, YAW_RATE_IGNORE

MASK_VELOCITY_YAW_RATE = MASK_VELOCITY & ~YAW_RATE_IGNORE  # a velocity and a yaw rate, no heading


@pytest.fixture(scope="module")
def gcs():
    with Sitl(autopilot_args=("--controller", "lqr")) as sitl:
        c = armed_in_guided(sitl.gcs_port)
        try:
            yield c
        finally:
            c.close()


def setpoint(
    c: Client, mask: int, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw_rate=0.0,
    frame=mavlink.MAV_FRAME_LOCAL_NED,
) -> None:  # fmt: skip
    c.statustexts.clear()
    c.mav.set_position_target_local_ned_send(
        0, c.sysid, 1, frame, mask, x, y, z, vx, vy, vz, 0, 0, 0, 0, yaw_rate
    )


def target(c: Client) -> tuple[float, float, float]:
    m = c.wait("POSITION_TARGET_LOCAL_NED")
    return m.x, m.y, m.z


@pytest.mark.parametrize(
    ("pos", "limit"),
    [
        ((1e30, 0.0, 10.0), "FENCE_RADIUS"),
        ((0.0, 0.0, -5.0), "SURFACE_DEPTH"),
        ((0.0, 0.0, 1e4), "FENCE_ALT_MIN"),
    ],
)
def test_a_setpoint_outside_the_limits_is_refused_and_the_target_stays(gcs, pos, limit):
    before = target(gcs)
    setpoint(gcs, MASK_POSITION_YAW, *pos)
    assert limit in gcs.wait_text("Target refused")
    assert math.dist(target(gcs), before) < 1e-3


def test_an_extreme_velocity_is_clamped_and_telemetry_goes_on(gcs):
    """vx = 3e38 moves the target at WPNAV_SPEED (100 cm/s) for the 3 s of sim time a velocity setpoint lasts:
    3 m, read on the vehicle's clock whatever the speed-up."""
    before = gcs.wait("POSITION_TARGET_LOCAL_NED")
    start = before.x, before.y, before.z
    setpoint(gcs, MASK_VELOCITY, vx=3e38)
    later_ms = before.time_boot_ms + 5000
    later = gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: m.time_boot_ms > later_ms, 30)
    assert (later.x - start[0], later.y - start[1]) == pytest.approx((3.0, 0.0), abs=0.05)
    setpoint(gcs, MASK_POSITION_YAW, *start)  # back
    gcs.wait("LOCAL_POSITION_NED")
    gcs.wait("POSITION_TARGET_LOCAL_NED", lambda m: math.dist((m.x, m.y, m.z), start) < 1e-3, 5)


def test_a_mission_item_1000_km_away_is_refused_with_its_code(gcs):
    gcs.statustexts.clear()
    gcs.mav.mission_count_send(gcs.sysid, 1, 2, 0)
    gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 0)
    home = mavlink.MAVLink_mission_item_int_message(
        gcs.sysid, 1, 0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0
    )
    gcs.mav.send(home)
    gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 1)
    far = mavlink.MAVLink_mission_item_int_message(  # 9° north of the origin (47°, 8°), 10 m deep
        gcs.sysid, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0,
        0, 0, 56 * 10**7, 8 * 10**7, -10.0, 0,
    )
    gcs.mav.send(far)
    assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_PARAM5_X
    assert "FENCE_RADIUS" in gcs.wait_text("Mission item 1")
    gcs.mav.mission_request_list_send(gcs.sysid, 1, 0)
    assert gcs.wait("MISSION_COUNT").count == 1  # the home item alone: nothing stored


def test_the_limits_are_parameters(gcs):
    assert gcs.set_param("FENCE_RADIUS", 40.0).param_value == 40.0
    setpoint(gcs, MASK_POSITION_YAW, 0.0, 45.0, 10.0)
    assert "FENCE_RADIUS 40 m" in gcs.wait_text("Target refused")
    assert gcs.set_param("FENCE_ALT_MIN", 5.0).param_value == -300.0  # > 0: refused


def target_yaws(c: Client, mask: int, yaw_rate: float) -> tuple[float, float]:
    """The target's heading before a yaw-rate setpoint (its yaw field 0) and 5 s of sim time after [rad]."""
    before = c.wait("POSITION_TARGET_LOCAL_NED")
    setpoint(c, mask, yaw_rate=yaw_rate)
    later_ms = before.time_boot_ms + 5000
    later = c.wait("POSITION_TARGET_LOCAL_NED", lambda m: m.time_boot_ms > later_ms, 30)
    return before.yaw, later.yaw


def target_turn(c: Client, mask: int, yaw_rate: float) -> float:
    """How far a yaw-rate setpoint turned the target [rad, wrapped]."""
    before, after = target_yaws(c, mask, yaw_rate)
    return math.remainder(after - before, math.tau)


def test_a_yaw_rate_turns_the_target_for_three_seconds_within_its_bound(gcs):
    """ArduSub's case "yaw rate only" (`guided_set_yaw_state`): 0.4 rad/s for the 3 s of a velocity setpoint
    turns the target 1.2 rad; 100 rad/s is clamped to 90°/s (3 s: 270°, i.e. -90° wrapped); with a heading
    given too (0 here), the target turns to it and stays."""
    assert target_turn(gcs, MASK_VELOCITY_YAW_RATE, 0.4) == pytest.approx(1.2, abs=0.03)
    assert target_turn(gcs, MASK_VELOCITY_YAW_RATE, 100.0) == pytest.approx(-math.pi / 2, abs=0.03)
    assert target_yaws(gcs, MASK_VELOCITY_YAW_RATE & ~YAW_IGNORE, 0.4)[1] == pytest.approx(0.0, abs=1e-6)
    setpoint(gcs, MASK_VELOCITY_YAW_RATE, yaw_rate=math.inf)
    assert "not finite" in gcs.wait_text("Setpoint refused")


@pytest.fixture(scope="module")
def paced_gcs():
    """A ground station on a SITL at a bounded speed-up: a stream sent once per telemetry message (wall time)
    must come more often than the 3 s of sim time a velocity setpoint lasts."""
    with Sitl(speedup="8", autopilot_args=("--controller", "lqr")) as sitl:
        c = armed_in_guided(sitl.gcs_port)
        try:
            yield c
        finally:
            c.close()


def test_a_body_velocity_with_a_yaw_rate_flies_round(paced_gcs):
    """Forward 0.3 m/s and 0.3 rad/s in BODY_NED, streamed once per attitude report for 15 s of sim time, as
    MAVSDK's `set_velocity_body` streams it: the vehicle turns more than 2.5 rad, and its track (the chords
    between points 0.3 m apart) with it."""
    gcs = paced_gcs
    start = gcs.wait("ATTITUDE")
    first = gcs.wait("LOCAL_POSITION_NED")
    turned, last_yaw, track = 0.0, start.yaw, [(first.x, first.y)]
    while True:
        setpoint(gcs, MASK_VELOCITY_YAW_RATE, vx=0.3, yaw_rate=0.3, frame=mavlink.MAV_FRAME_BODY_NED)
        m = gcs.wait("ATTITUDE")
        turned += math.remainder(m.yaw - last_yaw, math.tau)
        last_yaw = m.yaw
        p = gcs.wait("LOCAL_POSITION_NED")
        if math.dist((p.x, p.y), track[-1]) >= 0.3:
            track.append((p.x, p.y))
        if m.time_boot_ms - start.time_boot_ms > 15_000:
            break
    assert turned > 2.5
    chords = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in itertools.pairwise(track)]
    track_turned = sum(math.remainder(b - a, math.tau) for a, b in itertools.pairwise(chords))
    assert track_turned > 1.5, track  # the track turned, not only the hull
    setpoint(gcs, MASK_POSITION_YAW, first.x, first.y, first.z)  # back
