"""MAVProxy (headless, driven through its stdin as a user types) against a real SITL: mode names, parameters,
arming, GUIDED, and a mission loaded with `wp load` that the vehicle then flies in AUTO."""

import math
import time

import pytest
from gcs_support import Client, MavProxy, Sitl, mavlink

from autopilot.gcs_link.geodetic import Origin


@pytest.fixture(scope="module")
def sitl():
    with Sitl() as s:
        yield s


@pytest.fixture(scope="module")
def mavproxy(sitl, tmp_path_factory):
    m = MavProxy(sitl.gcs_port, tmp_path_factory.mktemp("mavproxy"))
    yield m
    m.close()


@pytest.fixture(scope="module")
def api(sitl):
    c = Client(sitl.api_port)
    yield c
    c.close()


def test_connects_with_ardusub_mode_names_and_fetches_parameters_fast(mavproxy):
    mavproxy.send("ftp set debug 1")  # so that MAVProxy says how its MAVFTP parameter download ended
    mavproxy.expect(r"Detected vehicle 1:1", 30)
    mavproxy.expect(r"Mode POSHOLD", 5)
    # A NAK, not ~11 s of unanswered retries, ends the MAVFTP attempt: the protocol's download follows at once
    mavproxy.expect(r"ftp open failed", 10)
    assert mavproxy.expect(r"Received (\d+) parameters( \(ftp\))?", 10).group(2) is None
    mavproxy.send("param show SMC*")
    assert float(mavproxy.expect(r"SMC_RHO\s+([-\d.e]+)").group(1)) > 0


def test_param_set_changes_the_vehicle(mavproxy, api):
    mavproxy.send("param set SMC_RHO 0.45")
    mavproxy.expect(r"Controller settings changed|SMC_RHO", 10)
    api.mav.param_request_read_send(api.sysid, 1, b"SMC_RHO", -1)
    assert api.wait("PARAM_VALUE", lambda m: m.param_id == "SMC_RHO").param_value == pytest.approx(0.45)


def test_mode_guided_and_arm_throttle(mavproxy, api):
    mavproxy.send("mode GUIDED")
    mavproxy.expect(r"GUIDED>|Mode GUIDED", 10)
    api.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == 4, 5)
    mavproxy.send("arm throttle")
    mavproxy.expect(r"(^|> )ARMED$", 10)  # the heartbeat's, after which MAVProxy checks ARMING_SKIPCHK
    mavproxy.send("param show ARMING_SKIPCHK")
    assert float(mavproxy.expect(r"ARMING_SKIPCHK\s+([-\d.]+)").group(1)) == 0
    assert not [line for line in mavproxy.output if "Arming checks disabled" in line]  # they are not
    api.wait(
        "HEARTBEAT",
        lambda m: m.get_srcComponent() == 1 and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        5,
    )


def test_wp_load_then_auto_flies_the_mission(mavproxy, api, tmp_path):
    api.drain()
    p = api.wait("LOCAL_POSITION_NED")
    origin = Origin(47.0, 8.0, 0.0)  # the ORIGIN_* defaults
    lat, lon, alt = origin.to_geodetic([p.x + 1.0, p.y + 0.5, p.z])
    plan = tmp_path / "plan.txt"
    plan.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t0\t1\n"  # ArduPilot's home item
        f"1\t0\t3\t16\t1\t0.4\t0\t0\t{lat:.9f}\t{lon:.9f}\t{alt:.3f}\t1\n"
    )
    mavproxy.send(f"wp load {plan}")
    mavproxy.expect(r"Loaded 2 waypoint", 15)
    deadline = time.monotonic() + 15
    while True:  # MAVProxy prints nothing when the upload ends: ask the vehicle until it has the mission
        api.mav.mission_request_list_send(api.sysid, 1, 0)
        if api.wait("MISSION_COUNT").count == 2:
            break
        assert time.monotonic() < deadline, "the mission never arrived"
    mavproxy.send("mode AUTO")
    api.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == 3, 10)
    api.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 1, 90)
    api.drain()
    here = api.wait("LOCAL_POSITION_NED")
    assert math.dist((here.x, here.y, here.z), (p.x + 1.0, p.y + 0.5, p.z)) < 0.6
