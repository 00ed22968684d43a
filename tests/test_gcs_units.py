"""The ground-station link's pure parts: identities, PWM mapping, geodesy, setpoint and joystick decoding,
mission items. No sockets: the end-to-end behaviour is in the other test_gcs_* files."""

import math

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link import setpoints
from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission_plan import Plan, compile_plan
from sim.model.thrusters import thrust_to_pwm as pwm_us
from sim.model.vehicle import load_vehicle
from sim.wire.identity import IDENTITIES
from sim.wire.mission_items import Item
from sim.wire.names import Mode
from sim.wire.position_target import (
    ACCELERATION_IGNORE,
    MASK_POSITION_YAW,
    MASK_VELOCITY,
    YAW_IGNORE,
    YAW_RATE_IGNORE,
)

ARDUSUB, PX4 = IDENTITIES["ardusub"], IDENTITIES["px4"]


def test_ardusub_mode_numbers_and_c_cast_ints():
    assert {m: ARDUSUB.custom_mode(m) for m in Mode} == {
        Mode.STABILIZE: 0,
        Mode.DEPTH_HOLD: 2,
        Mode.AUTO: 3,
        Mode.GUIDED: 4,
        Mode.CIRCLE: 7,
        Mode.SURFACE: 9,
        Mode.POSITION_HOLD: 16,
        Mode.MANUAL: 19,
    }
    assert ARDUSUB.mode_from_command(4, math.nan) is Mode.GUIDED
    assert ARDUSUB.mode_from_command(4.5, 0) is None and ARDUSUB.mode_from_command(1, 0) is None  # ACRO
    assert ARDUSUB.encode_int(2) == 2.0 and ARDUSUB.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def test_px4_custom_modes_offboard_hold_and_bytewise_ints():
    assert PX4.custom_mode(Mode.GUIDED) == 6 << 16  # OFFBOARD: what MAVSDK waits to see
    assert PX4.mode_from_command(6, 0) is Mode.GUIDED
    assert PX4.mode_from_command(4, 3) is Mode.POSITION_HOLD  # AUTO.LOITER, MAVSDK's hold
    assert PX4.mode_from_command(4, 4) is Mode.AUTO and PX4.mode_from_command(4, 5) is None
    assert PX4.decode_int(PX4.encode_int(12)) == 12 and PX4.encode_int(12) != 12.0


def test_pwm_from_the_esc_table_or_linear_over_the_rating():
    rov = load_vehicle("bluerov2-heavy").thrusters
    pwm = pwm_us(rov, np.array([0.0, rov.max_thrust_n[0], rov.min_thrust_n[0], 1.0, -1.0, 0, 0, 0]))
    assert pwm[0] == 1500 and pwm[1] == pytest.approx(1900, abs=5) and pwm[2] == pytest.approx(1100, abs=5)
    assert 1500 + rov.deadband_us <= pwm[3] and pwm[4] <= 1500 - rov.deadband_us  # out of the deadband
    auv = load_vehicle("paper-auv").thrusters
    r = auv.rating_n[0]
    assert (
        list(pwm_us(auv, np.array([0, r, -r, r / 2, 3 * r, 0, 0, 0])))
        == [1500, 1900, 1100, 1700, 1900] + [1500] * 3
    )


def test_geodetic_round_trip():
    origin = Origin(47.0, 8.0, 0.0)
    pos = np.array([120.0, -45.5, 12.25])
    lat, lon, alt = origin.to_geodetic(pos)
    assert alt == -12.25 and lat > 47.0 and lon < 8.0
    assert origin.to_ned(lat, lon, alt) == pytest.approx(pos, abs=1e-6)
    assert (lat - 47.0) * 111_200 == pytest.approx(120.0, rel=0.01)  # about 111 km per degree


@pytest.mark.parametrize(
    "origin", [Origin(47.0, 8.0, 0.0), Origin(-71.5, 179.9, -250.0), Origin(0.0, 0.0, 0.0)]
)
def test_geodetic_north_and_east_are_pymap3d_within_a_centimetre_at_a_kilometre(origin):
    """pymap3d is the oracle: its WGS-84 tangent plane (geodetic2ned) gives north and east; down is the
    altitude below the origin's by definition (ArduPilot's, the sim's flat world), not the tangent plane's."""
    for bearing in np.radians(np.arange(0, 360, 22.5)):
        ned = np.array([1000.0 * math.cos(bearing), 1000.0 * math.sin(bearing), 30.0])
        lat, lon, alt = origin.to_geodetic(ned)
        north, east, _ = pymap3d.geodetic2ned(lat, lon, alt, origin.lat_deg, origin.lon_deg, origin.alt_m)
        assert math.hypot(north - ned[0], east - ned[1]) < 0.01
        assert alt == origin.alt_m - 30.0
        assert origin.to_ned(lat, lon, alt) == pytest.approx(ned, abs=1e-3)
        # and the other way: a point pymap3d places 1 km away
        p_lat, p_lon, p_alt = pymap3d.ned2geodetic(*ned, origin.lat_deg, origin.lon_deg, origin.alt_m)
        assert np.abs(origin.to_ned(p_lat, p_lon, p_alt)[:2] - ned[:2]).max() < 0.01


