"""The ground-side client (`gcs.client.VehicleLink`) against real SITLs: what each request comes to, with the
vehicle's reason for a refusal and the names of the result codes; modes by the identity's names (ArduSub and
PX4); a signed link served and an unsigned one not; the GCS heartbeat that keeps the vehicle out of its GCS
failsafe; what is not a connection refused."""

import math

import pytest
from gcs_support import Sitl, free_udp_port, mavlink

from gcs.client import RefusedError, VehicleLink
from sim.wire.mission_items import Item
from sim.wire.names import Mode

KEY = bytes(range(32))


@pytest.fixture(scope="module")
def sitl():
    with Sitl(autopilot_args=("--controller", "lqr")) as s:
        yield s


@pytest.fixture
def link(sitl):
    with VehicleLink(f"udpin:127.0.0.1:{sitl.gcs_port}") as link:
        v = link.wait_vehicle(30)
        assert v is not None
        assert link.wait(v.sysid, "LOCAL_POSITION_NED", 30) is not None  # the sim's state flows: it can arm
        yield link, v
        link.arm(v.sysid, False)


def test_the_vehicle_is_tracked_and_modes_go_by_the_identity_names(link):
    link, v = link
    assert (v.identity.name, v.sysid) == ("ardusub", 1)
    assert (
        v.mode_named("poshold") is Mode.POSITION_HOLD and v.mode_named("POSITION_HOLD") is Mode.POSITION_HOLD
    )
    assert v.mode_named("OFFBOARD") is None  # PX4's name, not ArduSub's
    assert link.set_mode(v.sysid, Mode.POSITION_HOLD).ok
    assert link.wait_state(v.sysid, lambda s: s.custom_mode == 16 and s.mode_name() == "POSHOLD", 3)
    assert link.alive(v.sysid)


def test_a_refused_command_names_its_result_and_the_vehicle_reason(link):
    link, v = link
    assert link.set_mode(v.sysid, Mode.POSITION_HOLD).ok
    assert link.arm(v.sysid, True).ok
    ack = link.command_int(  # DO_REPOSITION outside GUIDED and without the CHANGE_MODE flag: denied
        v.sysid,
        mavlink.MAV_CMD_DO_REPOSITION,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        (-1, 0, 0, math.nan),
        470001000,
        80001000,
        -5.0,
    )
    assert (ack.ok, ack.name, ack.short_name) == (False, "MAV_RESULT_DENIED", "DENIED")
    assert "not in GUIDED" in ack.reason
    assert link.vehicles[v.sysid].custom_mode == 16
    ack = link.command_long(v.sysid, mavlink.MAV_CMD_NAV_TAKEOFF)
    assert ack.name == "MAV_RESULT_UNSUPPORTED"


def test_parameters_are_checked_by_their_echo(link):
    link, v = link
    assert link.param_set(v.sysid, "SMC_RHO", 0.5).accepted
    echo = link.param_set(v.sysid, "SMC_RHO", 500.0)
    assert (echo.accepted, echo.value) == (False, pytest.approx(0.5))
    assert "SMC_RHO" in echo.reason and "out of range" in echo.reason
    assert link.param_read(v.sysid, "SMC_RHO").value == pytest.approx(0.5)
    ctrl = link.param_read(v.sysid, "CTRL_TYPE")
    assert ctrl.kind == mavlink.MAV_PARAM_TYPE_INT32
    with pytest.raises(RefusedError, match="whole numbers"):
        link.param_set(v.sysid, "CTRL_TYPE", 1.5)
    with pytest.raises(RefusedError, match="NO_SUCH_PARAM: unknown"):
        link.param_read(v.sysid, "NO_SUCH_PARAM")
    names = [p.name for p in link.param_list(v.sysid)]
    assert names[0] == "CTRL_TYPE" and "SMC_RHO" in names and len(names) == ctrl.count


def test_a_refused_mission_names_its_code_and_the_stored_one_stays(link):
    link, v = link
    home = Item(mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 0, 0, 0)
    near = Item(mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0.5, 0, 0, 20000, 10000, 5.0)
    assert link.mission_upload(v.sysid, [home, near]).ok
    far = Item(  # 9° north of the origin (47°, 8°): beyond FENCE_RADIUS
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        0,
        1,
        0,
        0,
        56 * 10**7,
        8 * 10**7,
        -10.0,
    )
    ack = link.mission_upload(v.sysid, [home, far])
    assert (ack.ok, ack.name) == (False, "MAV_MISSION_INVALID_PARAM5_X")
    assert "FENCE_RADIUS" in ack.reason
    items, current = link.mission_download(v.sysid)
    assert items[1] == near and current == 1


