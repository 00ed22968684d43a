"""The link failsafes on the wire (a real SITL): a ground station whose heartbeat stops makes the armed
vehicle take FS_GCS_ENABLE's action after FS_GCS_TIMEOUT and say so, and sees the state when it comes back
and takes over (SYSID_MYGCS's MANUAL_CONTROL counts as its heartbeat); pilot input that stops with
FS_PILOT_INPUT = 2 disarms."""

import sys
import time
from pathlib import Path

import pytest
from gcs_support import Client, Sitl, armed, ground_station, mavlink

GUIDED, MANUAL, ALT_HOLD, SURFACE = 4, 19, 2, 9  # ArduSub custom modes


@pytest.fixture(scope="module")
def sitl():
    with Sitl(autopilot_args=("--controller", "lqr")) as s:
        yield s


@pytest.fixture
def gcs(sitl):
    with ground_station(sitl.gcs_port) as c:
        yield c


def set_param(c: Client, name: str, value: float) -> None:
    assert c.set_param(name, value).param_value == value


def gcs_heartbeat(c: Client) -> None:
    c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)


def vehicle(m) -> bool:
    return m.get_srcComponent() == 1


@pytest.mark.parametrize(
    ("action", "text", "mode"), [(2, "disarm", None), (3, "depth hold", ALT_HOLD), (4, "surface", SURFACE)]
)
def test_gcs_heartbeat_loss_runs_the_action_and_the_returning_gcs_takes_over(gcs, action, text, mode):
    set_param(gcs, "FS_GCS_TIMEOUT", 1.0)
    set_param(gcs, "FS_GCS_ENABLE", action)
    gcs_heartbeat(gcs)  # a ground station is heard: from now on its silence counts
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs_heartbeat(gcs)
    gcs.statustexts.clear()
    assert text in gcs.wait_text("GCS failsafe: no heartbeat for 1 s", 10)  # ... and then silence
    if mode is None:
        gcs.wait("HEARTBEAT", lambda m: vehicle(m) and not armed(m), 5)
    else:  # ArduSub's modes: ALT_HOLD, SURFACE
        gcs.wait("HEARTBEAT", lambda m: vehicle(m) and armed(m) and m.custom_mode == mode, 5)
    gcs_heartbeat(gcs)
    gcs.wait_text("GCS Failsafe Cleared", 5)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0  # it takes over
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.wait("HEARTBEAT", lambda m: vehicle(m) and armed(m) and m.custom_mode == GUIDED, 5)
    set_param(gcs, "FS_GCS_ENABLE", 0)


def test_pilot_input_loss_disarms_when_asked(gcs):
    set_param(gcs, "FS_PILOT_TMO_S", 0.5)
    set_param(gcs, "FS_PILOT_INPUT", 2)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, MANUAL).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.mav.manual_control_send(gcs.sysid, 0, 0, 500, 300, 0)  # then silence
    gcs.wait_text("Lost manual control", 5)
    gcs.wait("HEARTBEAT", lambda m: vehicle(m) and not armed(m), 5)
    set_param(gcs, "FS_PILOT_INPUT", 1)


def sticks_for(c: Client, sysid: int, seconds: float) -> None:
    """Neutral sticks from system `sysid` at 10 Hz for `seconds`, reading what arrives meanwhile."""
    c.mav.srcSystem, deadline = sysid, time.monotonic() + seconds
    while time.monotonic() < deadline:
        c.mav.manual_control_send(c.sysid, 0, 0, 500, 0, 0)
        c.recv(0.1)
    c.mav.srcSystem = 255


def test_sysid_mygcs_manual_control_counts_as_its_heartbeat():
    """As ArduPilot's GCS_MAVLINK::handle_manual_control (`sysid_mygcs_seen`): SYSID_MYGCS's MANUAL_CONTROL
    alone makes a ground station heard and keeps its failsafe quiet, and its silence runs FS_GCS_ENABLE's
    action; another system's sticks start no count. Its own SITL: no heartbeat heard before."""
    with Sitl(autopilot_args=("--controller", "lqr")) as sitl, ground_station(sitl.gcs_port) as gcs:
        set_param(gcs, "FS_GCS_TIMEOUT", 1.0)
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, MANUAL).result == 0
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        sticks_for(gcs, 254, 2.0)  # a stranger's, then twice the timeout of silence: no ground station heard
        assert gcs.absent("STATUSTEXT", lambda m: "GCS failsafe" in m.text, 2.0)
        gcs.wait("HEARTBEAT", lambda m: vehicle(m) and armed(m), 5)
        sticks_for(gcs, 255, 3.0)  # three timeouts long: SYSID_MYGCS heard, quiet
        assert not [t for t in gcs.statustexts if "GCS failsafe" in t]
        assert "disarm" in gcs.wait_text("GCS failsafe: no heartbeat for 1 s", 10)  # then silence
        gcs.wait("HEARTBEAT", lambda m: vehicle(m) and not armed(m), 5)


CONTROL_LOOPS = (
    mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_AHRS
)
RAISING_AUTOPILOT = Path(__file__).with_name("raising_autopilot.py")
WITH_THE_CONTROLLER = CONTROL_LOOPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK  # unhealthy while it faults


def test_a_raising_controller_latches_a_failsafe_reported_on_the_wire_until_the_operator_disarms():
    """A controller that raises at every step (tests/raising_autopilot.py): zero thrust, a CRITICAL
    STATUSTEXT, HEARTBEAT CRITICAL, SYS_STATUS's control loops and pre-arm check unhealthy while the sensors
    stay healthy (GPS fix kept); latched until the operator disarms, and again at the next arm."""
    sitl = Sitl()
    command = sitl.autopilot_command()
    sitl.autopilot_command = lambda: [sys.executable, str(RAISING_AUTOPILOT), *command[3:]]
    with sitl:
        gcs = Client(sitl.gcs_port)
        gcs.wait("LOCAL_POSITION_NED", timeout_s=30)
        status = gcs.wait("SYS_STATUS", timeout_s=5)
        assert status.onboard_control_sensors_health & WITH_THE_CONTROLLER == WITH_THE_CONTROLLER
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0
        for _ in range(2):  # the failsafe latches at every arm: the controller still raises
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
            text = gcs.wait_text("Failsafe: controller", 10)
            assert text == "Failsafe: controller raised FloatingPointError"
            for _ in range(2):  # latched: thrust zero, the operator decides
                hb = gcs.wait("HEARTBEAT", vehicle, 5)
                assert hb.system_status == mavlink.MAV_STATE_CRITICAL and armed(hb)
            status = gcs.wait("SYS_STATUS", timeout_s=5)
            assert status.onboard_control_sensors_health & WITH_THE_CONTROLLER == 0
            assert status.onboard_control_sensors_health & SENSORS == SENSORS
            assert gcs.wait("GPS_RAW_INT", timeout_s=5).fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
            servo = gcs.wait("SERVO_OUTPUT_RAW", timeout_s=5)
            assert [getattr(servo, f"servo{k}_raw") for k in range(1, 9)] == [1500] * 8  # zero thrust
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == 0
            gcs.wait_text("Failsafe cleared: disarmed", 5)
            gcs.wait("HEARTBEAT", lambda m: vehicle(m) and m.system_status == mavlink.MAV_STATE_STANDBY, 5)
            status = gcs.wait("SYS_STATUS", timeout_s=5)
            assert status.onboard_control_sensors_health & WITH_THE_CONTROLLER == WITH_THE_CONTROLLER
        gcs.close()