def local(frame=mavlink.MAV_FRAME_LOCAL_NED, mask=MASK_POSITION_YAW, pos=(1.0, 2.0, 3.0), vel=(0.0, 0.0, 0.0),
          yaw=0.5, acc=(0.0, 0.0, 0.0)):
    return mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, 0
    )


def test_setpoint_frames_follow_ardusub():
    x12 = np.zeros(12)
    x12[:3], x12[5] = (10.0, 20.0, 5.0), math.pi / 2  # heading east
    c = setpoints.from_local_ned(local(), x12)
    assert list(c.pos_ned_m) == [1, 2, 3] and c.yaw_rad == 0.5 and c.vel_ned_m_s is None
    c = setpoints.from_local_ned(local(mavlink.MAV_FRAME_LOCAL_OFFSET_NED), x12)
    assert list(c.pos_ned_m) == [11, 22, 8] and c.yaw_rad == 0.5
    c = setpoints.from_local_ned(local(mavlink.MAV_FRAME_BODY_OFFSET_NED, pos=(1.0, 0, 0)), x12)
    assert c.pos_ned_m == pytest.approx([10, 21, 5]) and c.yaw_rad == pytest.approx(0.5 + math.pi / 2)
    c = setpoints.from_local_ned(local(mask=MASK_VELOCITY, vel=(0.1, 0, 0)), x12)  # velocity, yaw ignored
    assert c.pos_ned_m is None and list(c.vel_ned_m_s) == [0.1, 0, 0] and c.yaw_rad is None


@pytest.mark.parametrize(
    "msg, why",
    [
        (local(frame=mavlink.MAV_FRAME_LOCAL_ENU), "frame"),
        (local(mask=MASK_POSITION_YAW & ~mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE), "acceleration"),
        (local(mask=MASK_POSITION_YAW & ~ACCELERATION_IGNORE), "acceleration without velocity"),
        (local(mask=MASK_VELOCITY & ~ACCELERATION_IGNORE, acc=(0, math.nan, 0)), "not finite"),
        (local(mask=MASK_POSITION_YAW | mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE), "all three axes"),
        (local(mask=0xFFF), "neither"),
        (local(pos=(math.nan, 0, 0)), "not finite"),
        (local(yaw=math.inf), "not finite"),
    ],
)
def test_setpoints_refused_with_a_reason(msg, why):
    assert why in setpoints.from_local_ned(msg, np.zeros(12))


def test_an_acceleration_is_taken_with_a_velocity_as_ardusub_does():
    """Guided_VelAccel and Guided_PosVelAccel (ArduSub's GuidedPosVelAccel case sends position, velocity 0 and
    an acceleration): the position or the velocity is followed, the acceleration unused."""
    velocity_and_acceleration = MASK_VELOCITY & ~ACCELERATION_IGNORE
    msg = local(mask=velocity_and_acceleration, vel=(0.2, 0, 0), acc=(1, 1, 0))
    c = setpoints.from_local_ned(msg, np.zeros(12))
    assert c.pos_ned_m is None and list(c.vel_ned_m_s) == [0.2, 0, 0]
    everything = YAW_IGNORE | YAW_RATE_IGNORE
    c = setpoints.from_local_ned(local(mask=everything, acc=(0.2, 0, 0)), np.zeros(12))
    assert list(c.pos_ned_m) == [1, 2, 3] and c.vel_ned_m_s is None and c.yaw_rad is None


