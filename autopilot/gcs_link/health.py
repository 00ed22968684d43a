"""SYS_STATUS's sensor bits, true to what the autopilot has: ArduSub's set (`GCS_MAVLINK_Sub` /
`Sub::send_sys_status`), healthy only while the sim link delivers finite state frames.

The sim's state stands in for every sensor (IMU, depth sensor, and a position fix as ArduSub SITL's
simulated GPS gives one under water), so they are healthy or not together: before the first state frame, on
a non-finite frame and while the sim-link failsafe holds, none is. The pre-arm bit is the core's arming check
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

__all__ = ["sensors", "state_ok"]

S = mavlink
CONTROLS = S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
SENSED = (  # healthy only with good state from the sim
    S.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | S.MAV_SYS_STATUS_SENSOR_GPS
    | S.MAV_SYS_STATUS_AHRS
    | S.MAV_SYS_STATUS_PREARM_CHECK
)
PRESENT = (
    SENSED
    | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | CONTROLS
    | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | S.MAV_SYS_STATUS_SENSOR_BATTERY
)
# Healthy geofence although we have none: MAVProxy reports a "fence breach" otherwise.
ALWAYS_HEALTHY = (PRESENT & ~SENSED) | S.MAV_SYS_STATUS_GEOFENCE
CONTROL_LOOPS = (  # unhealthy while a controller fault holds
    S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | CONTROLS
)
HOLD_MODES = (Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.GUIDED, Mode.AUTO)  # ArduSub: depth and xy control


def state_ok(core) -> bool:
    """Whether the sensors (the sim's state frames) are good: received, finite, link alive."""
    return core.failsafe in (None, CONTROLLER_FAULT) and all(map(math.isfinite, core.x12.tolist()))


def sensors(core) -> tuple[int, int, int]:
    """(present, enabled, health) bitmasks of MAV_SYS_STATUS_SENSOR for the core's state now."""
    enabled = PRESENT & ~(CONTROLS | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    if core.mode in HOLD_MODES:
        enabled |= CONTROLS
    if core.armed:
        enabled |= S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    health = ALWAYS_HEALTHY | (SENSED if state_ok(core) else 0)
    if core.vehicle.battery is None:  # ArduPilot without a battery monitor: present, not enabled nor healthy
        enabled &= ~S.MAV_SYS_STATUS_SENSOR_BATTERY
        health &= ~S.MAV_SYS_STATUS_SENSOR_BATTERY
    if core.failsafe == CONTROLLER_FAULT:
        health &= ~(CONTROL_LOOPS | S.MAV_SYS_STATUS_PREARM_CHECK)
    return PRESENT, enabled, health
