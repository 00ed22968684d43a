"""Telemetry messages built from the autopilot's state, and their default stream rates.

Each builder takes the link's view of the vehicle (`ctx`: `.core` the AutopilotCore, `.identity`, `.origin`
the geodetic Origin, `.battery` (None: no battery monitor), `.dropped` the count of messages refused by
signing, `.mission` the MissionProtocol, `.sysid`, `.home_ned_m`) and returns one message, or None while there
is nothing to tell (no state from the sim yet; no fresh, finite sensor reading). The sensors' messages carry
what the sim's HIL_SENSOR measured (`core.sensors`), the others the state frames'. Timestamps are sim time
(`core.time_usec`, the reading's for the sensors), the clock of the control loop; the stream rates are wall
clock.
"""

import math
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega, development
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link import battery, health
from sim.model.kinematics import quat_from_euler, rotation_from_euler
from sim.model.thrusters import thrust_to_pwm
from sim.model.x12 import DOWN, POS
from sim.wire.identity import STANDARD_MODES
from sim.wire.names import Mode
from sim.wire.position_target import MASK_POSITION_YAW
from sim.wire.sensor_reading import SensorReading

__all__ = [
    "BUILDERS",
    "DEFAULT_RATES_HZ",
    "STREAM_GROUPS",
    "autopilot_version",
    "available_modes",
    "heartbeat",
    "rates_hz",
]

SW_VERSION = (0, 1, 0)
FLIGHT_SW_RELEASE = 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
STANDARD_GRAVITY_M_S2 = 9.80665  # the unit of MAVLink's mG (ArduPilot's GRAVITY_MSS), not the sim's gravity
INT16_MAX = 32767
GPS_DOP = 100  # eph, epv [cm]: a 1 m fix
GPS_SATELLITES = 10
SURFACED_M = 0.5  # the px4 identity's land detector: this near the surface (depth 0) and the target is landed
EKF_GOOD = (
    ardupilotmega.EKF_ATTITUDE
    | ardupilotmega.EKF_VELOCITY_HORIZ
    | ardupilotmega.EKF_VELOCITY_VERT
    | ardupilotmega.EKF_POS_HORIZ_REL
    | ardupilotmega.EKF_POS_HORIZ_ABS
    | ardupilotmega.EKF_POS_VERT_ABS
    | ardupilotmega.EKF_PRED_POS_HORIZ_REL
    | ardupilotmega.EKF_PRED_POS_HORIZ_ABS
)
UTM_FLAGS = (
    mavlink.UTM_DATA_AVAIL_FLAGS_TIME_VALID
    | mavlink.UTM_DATA_AVAIL_FLAGS_UAS_ID_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_POSITION_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_ALTITUDE_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_RELATIVE_ALTITUDE_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_HORIZONTAL_VELO_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_VERTICAL_VELO_AVAILABLE
)


def _ms(time_usec: int) -> int:
    return (time_usec // 1000) & 0xFFFFFFFF


def _boot_ms(ctx) -> int:
    return _ms(ctx.core.time_usec)


def _state(ctx) -> np.ndarray | None:
    x12 = ctx.core.x12
    return x12 if np.all(np.isfinite(x12)) else None


def heartbeat(ctx) -> mavlink.MAVLink_heartbeat_message:
    """HEARTBEAT: submarine, the identity's autopilot and mode number, armed flag, STANDBY/ACTIVE/CRITICAL."""
    core = ctx.core
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if core.armed else 0
    )
    if core.failsafe is not None:
        status = mavlink.MAV_STATE_CRITICAL
    else:
        status = mavlink.MAV_STATE_ACTIVE if core.armed else mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_SUBMARINE,
        ctx.identity.autopilot,
        base,
        ctx.identity.custom_mode(core.mode),
        status,
        3,
    )


