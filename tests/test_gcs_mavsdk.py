"""MAVSDK (native 4.x) against a real SITL: connection, telemetry, arming and raw missions with the ArduSub
identity; offboard position control with the PX4 identity."""

import asyncio
import math

import pytest
from gcs_support import Sitl
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

TIMEOUT_S = 30.0


async def first(stream, condition=lambda v: True, timeout_s: float = TIMEOUT_S):
    """The first value of an async stream satisfying `condition` (TimeoutError after timeout_s)."""

    async def find():
        async for value in stream:
            if condition(value):
                return value

    return await asyncio.wait_for(find(), timeout_s)


async def connected(port: int):
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = await mavsdk.first_autopilot(timeout_s=TIMEOUT_S)
    assert system is not None, "MAVSDK found no autopilot"
    return mavsdk, system


def test_ardusub_identity_connect_telemetry_arm_and_raw_mission():
    async def scenario(port):
        mavsdk, system = await connected(port)
        try:
            telemetry = TelemetryAsync(system)
            position = await first(telemetry.subscribe_position())
            assert position.latitude_deg == pytest.approx(47.0, abs=0.01)  # ORIGIN_LAT
            assert position.relative_altitude_m < 0  # under water
            ned = await first(telemetry.subscribe_position_velocity_ned())
            assert ned.position.down_m == pytest.approx(-position.relative_altitude_m, abs=1.0)
            attitude = await first(telemetry.subscribe_attitude_euler())
            assert math.isfinite(attitude.yaw_deg)

            await ActionAsync(system).arm()
            assert await first(telemetry.subscribe_armed(), lambda armed: armed)

            mission = MissionRawAsync(system)
            items = [  # ArduPilot's home item, then two hover waypoints (local NED: x, y in m × 1e4)
                MissionItem(0, 0, 16, 1, 1, 0, 0, 0, 0, 470000000, 80000000, 0.0, 0),
                MissionItem(1, 1, 16, 0, 1, 3.0, 0.5, 0, float("nan"), 10000, -20000, 2.0, 0),
                MissionItem(2, 6, 16, 0, 1, 0, 0, 0, 45.0, 470000100, 80000100, -3.0, 0),
            ]
            await mission.upload_mission(items)
            back = await mission.download_mission()
            assert [(i.seq, i.frame, i.x, i.y, i.z, i.param1) for i in back[1:]] == [
                (1, 1, 10000, -20000, 2.0, 3.0),
                (2, 6, 470000100, 80000100, -3.0, 0.0),
            ]
            await ActionAsync(system).disarm()
        finally:
            mavsdk.destroy()

    with Sitl() as sitl:
        asyncio.run(scenario(sitl.api_port))


def test_px4_identity_offboard_drives_to_the_setpoint():
    async def scenario(port):
        mavsdk, system = await connected(port)
        try:
            telemetry = TelemetryAsync(system)
            assert await ParamAsync(system).get_param_int("COC_WINDOW") == 12  # bytewise int encoding
            start = (await first(telemetry.subscribe_position_velocity_ned())).position
            target = (start.north_m + 1.5, start.east_m - 1.0, start.down_m + 0.5)
            await ActionAsync(system).arm()
            offboard = OffboardAsync(system)
            await offboard.set_position_ned(PositionNedYaw(*target, 30.0))
            await offboard.start()
            assert await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD)

            def there(pv):
                p = pv.position
                return math.dist((p.north_m, p.east_m, p.down_m), target) < 0.3

            await first(telemetry.subscribe_position_velocity_ned(), there, 90)
            assert await offboard.is_active()
            yaw = (await first(telemetry.subscribe_attitude_euler())).yaw_deg
            assert yaw == pytest.approx(30.0, abs=5.0)
            await offboard.stop()
            assert await first(telemetry.subscribe_flight_mode(), lambda m: m != FlightMode.OFFBOARD)
        finally:
            mavsdk.destroy()

    with Sitl(autopilot_args=("--identity", "px4")) as sitl:
        asyncio.run(scenario(sitl.api_port))
