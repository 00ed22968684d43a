"""Three `tidehold-sitl` instances side by side on the ports of the instance rule (sim.wire.ports), each with
MAVSDK on its API port and MAVProxy on its GCS port: every client hears its own vehicle's heartbeat and no
other one (with the old +10·N rule instance N+1's API port was instance N's GCS port, and a ground station
there heard two vehicles)."""

import asyncio
import re
import socket
import sys
import time
from pathlib import Path

import pytest
from gcs_support import MavProxy
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from sitl_support import spawn, stop_all

from sim.wire.ports import API, GCS, HIL, ZENOH

pytestmark = pytest.mark.slow

INSTANCES = (0, 1, 2)
TIMEOUT_S = 120.0
QUIET_S = 3.5  # three heartbeats of every vehicle (1 Hz) after each client heard its own
TIDEHOLD_SITL = Path(sys.executable).with_name("tidehold-sitl")


def taken(protocol: str, port: int) -> bool:
    kind = socket.SOCK_DGRAM if protocol == "udp" else socket.SOCK_STREAM
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
    return False


def require_the_rule_ports_free() -> None:
    """The test runs on fixed ports, the rule's: below the range the OS hands out for port 0 (every other test
    asks for such free ports), so only a SITL or ground station running by hand can hold one. Then skip."""
    for n in INSTANCES:
        for name, p in {"HIL": HIL, "GCS": GCS, "API": API, "Zenoh": ZENOH}.items():
            if taken(p.protocol, p.of(n)):
                pytest.skip(f"{p.protocol} {p.of(n)} ({name} of instance {n}) is in use: is a SITL running?")


def other_vehicle(mavproxy: MavProxy, sysid: int, timeout_s: float) -> str | None:
    """A vehicle other than `sysid` that MAVProxy detected so far or detects within timeout_s, or None."""
    pattern = rf"Detected vehicle (?!{sysid}:)\d+:\d+"
    for line in mavproxy.output:
        if re.search(pattern, line):
            return line
    try:
        return mavproxy.expect(pattern, timeout_s).group(0)
    except AssertionError:
        return None


async def sysids(mavsdk: Mavsdk) -> set[int]:
    return {await system.get_system_id() for system in await mavsdk.get_systems()}


def test_three_instances_each_client_hears_its_own_vehicle_only(tmp_path):
    require_the_rule_ports_free()

    async def scenario() -> None:
        apis, proxies, launchers = {}, {}, {}
        try:
            for n in INSTANCES:  # the clients first: they listen where the vehicles will stream
                apis[n] = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
                await apis[n].add_any_connection(f"udpin://127.0.0.1:{API.of(n)}")
                (tmp_path / str(n)).mkdir()  # MAVProxy writes its logs where it runs
                proxies[n] = MavProxy(GCS.of(n), tmp_path / str(n))
            for n in INSTANCES:  # real time, light: the default vehicle steps once a second
                light = ("--headless", "--speedup", "1", "--controller", "lqr")
                launchers[n] = spawn([str(TIDEHOLD_SITL), "--instance", str(n), *light])
            for n in INSTANCES:
                system = await apis[n].first_autopilot(timeout_s=TIMEOUT_S)
                assert system is not None, f"MAVSDK on {API.of(n)} found no autopilot"
                assert await system.get_system_id() == n + 1
                await asyncio.to_thread(proxies[n].expect, rf"Detected vehicle {n + 1}:1 ", TIMEOUT_S)
            quiet_until = time.monotonic() + QUIET_S
            for n in INSTANCES:
                left = max(quiet_until - time.monotonic(), 0.1)
                assert await asyncio.to_thread(other_vehicle, proxies[n], n + 1, left) is None
                assert await sysids(apis[n]) == {n + 1}
            assert all(p.poll() is None for p in launchers.values())
        finally:
            stop_all(*launchers.values())
            for m in proxies.values():
                m.close()
            for mavsdk in apis.values():
                mavsdk.destroy()

    asyncio.run(scenario())
