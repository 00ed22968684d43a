"""MAVSDK-Python's own examples (mavlink/MAVSDK-Python examples/, vendored in tests/mavsdk_examples/) run as
subprocesses against `tidehold-sitl --identity px4`, with only the changes docs/mavlink.md lists; what they
print is checked, and what the vehicle did, as a ground station on the SITL's other port sees it. Then the
action plugin's calls that goto.py and takeoff_and_land.py cannot reach (their `takeoff()` is refused: a sub
has none), through MAVSDK's native binding."""

import asyncio
import itertools
import math
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from gcs_support import Launched, Sitl, vehicle_link
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from mavsdk_examples_support import Example
from pymavlink.dialects.v20 import common as mavlink
from test_gcs_mavsdk import connected, first

from autopilot.gcs_link.geodetic import Origin
from sim.scenario import HOVER_TARGET
from sim.wire.names import Mode

SPEEDUP = "10"  # the examples sleep in wall time: ten sim seconds for each, enough to get there
PX4_HOME = (47.397742, 8.545594)  # PX4 SITL's home, where mission.py's waypoints are
MISSION_DEEP = ("\n            25,\n", "\n            -25,\n")  # its relative_altitude_m: 25 m deep, not up
CONNECT_S = 30.0  # mavsdk_server's start and discovery, on a loaded machine


def px4_sitl(directory: Path, *launcher_args: str) -> Launched:
    """A px4-identity SITL whose geodetic origin is PX4 SITL's home (its parameter file, in `directory`)."""
    params = directory / "params.parm"
    params.write_text(f"ORIGIN_LAT {PX4_HOME[0]}\nORIGIN_LON {PX4_HOME[1]}\n")
    args = ("--identity", "px4", "--param-file", str(params), *launcher_args)
    return Launched(speedup=SPEEDUP, launcher_args=args)


@pytest.fixture
def sitl(tmp_path):
    with px4_sitl(tmp_path) as launched:
        yield launched


def arrived(box) -> list:
    """The messages an inbox holds now."""
    return list(iter(lambda: box.next(0.05), None))


def position(v) -> tuple[float, float, float]:
    p = v.messages["LOCAL_POSITION_NED"]
    return p.x, p.y, p.z


def test_info_params_telemetry_and_the_refusals(sitl, tmp_path):
    with vehicle_link(sitl.gcs_port) as (link, v):
        with Example("firmware_version.py", sitl.api_port, tmp_path) as example:
            out = example.finish(CONNECT_S)
        assert "-- Connected to drone!" in out
        assert "Version: [flight_sw_major: 0, flight_sw_minor: 1, flight_sw_patch: 0," in out[-1]

        with Example("all_params.py", sitl.api_port, tmp_path) as example:
            out = example.finish(CONNECT_S)
        listed = dict(line.split(": ") for line in out)
        assert len(listed) == len(out)  # each once
        assert set(listed) == {p.name for p in link.param_list(v.sysid)}  # every parameter
        assert listed["COC_WINDOW"] == "12"  # an integer, decoded from PX4's bytewise encoding
        assert float(listed["ORIGIN_LAT"]) == pytest.approx(PX4_HOME[0])

        with Example("telemetry.py", sitl.api_port, tmp_path) as example:  # it streams until stopped
            assert example.expect("GPS info: GpsInfo: [num_satellites: 10, fix_type: FIX_3D]", CONNECT_S)
            assert float(example.expect("Battery: ", 10).split()[-1]) > 0
            assert example.expect("In air: ", 10)
            line = example.expect("Position: [latitude_deg: ", 10)
            lat = float(re.search(r"latitude_deg: ([-\d.]+)", line)[1])
            assert lat == pytest.approx(PX4_HOME[0], abs=1e-3)

        for name in ("takeoff_and_land.py", "goto.py"):  # NAV_TAKEOFF: a sub has none
            with Example(name, sitl.api_port, tmp_path) as example:
                example.expect("-- Taking off", CONNECT_S)
                example.expect("ActionError: UNSUPPORTED", 10)  # it stops there (mavsdk_server's log
                # thread then keeps it alive: `close` ends it)

        with Example("mission.py", sitl.api_port, tmp_path) as example:  # as upstream: 25 m up, out of water
            example.expect("-- Uploading mission", CONNECT_S)
            example.expect("MissionError: INVALID_ARGUMENT", 10)  # MISSION_ACK INVALID_PARAM7
        assert link.mission_download(v.sysid) == ([], 0)  # refused whole