def autopilot_version(ctx) -> mavlink.MAVLink_autopilot_version_message:
    major, minor, patch = SW_VERSION
    version = (major << 24) | (minor << 16) | (patch << 8) | FLIGHT_SW_RELEASE
    return mavlink.MAVLink_autopilot_version_message(
        ctx.identity.capabilities, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
    )


def available_modes(ctx) -> list:
    """AVAILABLE_MODES, one message per mode (Standard Modes protocol; mode_index is 1-based)."""
    modes = list(ctx.identity.modes)
    return [
        development.MAVLink_available_modes_message(
            len(modes),
            i,
            STANDARD_MODES.get(mode, 0),
            ctx.identity.custom_mode(mode),
            0,
            ctx.identity.mode_name(mode).encode(),
        )
        for i, mode in enumerate(modes, 1)
    ]


def current_mode(ctx):
    mode = ctx.core.mode
    custom = ctx.identity.custom_mode(mode)
    return development.MAVLink_current_mode_message(STANDARD_MODES.get(mode, 0), custom, custom)


def sys_status(ctx):
    return mavlink.MAVLink_sys_status_message(
        *health.sensors(ctx.core),
        0,
        *(battery.NO_BATTERY if ctx.battery is None else ctx.battery.reading),
        0,
        min(ctx.dropped, 0xFFFF),
        0,
        0,
        0,
        0,
    )


def extended_sys_state(ctx):
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, _landed_state(ctx))


def _landed_state(ctx) -> int:
    """ON_GROUND when disarmed; armed, IN_AIR, but with the px4 identity a sub's landing is at the surface:
    ON_GROUND while it holds there (it and its target within SURFACED_M of the surface and of each other),
    LANDING while SURFACE (PX4's AUTO.LAND) takes it up."""
    core = ctx.core
    if not core.armed:
        return mavlink.MAV_LANDED_STATE_ON_GROUND
    if not ctx.identity.surfaced_is_landed:
        return mavlink.MAV_LANDED_STATE_IN_AIR
    x12, target = _state(ctx), core.target.pos_ned_m
    if x12 is not None and max(x12[DOWN], target[2], np.linalg.norm(x12[POS] - target)) < SURFACED_M:
        return mavlink.MAV_LANDED_STATE_ON_GROUND
    return mavlink.MAV_LANDED_STATE_LANDING if core.mode is Mode.SURFACE else mavlink.MAV_LANDED_STATE_IN_AIR


def battery_status(ctx):
    b = ctx.battery
    if b is None:  # no battery monitor: ArduPilot sends no BATTERY_STATUS
        return None
    reading = b.reading
    cells = [reading.voltage_mv] + [0xFFFF] * 9
    return mavlink.MAVLink_battery_status_message(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LION,
        0x7FFF,
        cells,
        reading.current_ca,
        round(b.consumed_mah),
        -1,
        reading.remaining_pct,
    )


def attitude(ctx):
    x = _state(ctx)
    if x is None:
        return None
    return mavlink.MAVLink_attitude_message(_boot_ms(ctx), *x[3:6], *x[9:12])


def attitude_quaternion(ctx):
    x = _state(ctx)
    if x is None:
        return None
    return mavlink.MAVLink_attitude_quaternion_message(
        _boot_ms(ctx), *quat_from_euler(*x[3:6]), *x[9:12], [0.0] * 4
    )


def _velocity_ned(x: np.ndarray) -> np.ndarray:
    return rotation_from_euler(*x[3:6]) @ x[6:9]


def local_position_ned(ctx):
    x = _state(ctx)
    if x is None:
        return None
    return mavlink.MAVLink_local_position_ned_message(_boot_ms(ctx), *x[:3], *_velocity_ned(x))


