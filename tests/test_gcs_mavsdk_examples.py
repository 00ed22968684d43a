"""What MAVSDK-Python's own examples (mavlink/MAVSDK-Python examples/) ask of a PX4 vehicle, asked through
MAVSDK's native binding of the same calls, against the px4 identity: their health gate
(`is_global_position_ok and is_home_position_ok`, and `is_armable`), firmware_version, all_params, and the
action plugin's land / return_to_launch / hold / goto_location with a sub's meaning. The examples themselves,
run by hand with the gRPC binding, are listed in docs/mavlink.md."""

import asyncio
import math

from gcs_support import Sitl
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.info import InfoAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from test_gcs_mavsdk import connected, first

from autopilot.gcs_link.geodetic import Origin


def test_examples_health_gate_info_params_and_actions():
    async def scenario(port):
        mavsdk, system = await connected(port)
        try:
            telemetry = TelemetryAsync(system)
            health = await first(
                telemetry.subscribe_health(),
                lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
            )
            assert health.is_local_position_ok and health.is_gyrometer_calibration_ok
            version = await InfoAsync(system).get_version()
            assert (version.flight_sw_major, version.flight_sw_minor) == (0, 1)
            params = await ParamAsync(system).get_all_params()
            names = {p.name for p in params.int_params} | {p.name for p in params.float_params}
            assert {"CTRL_TYPE", "WP_SPD", "ORIGIN_LAT"} <= names

            action = ActionAsync(system)
            await action.arm()
            start = (await first(telemetry.subscribe_position_velocity_ned())).position
            goal = (start.north_m + 3.0, start.east_m - 2.0, start.down_m)
            lat, lon, alt = Origin(47.0, 8.0, 0.0).to_geodetic(goal)  # the ORIGIN_* defaults
            await action.goto_location(lat, lon, alt, 0.0)  # DO_REPOSITION

            def there(pv):
                p = pv.position
                return math.dist((p.north_m, p.east_m, p.down_m), goal) < 0.5

            await first(telemetry.subscribe_position_velocity_ned(), there, 90)
            await action.hold()  # PX4's AUTO.LOITER: position hold
            assert await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.POSCTL)
            await action.land()  # a sub's landing: SURFACE
            assert await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.LAND)
            await action.return_to_launch()  # home at the surface, in GUIDED (OFFBOARD)
            assert await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD)
            await action.disarm()
        finally:
            mavsdk.destroy()

    with Sitl(autopilot_args=("--identity", "px4")) as sitl:
        asyncio.run(scenario(sitl.api_port))
