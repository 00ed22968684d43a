"""What the simulated sensors measured, as the autopilot keeps it: one HIL_SENSOR, decoded.

The sim sends one HIL_SENSOR per step, after the step's ODOMETRY (`sim.hil.StateFrameEncoder`); the
autopilot's HIL link keeps the latest (`autopilot.hil`) for the telemetry of the sensors and their health.
Body FRD, SI but for the pressure, which MAVLink carries in hPa. A value HIL_SENSOR's fields_updated does not
flag (a failed depth sensor's pressure, pressure altitude and temperature) is read as NaN: no measurement.
"""

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from sim.wire.fastpath import (
    SENSOR_FIELDS_UPDATED,
    SENSOR_IMU,
    SENSOR_PRESSURE,
    SENSOR_PRESSURE_ALT,
    SENSOR_TEMPERATURE,
    SENSOR_TIME,
)


@dataclass(frozen=True)
class SensorReading:
    """One HIL_SENSOR: sim time [µs], accelerometer (specific force) [m/s²] and gyro [rad/s] body FRD,
    absolute pressure [hPa], temperature [°C], pressure altitude [m] (minus the depth)."""

    time_usec: int
    accel_body_m_s2: tuple[float, float, float]
    gyro_body_rad_s: tuple[float, float, float]
    abs_pressure_hpa: float
    temperature_c: float
    pressure_alt_m: float

    @staticmethod
    def of_wire(values) -> "SensorReading":
        """The reading of HIL_SENSOR's flat wire values (`sim.wire.fastpath.HIL_SENSOR`)."""
        imu = values[SENSOR_IMU]
        fields = values[SENSOR_FIELDS_UPDATED]

        def flagged(index: int, bit: int) -> float:
            return values[index] if fields & bit else math.nan

        return SensorReading(
            values[SENSOR_TIME],
            tuple(imu[:3]),
            tuple(imu[3:]),
            flagged(SENSOR_PRESSURE, mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE),
            flagged(SENSOR_TEMPERATURE, mavlink.HIL_SENSOR_UPDATED_TEMPERATURE),
            flagged(SENSOR_PRESSURE_ALT, mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT),
        )