def global_position_int(ctx):
    x = _state(ctx)
    if x is None:
        return None
    lat, lon, alt = ctx.origin.to_geodetic(x[:3])
    v_cm_s = np.clip(np.round(_velocity_ned(x) * 100), -32768, 32767).astype(int)
    hdg_cdeg = round(math.degrees(x[5]) * 100) % 36000
    return mavlink.MAVLink_global_position_int_message(
        _boot_ms(ctx),
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        round(-x[2] * 1000),
        *v_cm_s,
        hdg_cdeg,
    )


def gps_global_origin(ctx):
    o = ctx.origin
    return mavlink.MAVLink_gps_global_origin_message(
        round(o.lat_deg * 1e7), round(o.lon_deg * 1e7), round(o.alt_m * 1000), ctx.core.time_usec
    )


def home_position(ctx):
    """Home (`ctx.home_ned_m`, the local origin until DO_SET_HOME moves it), always at the surface as
    ArduSub keeps it."""
    lat, lon, alt = ctx.origin.to_geodetic(ctx.home_ned_m)
    return mavlink.MAVLink_home_position_message(
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        *(float(v) for v in ctx.home_ned_m),
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        ctx.core.time_usec,
    )


def _pressure_reading(ctx) -> SensorReading | None:
    r = ctx.core.sensors
    return r if r is not None and health.finite((r.abs_pressure_hpa, r.temperature_c)) else None


def _imu_reading(ctx) -> SensorReading | None:
    r = ctx.core.sensors
    return r if r is not None and health.finite(r.accel_body_m_s2 + r.gyro_body_rad_s) else None


def _int16(value: float) -> int:
    return max(-INT16_MAX, min(INT16_MAX, round(value)))


def scaled_pressure(ctx):
    """The depth sensor as the sim's HIL_SENSOR measured it: absolute pressure [hPa], temperature [cdegC]."""
    r = _pressure_reading(ctx)
    if r is None:
        return None
    return mavlink.MAVLink_scaled_pressure_message(
        _ms(r.time_usec), r.abs_pressure_hpa, 0.0, _int16(r.temperature_c * 100), 0
    )


def _imu_mg_mrad_s(r: SensorReading) -> list[int]:
    """Accelerometer [mG] and gyro [mrad/s], ArduPilot's `send_raw_imu` units."""
    accel = [_int16(a * 1000 / STANDARD_GRAVITY_M_S2) for a in r.accel_body_m_s2]
    return accel + [_int16(w * 1000) for w in r.gyro_body_rad_s]


def raw_imu(ctx):
    """RAW_IMU, as ArduPilot fills it for its first IMU: the sim's HIL_SENSOR accelerometer [mG] and gyro
    [mrad/s]; no magnetometer, no IMU temperature (0: HIL_SENSOR's is the water's)."""
    r = _imu_reading(ctx)
    if r is None:
        return None
    return mavlink.MAVLink_raw_imu_message(r.time_usec, *_imu_mg_mrad_s(r), 0, 0, 0, 0, 0)


def scaled_imu(ctx):
    """SCALED_IMU (on request): the same first IMU in the same units, timestamped in ms."""
    r = _imu_reading(ctx)
    if r is None:
        return None
    return mavlink.MAVLink_scaled_imu_message(_ms(r.time_usec), *_imu_mg_mrad_s(r), 0, 0, 0, 0)


def _pwm(ctx) -> np.ndarray:
    """ESC PWM [µs] of each thruster command (the ESC table, or ArduSub's linear map over the rating)."""
    return thrust_to_pwm(ctx.core.vehicle.thrusters, ctx.core.thrust_n)


def servo_output_raw(ctx):
    """SERVO_OUTPUT_RAW: MOT1..n in the preset's (ArduSub) order, unused outputs 0."""
    servos = [round(p) for p in _pwm(ctx)][:16]
    servos += [0] * (16 - len(servos))
    return mavlink.MAVLink_servo_output_raw_message(ctx.core.time_usec & 0xFFFFFFFF, 0, *servos)