def flies_offboard_position_ned(sitl, link, v, directory) -> None:
    with link.inbox(v.sysid, "STATUSTEXT") as texts:
        with Example("offboard_position_ned.py", sitl.api_port, directory) as example:
            out = example.finish(90)
        refused = {m.text for m in arrived(texts)}
    assert out[-1] == "-- Stopping offboard" and out[-2].startswith("-- Go 0m North, 10m East, 0m Down")
    # all its setpoints are at 0 or 5 m above the water, above SURFACE_DEPTH: refused, the vehicle holds the
    # target it armed with, the hover scenario's
    assert any(t.startswith("Target refused: above SURFACE_DEPTH") for t in refused)
    assert math.dist(position(v), HOVER_TARGET[:3]) < 0.5
    assert v.mode is Mode.POSITION_HOLD  # offboard.stop(): PX4's hold


def flies_offboard_velocity_ned(sitl, link, v, directory) -> None:
    with Example("offboard_velocity_ned.py", sitl.api_port, directory) as example:
        out = example.finish(60)
    assert out[-2:] == ["-- Go down 1 m/s, turn to face North", "-- Stopping offboard"]
    assert position(v)[2] > 5.0  # up to the surface first, then 40 sim seconds down at up to WPNAV_SPEED
    assert v.mode is Mode.POSITION_HOLD


def flies_offboard_velocity_body(sitl, link, v, directory) -> None:
    start = position(v)
    with link.inbox(v.sysid, "ATTITUDE") as attitudes:
        with Example("offboard_velocity_body.py", sitl.api_port, directory) as example:
            out = example.finish(100)
        yaws = [m.yaw for m in arrived(attitudes)]
    assert out[-2:] == ["-- Wait for a bit", "-- Stopping offboard"]
    # its yaw rates turn it (60°/s both ways, then two "circles" at 30°/s, 150 sim seconds each at
    # WPNAV_SPEED: radius ~2 m), so it comes round again and does not fly off
    turned = sum(abs(math.remainder(b - a, math.tau)) for a, b in itertools.pairwise(yaws))
    assert turned > 4 * math.tau
    assert math.dist(position(v)[:2], start[:2]) < 10.0
    assert v.mode is Mode.POSITION_HOLD


def flies_mission_deep(sitl, link, v, directory) -> None:
    with link.inbox(v.sysid, "MISSION_ITEM_REACHED") as reached:
        with Example("mission.py", sitl.api_port, directory, (MISSION_DEEP,)) as example:
            out = example.finish(120)  # it ends once in_air is False: surfaced at home
        seqs = [m.seq for m in arrived(reached)]
    progress = [line for line in out if line.startswith("Mission progress:")]
    assert progress[0] == "Mission progress: 0/3" and progress[-1] == "Mission progress: 3/3"
    assert seqs == sorted(set(seqs)) and len(seqs) >= 4  # its three waypoints and the RTL
    assert math.dist(position(v), (0.0, 0.0, 0.0)) < 1.0  # home, at the surface
    ext = link.wait(v.sysid, "EXTENDED_SYS_STATE", 5)
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND and v.armed


def on_own_sitl(flight, directory: Path) -> None:
    """`flight(sitl, link, v, directory)` against a SITL of its own, once the vehicle's position is heard. Its
    controller is LQR: four SITLs with coc at once fell behind ten times real time on two cores
    (offboard_velocity_ned's descent reached 11-15 m, against 21 m with one SITL or with LQR)."""
    directory.mkdir()
    with px4_sitl(directory, "--controller", "lqr") as sitl, vehicle_link(sitl.gcs_port) as (link, v):
        assert link.wait(v.sysid, "LOCAL_POSITION_NED", CONNECT_S) is not None
        flight(sitl, link, v, directory)


@pytest.mark.slow
def test_offboard_and_mission(tmp_path):
    """The examples that fly, at once, each on its own SITL: between them they sleep 126 s of wall time."""
    flights = (flies_offboard_position_ned, flies_offboard_velocity_ned, flies_offboard_velocity_body,
               flies_mission_deep)  # fmt: skip
    with ThreadPoolExecutor(len(flights)) as pool:
        flown = [pool.submit(on_own_sitl, flight, tmp_path / flight.__name__) for flight in flights]
    for done in flown:
        done.result()  # its assertion, if it failed


def test_actions_goto_hold_land_and_return():
    async def scenario(port):
        mavsdk, system = await connected(port)
        try:
            telemetry = TelemetryAsync(system)
            await first(telemetry.subscribe_health(), lambda h: h.is_armable)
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
            assert not await first(telemetry.subscribe_in_air(), lambda in_air: not in_air, 90)  # surfaced
            await action.return_to_launch()  # home at the surface, in GUIDED (OFFBOARD)
            assert await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD)
            await action.disarm()
        finally:
            mavsdk.destroy()

    with Sitl(autopilot_args=("--identity", "px4")) as sitl:
        asyncio.run(scenario(sitl.api_port))
