"""The link failsafes on the wire (a real SITL): a ground station whose heartbeat stops makes the armed
vehicle take FS_GCS_ENABLE's action after FS_GCS_TIMEOUT and say so, and sees the state when it comes back
and takes over; pilot input that stops with FS_PILOT_INPUT = 2 disarms."""

import pytest
from gcs_support import Client, Sitl, armed, ground_station, mavlink

GUIDED, MANUAL, ALT_HOLD = 4, 19, 2  # ArduSub custom modes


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


@pytest.mark.parametrize(("action", "text"), [(2, "disarm"), (3, "depth hold")])
def test_gcs_heartbeat_loss_runs_the_action_and_the_returning_gcs_takes_over(gcs, action, text):
    set_param(gcs, "FS_GCS_TIMEOUT", 1.0)
    set_param(gcs, "FS_GCS_ENABLE", action)
    gcs_heartbeat(gcs)  # a ground station is heard: from now on its silence counts
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == 0
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs_heartbeat(gcs)
    gcs.statustexts.clear()
    assert text in gcs.wait_text("GCS failsafe: no heartbeat for 1 s", 10)  # ... and then silence
    if action == 2:
        gcs.wait("HEARTBEAT", lambda m: vehicle(m) and not armed(m), 5)
    else:
        gcs.wait("HEARTBEAT", lambda m: vehicle(m) and armed(m) and m.custom_mode == ALT_HOLD, 5)
    gcs_heartbeat(gcs)
    gcs.wait_text("GCS failsafe cleared", 5)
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
    gcs.wait_text("Pilot input lost: disarmed", 5)
    gcs.wait("HEARTBEAT", lambda m: vehicle(m) and not armed(m), 5)
    set_param(gcs, "FS_PILOT_INPUT", 1)