def actuator_output_status(ctx):
    """ACTUATOR_OUTPUT_STATUS: the same PWM values [µs] as floats, one active bit per thruster."""
    pwm = list(_pwm(ctx))[:32]
    return mavlink.MAVLink_actuator_output_status_message(
        ctx.core.time_usec, (1 << len(pwm)) - 1, pwm + [0.0] * (32 - len(pwm))
    )


def position_target_local_ned(ctx):
    """The active hover target (position and yaw), in every mode that holds one."""
    core = ctx.core
    if core.mode is Mode.MANUAL or not core.armed:
        return None
    t = core.target
    return mavlink.MAVLink_position_target_local_ned_message(
        _boot_ms(ctx),
        mavlink.MAV_FRAME_LOCAL_NED,
        MASK_POSITION_YAW,
        *t.pos_ned_m,
        0,
        0,
        0,
        0,
        0,
        0,
        t.yaw_rad,
        0,
    )


def mission_current(ctx):
    """MISSION_CURRENT: the item being flown, of all the uploaded ones (the home item counted); its state
    COMPLETE once the last one is done (MAVLink: "has executed all mission items"; MAVSDK's progress
    ends then)."""
    core, mission = ctx.core, ctx.mission
    total = len(mission.items) + mission.seq_offset if core.mission else 0
    if not core.mission:
        state = mavlink.MISSION_STATE_NO_MISSION
    elif core.mission_complete:
        state = mavlink.MISSION_STATE_COMPLETE
    else:
        state = mavlink.MISSION_STATE_ACTIVE if core.mode is Mode.AUTO else mavlink.MISSION_STATE_NOT_STARTED
    return mavlink.MAVLink_mission_current_message(mission.seq_of(core.mission_current), total, state, 0)


# ---- what ArduSub streams besides: clock, HUD, position fix, estimator, pilot, navigator ----------


def system_time(ctx):
    """SYSTEM_TIME: boot time is sim time (pymavlink's and ArduPilot's autotest clock); Unix time from the
    wall clock."""
    return mavlink.MAVLink_system_time_message(round(time.time() * 1e6), _boot_ms(ctx))


def _vertical_thrust_pct(ctx) -> int:
    """ArduSub's VFR_HUD throttle: 50 neutral, 100 full up, 0 full down, the thrusters' heave force as a
    fraction of the rated one."""
    t = ctx.core.vehicle.thrusters
    column = t.allocation[2]  # body z (down) force per N of each thruster
    rated_n = float(np.abs(column) @ t.rating_n)
    heave_up = -float(column @ ctx.core.thrust_n) / rated_n if rated_n > 0 else 0.0
    return round(50 + 50 * max(-1.0, min(1.0, heave_up)))


def vfr_hud(ctx):
    """VFR_HUD: speed over ground [m/s], heading [deg], throttle (ArduSub's, 50 neutral), altitude AMSL
    [m] (minus the depth), climb rate [m/s]."""
    x = _state(ctx)
    if x is None:
        return None
    v = _velocity_ned(x)
    speed = math.hypot(v[0], v[1])
    heading = round(math.degrees(x[5])) % 360
    alt = ctx.origin.alt_m - float(x[2])
    return mavlink.MAVLink_vfr_hud_message(speed, speed, heading, _vertical_thrust_pct(ctx), alt, -v[2])


def gps_raw_int(ctx):
    """GPS_RAW_INT: a 3D fix of the sim's position, as ArduSub SITL's simulated GPS gives one under water;
    no fix while the state is bad (before the first frame, sim link lost)."""
    x = _state(ctx)
    if x is None or not health.state_ok(ctx.core):
        return mavlink.MAVLink_gps_raw_int_message(
            ctx.core.time_usec, mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 0
        )
    lat, lon, alt = ctx.origin.to_geodetic(x[:3])
    v = _velocity_ned(x)
    cog_cdeg = round(math.degrees(math.atan2(v[1], v[0])) * 100) % 36000
    return mavlink.MAVLink_gps_raw_int_message(
        ctx.core.time_usec,
        mavlink.GPS_FIX_TYPE_3D_FIX,
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        GPS_DOP,
        GPS_DOP,
        min(round(math.hypot(v[0], v[1]) * 100), 0xFFFE),
        cog_cdeg,
        GPS_SATELLITES,
    )


