"""Telemetry messages built from the autopilot's state, and their default stream rates.

Each builder takes the link's view of the vehicle (`ctx`: `.core` the AutopilotCore, `.identity`, `.origin`
the geodetic Origin, `.battery`, `.dropped` the count of messages refused by signing, `.mission_seq_offset`)
and returns one message, or None while there is nothing to tell (no state from the sim yet). Timestamps are
sim time (`core.time_usec`), the clock of the control loop; the stream rates are wall clock.
"""

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20 import development

from autopilot.core import Mode
from autopilot.gcs_link.identity import STANDARD_MODES
from sim.kinematics import quat_from_euler, rotation_from_euler
from sim.thrusters import thrust_to_pwm

__all__ = ["BUILDERS", "DEFAULT_RATES_HZ", "autopilot_version", "available_modes", "heartbeat"]

SW_VERSION = (0, 1, 0)
FLIGHT_SW_RELEASE = 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
SEA_LEVEL_HPA = 1013.25
WATER_DENSITY_KG_M3 = 1025.0  # sea water
GRAVITY_M_S2 = 9.80665
WATER_TEMPERATURE_CDEG = 1500
POSITION_TARGET_POS_YAW = 0x9F8  # POSITION_TARGET_TYPEMASK: velocity, acceleration and yaw rate ignored
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)
# Healthy geofence although we have none: MAVProxy reports a "fence breach" otherwise.
SENSORS_HEALTH = SENSORS | mavlink.MAV_SYS_STATUS_GEOFENCE


def _boot_ms(ctx) -> int:
    return (ctx.core.time_usec // 1000) & 0xFFFFFFFF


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
    b = ctx.battery
    return mavlink.MAVLink_sys_status_message(
        SENSORS,
        SENSORS,
        SENSORS_HEALTH,
        0,
        round(b.voltage_v * 1000),
        round(b.current_a * 100),
        b.remaining_pct,
        0,
        min(ctx.dropped, 0xFFFF),
        0,
        0,
        0,
        0,
    )


def extended_sys_state(ctx):
    landed = mavlink.MAV_LANDED_STATE_IN_AIR if ctx.core.armed else mavlink.MAV_LANDED_STATE_ON_GROUND
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)


def battery_status(ctx):
    b = ctx.battery
    cells = [round(b.voltage_v * 1000)] + [0xFFFF] * 9
    return mavlink.MAVLink_battery_status_message(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LION,
        0x7FFF,
        cells,
        round(b.current_a * 100),
        round(b.consumed_mah),
        -1,
        b.remaining_pct,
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
    """Home is the local origin (0, 0, 0) at the surface."""
    o = ctx.origin
    return mavlink.MAVLink_home_position_message(
        round(o.lat_deg * 1e7),
        round(o.lon_deg * 1e7),
        round(o.alt_m * 1000),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        ctx.core.time_usec,
    )


def scaled_pressure(ctx):
    """The depth sensor: absolute pressure of the water column over the vehicle [hPa]."""
    x = _state(ctx)
    if x is None:
        return None
    press_hpa = SEA_LEVEL_HPA + WATER_DENSITY_KG_M3 * GRAVITY_M_S2 * max(x[2], 0.0) / 100.0
    return mavlink.MAVLink_scaled_pressure_message(_boot_ms(ctx), press_hpa, 0.0, WATER_TEMPERATURE_CDEG, 0)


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
        POSITION_TARGET_POS_YAW,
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
    core = ctx.core
    total = len(core.mission) + ctx.mission_seq_offset if core.mission else 0
    state = (
        mavlink.MISSION_STATE_NO_MISSION
        if not core.mission
        else (mavlink.MISSION_STATE_ACTIVE if core.mode is Mode.AUTO else mavlink.MISSION_STATE_NOT_STARTED)
    )
    return mavlink.MAVLink_mission_current_message(
        core.mission_current + ctx.mission_seq_offset, total, state, 0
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
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    development.MAVLINK_MSG_ID_CURRENT_MODE: current_mode,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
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
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 5.0,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 5.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 5.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    development.MAVLINK_MSG_ID_CURRENT_MODE: 0.5,
}
