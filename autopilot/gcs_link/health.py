"""SYS_STATUS's sensor bits, true to what the autopilot has: ArduSub's set (`GCS_MAVLINK_Sub` /
`Sub::send_sys_status`), each healthy only while what it stands on is good.

The IMU (gyro, accelerometer) and the depth sensor (absolute pressure) are the sim's HIL_SENSOR: healthy
while the HIL link holds a fresh reading (`AutopilotCore.sensors`; stale after
`autopilot.hil.SENSOR_TIMEOUT_S` without one, ArduPilot's BARO_TIMEOUT_MS) whose values are good: the IMU's
three axes finite; for the depth sensor a finite non-zero pressure and a temperature within ±200 °C
(ArduPilot's `AP_Baro_Backend::update_healthy_flag`).
The state frames stand in for the rest (a position fix as ArduSub SITL's simulated GPS gives one under water,
the AHRS): healthy while they arrive finite (not before the first one, not on a non-finite frame, not while a
failsafe other than a controller fault holds; a depth alone unknown leaves them healthy, the core holding the
last known one, and the depth sensor's bit tells of it). The pre-arm bit is the core's arming check
(`AutopilotCore.arm`), which MAVSDK's `health.is_armable` reads; GPS present and healthy is what its
`is_global_position_ok` / `is_local_position_ok` read. The battery is always present, and enabled and healthy
only when the vehicle preset has one (`[battery]`), as ArduPilot's `GCS::update_sensor_status_flags` sets it
for a configured monitor or none.

A controller fault (the latched failsafe of `AutopilotCore`) leaves the sensors healthy and marks what failed:
the control loops (rate, attitude, yaw, depth and position control) and the pre-arm check, until disarmed.
ArduSub reports its control loops always healthy, having no such fault.
"""

import math

from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import CONTROLLER_FAULT
from sim.wire.names import Mode
from sim.wire.sensor_reading import SensorReading

__all__ = ["finite", "sensors", "state_ok"]

S = mavlink
CONTROLS = S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
MEASURED = (  # healthy only with a fresh, good HIL_SENSOR reading
    S.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
)
STATED = (  # healthy only with good state frames
    S.MAV_SYS_STATUS_SENSOR_GPS | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_PREARM_CHECK
)
PRESENT = (
    MEASURED
    | STATED
    | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | CONTROLS
    | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | S.MAV_SYS_STATUS_SENSOR_BATTERY
)
# Healthy geofence although we have none: MAVProxy reports a "fence breach" otherwise.
ALWAYS_HEALTHY = (PRESENT & ~(MEASURED | STATED)) | S.MAV_SYS_STATUS_GEOFENCE
CONTROL_LOOPS = (  # unhealthy while a controller fault holds
    S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | CONTROLS
)
HOLD_MODES = (Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.GUIDED, Mode.AUTO)  # ArduSub: depth and xy control
BARO_TEMPERATURE_LIMIT_C = 200.0  # ArduPilot: beyond it the data is bad


def finite(values) -> bool:
    """Whether every value is a number (a measurement, a state): none nan or infinite."""
    return all(map(math.isfinite, values))


def state_ok(core) -> bool:
    """Whether the state frames are good: received, finite, no failsafe but a controller fault."""
    return core.failsafe in (None, CONTROLLER_FAULT) and finite(core.x12.tolist())


def depth_sensor_ok(reading: SensorReading) -> bool:
    """ArduPilot's barometer health: a non-zero pressure and a temperature within ±200 °C (finite both)."""
    pressure, temperature = reading.abs_pressure_hpa, reading.temperature_c
    return math.isfinite(pressure) and pressure != 0 and abs(temperature) <= BARO_TEMPERATURE_LIMIT_C


def measured_health(reading: SensorReading | None) -> int:
    """The MEASURED bits a reading (None: none fresh) makes healthy."""
    if reading is None:
        return 0
    return (
        (S.MAV_SYS_STATUS_SENSOR_3D_ACCEL if finite(reading.accel_body_m_s2) else 0)
        | (S.MAV_SYS_STATUS_SENSOR_3D_GYRO if finite(reading.gyro_body_rad_s) else 0)
        | (S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE if depth_sensor_ok(reading) else 0)
    )


def sensors(core) -> tuple[int, int, int]:
    """(present, enabled, health) bitmasks of MAV_SYS_STATUS_SENSOR for the core's state now."""
    enabled = PRESENT & ~(CONTROLS | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    if core.mode in HOLD_MODES:
        enabled |= CONTROLS
    if core.armed:
        enabled |= S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    health = ALWAYS_HEALTHY | (STATED if state_ok(core) else 0) | measured_health(core.sensors)
    if core.vehicle.battery is None:  # ArduPilot without a battery monitor: present, not enabled nor healthy
        enabled &= ~S.MAV_SYS_STATUS_SENSOR_BATTERY
        health &= ~S.MAV_SYS_STATUS_SENSOR_BATTERY
    if core.failsafe == CONTROLLER_FAULT:
        health &= ~(CONTROL_LOOPS | S.MAV_SYS_STATUS_PREARM_CHECK)
    if not core.depth_prearm_ok:  # arming refused, as ArduPilot's barometer pre-arm check
        health &= ~S.MAV_SYS_STATUS_PREARM_CHECK
    return PRESENT, enabled, health