def test_global_setpoint_relative_altitude_is_minus_depth():
    origin = Origin(47.0, 8.0, 0.0)
    lat, lon, _ = origin.to_geodetic(np.array([3.0, 4.0, 0.0]))
    msg = mavlink.MAVLink_set_position_target_global_int_message(
        0,
        1,
        1,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        0xDF8,
        round(lat * 1e7),
        round(lon * 1e7),
        -6.0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    assert setpoints.from_global_int(msg, origin).pos_ned_m == pytest.approx([3, 4, 6], abs=0.02)


def test_joystick_scaling_is_ardusubs():
    def sticks(x, y, z, r):
        return setpoints.pilot_sticks(mavlink.MAVLink_manual_control_message(1, x, y, z, r, 0))

    assert sticks(0, 0, 500, 0) == (0, 0, 0, 0)
    assert sticks(1000, -1000, 1000, 500) == (1, -1, -1, 0.5)  # z 1000: full up, i.e. -1 down
    assert sticks(0, 0, 0, 0)[2] == 1  # z 0: full down
    assert sticks(32767, 32767, 32767, 32767) == (0, 0, 0, 0)  # unused axes are neutral
    assert "out of range" in sticks(1001, 0, 500, 0) and "out of range" in sticks(0, 0, -1, 0)


def item(**changes):
    fields = dict(
        frame=mavlink.MAV_FRAME_LOCAL_NED,
        command=mavlink.MAV_CMD_NAV_WAYPOINT,
        param1=1.0,
        param2=0.5,
        param3=0.0,
        param4=math.nan,
        x=25000,
        y=-10000,
        z=4.0,
    )
    return Item(**{**fields, **changes})


SURFACE_M = 0.127  # SURFACE_DEPTH -12.7 cm: where "at the surface" goes


def waypoint(it: Item, origin: Origin):
    plan = compile_plan([it], origin, np.zeros(3), np.zeros(3), 10.0, SURFACE_M)
    assert isinstance(plan, Plan), plan
    return plan.waypoints[0]


def test_mission_items_checked_and_converted():
    origin = Origin(47.0, 8.0, -1.0)
    wp = waypoint(item(), origin)
    assert (
        list(wp.pos_ned_m) == [2.5, -1.0, 4.0]
        and math.isnan(wp.yaw_rad)
        and (wp.hold_s, wp.acceptance_radius_m) == (1.0, 0.5)
    )
    absolute = item(frame=mavlink.MAV_FRAME_GLOBAL_INT, x=470000000, y=80000000, z=-11.0, param4=90.0)
    assert absolute.check() == 0
    assert waypoint(absolute, origin).pos_ned_m == pytest.approx([0, 0, 10], abs=1e-6)  # ECEF rounds at 1 nm
    assert waypoint(absolute, origin).yaw_rad == pytest.approx(math.pi / 2)
    assert item(command=mavlink.MAV_CMD_NAV_TAKEOFF).check() == mavlink.MAV_MISSION_UNSUPPORTED
    assert item(frame=mavlink.MAV_FRAME_LOCAL_ENU).check() == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    assert item(param1=-1.0).check() == mavlink.MAV_MISSION_INVALID_PARAM1
    assert item(param4=math.inf).check() == mavlink.MAV_MISSION_INVALID_PARAM4
    assert item(frame=mavlink.MAV_FRAME_GLOBAL, x=910000000).check() == mavlink.MAV_MISSION_INVALID_PARAM5_X
    assert item(z=math.nan).check() == mavlink.MAV_MISSION_INVALID_PARAM7


def test_mission_plan_compiles_ardusub_items():
    """Each item as ArduSub flies it (autopilot/gcs_link/mission_plan.py), keeping each item's index."""
    origin, home, here = Origin(47.0, 8.0, 0.0), np.array([1.0, 2.0, 0.0]), np.array([0.0, 0.0, 5.0])
    C = mavlink
    items = [
        item(param1=0.0),  # 0: waypoint at (2.5, -1, 4)
        item(command=C.MAV_CMD_DO_CHANGE_SPEED, frame=2, param1=1, param2=0.7, x=0, y=0, z=0),  # 1
        item(command=C.MAV_CMD_CONDITION_YAW, frame=2, param1=90, param3=1, param4=0, x=0, y=0, z=0),  # 2
        item(command=C.MAV_CMD_NAV_LOITER_TIME, param1=3.0),  # 3
        item(command=C.MAV_CMD_NAV_LOITER_TURNS, param1=1.0, param3=2.0, x=0, y=0),  # 4: 9 points round 0, 0
        item(command=C.MAV_CMD_DO_JUMP, frame=2, param1=3, param2=1, x=0, y=0, z=0),  # 5: items 3-4 once more
        item(command=C.MAV_CMD_NAV_LAND, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, x=0, y=0),  # 6: surface here
        item(command=C.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=2, x=0, y=0, z=0),  # 7: home at the surface
        item(command=C.MAV_CMD_NAV_LOITER_UNLIM),  # 8
    ]
    plan = compile_plan(items, origin, home, here, 10.0, SURFACE_M)
    assert isinstance(plan, Plan)
    wps, of = plan.waypoints, plan.item_of
    assert of == [0, 3, *[4] * 9, 3, *[4] * 9, 6, 7, 8]
    assert wps[0].speed_m_s == 0.7 and wps[0].yaw_rad == pytest.approx(math.pi / 2)
    assert wps[1].hold_s == 3.0 and wps[-1].hold_s == math.inf
    assert all(np.hypot(*w.pos_ned_m[:2]) == pytest.approx(2.0) for w in wps[2:11])
    assert list(wps[-3].pos_ned_m) == pytest.approx([*wps[-4].pos_ned_m[:2], SURFACE_M])  # NAV_LAND: surface
    assert list(wps[-2].pos_ned_m) == [1.0, 2.0, SURFACE_M]  # RTL: home, at the surface depth
    assert compile_plan([item(command=C.MAV_CMD_NAV_TAKEOFF)], origin, home, here, 10.0, SURFACE_M) == (
        C.MAV_MISSION_UNSUPPORTED,
        0,
    )
    jump_ahead = [item(), item(command=C.MAV_CMD_DO_JUMP, frame=2, param1=5, param2=1, x=0, y=0, z=0)]
    assert compile_plan(jump_ahead, origin, home, here, 10.0, SURFACE_M) == (C.MAV_MISSION_INVALID_PARAM1, 1)
