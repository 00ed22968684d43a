"""Joystick buttons on the wire, as ArduSub maps them (ArduSub/joystick.cpp): MANUAL_CONTROL's `buttons` and
`buttons2` through BTNn_FUNCTION / BTNn_SFUNCTION with ArduSub's defaults, acting once per press; only from
the ground station SYSID_MYGCS. One real SITL (bluerov2-heavy, ArduSub identity) shared by the module."""

import pytest
from gcs_support import Client, Sitl, armed, ground_station

MANUAL, STABILIZE, ALT_HOLD, POSHOLD = 19, 0, 2, 16  # ArduSub custom modes
ARM_BUTTON, DISARM_BUTTON, SHIFT_BUTTON = 6, 4, 5  # ArduSub's defaults (Sub::default_js_buttons)
MODE_BUTTONS = {1: MANUAL, 2: ALT_HOLD, 3: STABILIZE}


@pytest.fixture(scope="module")
def gcs():
    """The pilot's ground station (system 255) on the module's SITL; each test leaves the buttons released."""
    with Sitl() as s, ground_station(s.gcs_port) as c:
        yield c


def press(c: Client, *buttons: int) -> None:
    """One MANUAL_CONTROL with these buttons held (16-31 in `buttons2`) and the sticks neutral."""
    bits = sum(1 << n for n in buttons)
    c.mav.manual_control_send(c.sysid, 0, 0, 500, 0, bits & 0xFFFF, bits >> 16)


def vehicle_heartbeat(c: Client, condition, timeout_s: float = 5.0):
    return c.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and condition(m), timeout_s)


def set_param(c: Client, name: str, value: float) -> None:
    assert c.set_param(name, value).param_value == value


def test_the_default_arm_and_disarm_buttons_act_on_a_press(gcs):
    press(gcs, ARM_BUTTON)
    vehicle_heartbeat(gcs, armed)
    press(gcs)
    press(gcs, DISARM_BUTTON)
    vehicle_heartbeat(gcs, lambda m: not armed(m))


def test_a_held_arm_toggle_toggles_once_per_press(gcs):
    """ArduSub's arm_toggle held would toggle at every message; here it acts on the press only."""
    set_param(gcs, "BTN15_FUNCTION", 2)  # arm_toggle on a button ArduSub leaves free
    gcs.statustexts.clear()
    press(gcs, 15)
    vehicle_heartbeat(gcs, armed)
    for _ in range(30):  # held over three seconds of the vehicle's telemetry
        gcs.wait("LOCAL_POSITION_NED")
        press(gcs, 15)
    assert armed(vehicle_heartbeat(gcs, lambda m: True))
    assert gcs.statustexts.count("Armed") == 1 and "Disarmed" not in gcs.statustexts, gcs.statustexts
    press(gcs)  # released, then pressed again
    press(gcs, 15)
    vehicle_heartbeat(gcs, lambda m: not armed(m))
    set_param(gcs, "BTN15_FUNCTION", 0)


def test_mode_buttons_change_the_mode_shift_and_buttons2_included(gcs):
    for button, mode in MODE_BUTTONS.items():
        press(gcs, button)
        vehicle_heartbeat(gcs, lambda m, mode=mode: m.custom_mode == mode)
        press(gcs)
    set_param(gcs, "BTN1_SFUNCTION", 8)  # shift + button 1: POSHOLD instead of MANUAL
    press(gcs, SHIFT_BUTTON)
    press(gcs, SHIFT_BUTTON, 1)
    vehicle_heartbeat(gcs, lambda m: m.custom_mode == POSHOLD)
    press(gcs)
    set_param(gcs, "BTN20_FUNCTION", 7)  # a button of buttons2: depth hold
    press(gcs, 20)
    vehicle_heartbeat(gcs, lambda m: m.custom_mode == ALT_HOLD)
    press(gcs, 7, 9, 11, 14)  # mount, camera tilt, gain, lights: nothing here
    assert gcs.absent("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode != ALT_HOLD, 1.5)
    press(gcs)
    set_param(gcs, "BTN1_SFUNCTION", 0)
    set_param(gcs, "BTN20_FUNCTION", 0)


def test_a_strangers_buttons_do_nothing(gcs):
    """As its sticks: MANUAL_CONTROL from a system other than SYSID_MYGCS is ignored, buttons and all."""
    try:
        gcs.mav.srcSystem = 254
        press(gcs, ARM_BUTTON)
        gcs.wait_text("Pilot input from 254 ignored: SYSID_MYGCS 255", 5)
        press(gcs)
        press(gcs, ARM_BUTTON)
        assert gcs.absent("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and armed(m), 2)
    finally:
        gcs.mav.srcSystem = 255
    press(gcs, ARM_BUTTON)  # the same press from the pilot's ground station arms
    vehicle_heartbeat(gcs, armed)
    press(gcs)


@pytest.mark.parametrize("value", [14, 112, -1, 2.5])
def test_a_value_that_is_no_button_function_is_refused(gcs, value):
    """AP_JSButton's values only: 14-20 are reserved, 111 is the last."""
    before = gcs.set_param("BTN0_FUNCTION", 0).param_value
    gcs.statustexts.clear()
    echo = gcs.set_param("BTN0_FUNCTION", value)
    assert echo.param_value == before == 0
    assert gcs.wait_text("BTN0_FUNCTION:", 5) in (
        "BTN0_FUNCTION: 14 is not one of its values",
        "BTN0_FUNCTION: out of range 0..111",
        "BTN0_FUNCTION: must be a whole number",
    )