def ekf_status_report(ctx):
    """EKF_STATUS_REPORT (ArduPilot's dialect): attitude, velocity and absolute position (no terrain: no
    rangefinder) from good state; uninitialised otherwise. Variances are ArduPilot's test ratios (0: perfect).
    """
    flags = EKF_GOOD if health.state_ok(ctx.core) else ardupilotmega.EKF_UNINITIALIZED
    if not ctx.core.depth_known:  # the depth the telemetry carries is the last known one
        flags &= ~ardupilotmega.EKF_POS_VERT_ABS
    return ardupilotmega.MAVLink_ekf_status_report_message(flags, 0.0, 0.0, 0.0, 0.0, 0.0)


def rc_channels(ctx):
    """RC_CHANNELS: the pilot's sticks as the RC override ArduSub makes of MANUAL_CONTROL (channels 3
    throttle, 4 yaw, 5 forward, 6 lateral; 1500 ± 400 µs; pitch and roll 1500); no receiver, rssi unknown."""
    x, y, z, r = ctx.core.manual_input
    pwm = [1500, 1500, 1500 - 400 * z, 1500 + 400 * r, 1500 + 400 * x, 1500 + 400 * y, 1500, 1500]
    channels = [round(p) for p in pwm] + [0xFFFF] * 10
    return mavlink.MAVLink_rc_channels_message(_boot_ms(ctx), len(pwm), *channels, 255)


def nav_controller_output(ctx):
    """NAV_CONTROLLER_OUTPUT: the target attitude (the attitude target's roll and pitch, else level; the
    target heading), bearing and horizontal distance to the target, depth error (positive: the target is
    above)."""
    x = _state(ctx)
    if x is None:
        return None
    core = ctx.core
    holding = core.armed and core.mode is not Mode.MANUAL
    t = core.target.pos_ned_m if holding else x[:3]
    yaw = core.target.yaw_rad if holding else float(x[5])
    roll, pitch = (math.degrees(a) for a in core.target_tilt_rad)
    d_n, d_e = t[0] - x[0], t[1] - x[1]
    bearing = round(math.degrees(math.atan2(d_e, d_n))) % 360
    dist = min(round(math.hypot(d_n, d_e)), 0xFFFF)
    return mavlink.MAVLink_nav_controller_output_message(
        roll, pitch, round(math.degrees(yaw)), bearing, dist, float(x[2] - t[2]), 0.0, 0.0
    )


def scaled_pressure2(ctx):
    """SCALED_PRESSURE2: ArduSub's external depth sensor (a Bar30 on a BlueROV2); ArduSub SITL's barometers
    are all water ones, so the same measured pressure."""
    m = scaled_pressure(ctx)
    if m is None:
        return None
    return mavlink.MAVLink_scaled_pressure2_message(m.time_boot_ms, m.press_abs, 0.0, m.temperature, 0)