def test_the_gcs_heartbeat_is_heard_as_the_vehicle_ground_station(sitl):
    """A second client (on the api port, no heartbeat of its own) arms with FS_GCS_ENABLE 1 (warn only): the
    GCS failsafe starts once the link it heard closes, and the link's heartbeat ends it when it comes
    back (FS_GCS_TIMEOUT is in sim seconds: at the SITL's speed-up a 1 Hz heartbeat cannot hold it off, so its
    end is what shows the heartbeat arriving)."""
    with VehicleLink(f"udpin:127.0.0.1:{sitl.api_port}", heartbeat=False) as watcher:
        v = watcher.wait_vehicle(30)
        assert v is not None
        with VehicleLink(f"udpin:127.0.0.1:{sitl.gcs_port}") as gcs:
            assert gcs.wait(v.sysid, "HEARTBEAT", 5) is not None
            assert gcs.wait(v.sysid, "HEARTBEAT", 5) is not None  # a heartbeat period: ours was sent
        assert watcher.param_set(v.sysid, "FS_GCS_ENABLE", 1).accepted
        assert watcher.param_set(v.sysid, "FS_GCS_TIMEOUT", 1.0).accepted
        assert watcher.set_mode(v.sysid, Mode.POSITION_HOLD).ok
        with watcher.inbox(v.sysid, "STATUSTEXT") as texts:
            assert watcher.arm(v.sysid, True).ok
            assert texts.next(10, lambda m: m.text == "GCS failsafe: no heartbeat for 1 s, warn only")
            with VehicleLink(f"udpin:127.0.0.1:{sitl.gcs_port}"):
                assert texts.next(10, lambda m: m.text == "GCS Failsafe Cleared")
        assert watcher.arm(v.sysid, False).ok
        assert watcher.param_set(v.sysid, "FS_GCS_TIMEOUT", 5.0).accepted
        assert watcher.param_set(v.sysid, "FS_GCS_ENABLE", 2).accepted


def test_a_signed_link_is_served_and_an_unsigned_one_is_not(tmp_path):
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    with Sitl(autopilot_args=("--signing-key-file", str(key_file))) as sitl:
        with VehicleLink(f"udpin:127.0.0.1:{sitl.gcs_port}", KEY) as signed:
            v = signed.wait_vehicle(30)
            assert v is not None and v.heartbeat.get_signed()
            assert signed.arm(v.sysid, False).ok
        with VehicleLink(f"udpin:127.0.0.1:{sitl.api_port}") as unsigned:  # it reads the signed frames
            v = unsigned.wait_vehicle(30)
            with pytest.raises(TimeoutError, match="no answer to command 400"):
                unsigned.arm(v.sysid, False)


def test_px4_modes_by_their_names():
    with (
        Sitl(autopilot_args=("--identity", "px4")) as sitl,
        VehicleLink(f"udpin:127.0.0.1:{sitl.gcs_port}") as link,
    ):
        v = link.wait_vehicle(30)
        assert v.identity.name == "px4"
        assert v.mode_named("OFFBOARD") is Mode.GUIDED and v.mode_named("GUIDED") is Mode.GUIDED
        assert link.set_mode(v.sysid, Mode.GUIDED).ok  # main mode 6 as DO_SET_MODE param2
        assert link.wait_state(v.sysid, lambda s: s.custom_mode == 6 << 16 and s.mode_name() == "OFFBOARD", 3)


def test_bad_urls_are_refused():
    for url in ("tcp:127.0.0.1:5760", "udpin:127.0.0.1", "udpout::14550", "udpin:127.0.0.1:99999"):
        with pytest.raises(ValueError, match="udpin:HOST:PORT or udpout:HOST:PORT"):
            VehicleLink(url)
    with VehicleLink(f"udpin:127.0.0.1:{free_udp_port()}") as link:
        assert link.wait_vehicle(0.3) is None