def utm_global_position(ctx):
    """UTM_GLOBAL_POSITION (on request, as ArduPilot): position, velocity, the target as next waypoint in the
    modes that fly to one; flight state unknown (a sub is neither on the ground nor airborne)."""
    x = _state(ctx)
    if x is None:
        return None
    core = ctx.core
    lat, lon, alt = ctx.origin.to_geodetic(x[:3])
    v_cm_s = np.clip(np.round(_velocity_ned(x) * 100), -32768, 32767).astype(int)
    flags = UTM_FLAGS
    next_lat = next_lon = next_alt = 0
    if core.armed and core.mode in (Mode.GUIDED, Mode.AUTO):
        flags |= mavlink.UTM_DATA_AVAIL_FLAGS_NEXT_WAYPOINT_AVAILABLE
        n_lat, n_lon, n_alt = ctx.origin.to_geodetic(core.target.pos_ned_m)
        next_lat, next_lon, next_alt = round(n_lat * 1e7), round(n_lon * 1e7), round(n_alt * 1000)
    uas_id = list(f"TIDEHOLD-{ctx.sysid:03d}".encode().ljust(18, b"\0"))
    return mavlink.MAVLink_utm_global_position_message(
        round(time.time() * 1e6),
        uas_id,
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        round(-x[2] * 1000),
        *v_cm_s,
        GPS_DOP * 10,
        GPS_DOP * 10,
        100,
        next_lat,
        next_lon,
        next_alt,
        100,
        mavlink.UTM_FLIGHT_STATE_UNKNOWN,
        flags,
    )


BUILDERS = {
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: scaled_pressure,
    mavlink.MAVLINK_MSG_ID_RAW_IMU: raw_imu,
    mavlink.MAVLINK_MSG_ID_SCALED_IMU: scaled_imu,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    development.MAVLINK_MSG_ID_CURRENT_MODE: current_mode,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    ardupilotmega.MAVLINK_MSG_ID_EKF_STATUS_REPORT: ekf_status_report,
    mavlink.MAVLINK_MSG_ID_RC_CHANNELS: rc_channels,
    mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: nav_controller_output,
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: scaled_pressure2,
    mavlink.MAVLINK_MSG_ID_UTM_GLOBAL_POSITION: utm_global_position,
}

DEFAULT_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.2,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: 2.0,
    mavlink.MAVLINK_MSG_ID_RAW_IMU: 2.0,  # ArduSub's RAW_SENS stream, with the pressures
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 5.0,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 5.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 5.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    development.MAVLINK_MSG_ID_CURRENT_MODE: 0.5,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 2.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    ardupilotmega.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 1.0,
    mavlink.MAVLINK_MSG_ID_RC_CHANNELS: 2.0,
    mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 2.0,
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: 2.0,
}

# ArduSub's stream groups (its GCS_Mavlink.cpp STREAM_*_msgs[]), restricted to the messages Tidehold streams;
# each is rated by its SR0_<group> parameter. RAW_CTRL, PARAMS and ADSB carry none of Tidehold's streams.
STREAM_GROUPS = {
    "RAW_SENS": (
        mavlink.MAVLINK_MSG_ID_RAW_IMU,
        mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE,
        mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2,
    ),
    "EXT_STAT": (
        mavlink.MAVLINK_MSG_ID_SYS_STATUS,
        mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
        mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
        mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
    ),
    "RC_CHAN": (mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, mavlink.MAVLINK_MSG_ID_RC_CHANNELS),
    "RAW_CTRL": (),
    "POSITION": (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    "EXTRA1": (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    "EXTRA2": (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
    "EXTRA3": (
        mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
        mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
        ardupilotmega.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    ),
    "PARAMS": (),
    "ADSB": (),
}


def group_default_hz(group: str) -> float:
    """The default rate of a group's fastest message: its SR0_ parameter's default."""
    return max((DEFAULT_RATES_HZ[m] for m in STREAM_GROUPS[group]), default=0.0)


def rates_hz(group_hz) -> dict[int, float]:
    """Every streamed message's rate [Hz], given each group's rate (`group_hz(group)`, its SR0_ parameter):
    a group's fastest message at the group's rate, the others in their default proportion to it (at the
    defaults: `DEFAULT_RATES_HZ`); 0: not streamed."""
    rates = dict(DEFAULT_RATES_HZ)
    for group, members in STREAM_GROUPS.items():
        for msg_id in members:
            rates[msg_id] = group_hz(group) * DEFAULT_RATES_HZ[msg_id] / group_default_hz(group)
    return rates
