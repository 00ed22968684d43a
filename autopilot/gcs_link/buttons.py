"""The joystick's buttons, as ArduSub maps them (`ArduSub/joystick.cpp`, `libraries/AP_JSButton`).

MANUAL_CONTROL carries 32 buttons: `buttons` (0-15) and `buttons2` (16-31). Button n runs the function
BTNn_FUNCTION, or BTNn_SFUNCTION while a button whose function is shift is held; the values are
AP_JSButton's and the defaults ArduSub's (`Sub::default_js_buttons`: 1 manual, 2 depth hold, 3 stabilize,
4 disarm, 5 shift, 6 arm, ...; 16-31 none). A function runs once, when its button is pressed: its bit set
where the previous MANUAL_CONTROL taken had it clear. ArduSub calls its handler at every message while a
button is held and lets each function decide; for arm, disarm and the modes that is the same as once, but
its arm_toggle would toggle at every message (the comment there says "only act upon pressing button and
ignore holding"), and a held mode button would undo a failsafe's mode change: here each acts once per press.

Tidehold runs arm_toggle, arm, disarm, mode_manual, mode_stabilize, mode_depth_hold (ALT_HOLD),
mode_poshold, mode_auto, mode_circle and mode_guided, through the core's requests (refusals told as any
other). The other functions are valid values that do nothing: the hardware Tidehold does not simulate
(mount, camera, lights, relays, servos, scripts, custom), the modes it has not (ACRO, SURFTRAK) and the
pilot settings it has not (gain steps: no JS_GAIN; trims, input hold, roll/pitch control). ArduSub has no
button for SURFACE.
"""

from collections.abc import Callable

from sim.wire.names import Mode

__all__ = ["BUTTONS", "DEFAULTS", "FUNCTIONS", "Buttons"]

BUTTONS = 32
RELAY, SERVO = ("on", "off", "toggle"), ("inc", "dec", "min", "max", "center")
SERVO_HELD = ("min_momentary", "max_momentary", "min_toggle", "max_toggle")
FUNCTIONS = {  # AP_JSButton's values (BTNn_FUNCTION's @Values)
    0: "disabled", 1: "shift", 2: "arm_toggle", 3: "arm", 4: "disarm",
    5: "mode_manual", 6: "mode_stabilize", 7: "mode_depth_hold", 8: "mode_poshold", 9: "mode_auto",
    10: "mode_circle", 11: "mode_guided", 12: "mode_acro", 13: "mode_surftrak",
    21: "mount_center", 22: "mount_tilt_up", 23: "mount_tilt_down", 24: "camera_trigger",
    25: "camera_source_toggle", 26: "mount_pan_right", 27: "mount_pan_left",
    31: "lights1_cycle", 32: "lights1_brighter", 33: "lights1_dimmer",
    34: "lights2_cycle", 35: "lights2_brighter", 36: "lights2_dimmer",
    41: "gain_toggle", 42: "gain_inc", 43: "gain_dec", 44: "trim_roll_inc", 45: "trim_roll_dec",
    46: "trim_pitch_inc", 47: "trim_pitch_dec", 48: "input_hold_set", 49: "roll_pitch_toggle",
    **{51 + 3 * r + i: f"relay_{r + 1}_{kind}" for r in range(3) for i, kind in enumerate(RELAY)},
    **{61 + 5 * s + i: f"servo_{s + 1}_{kind}" for s in range(3) for i, kind in enumerate(SERVO)},
    **{76 + 4 * s + i: f"servo_{s + 1}_{kind}" for s in range(3) for i, kind in enumerate(SERVO_HELD)},
    **{91 + i: f"custom_{i + 1}" for i in range(6)},
    101: "relay_4_on", 102: "relay_4_off", 103: "relay_4_toggle",
    **{104 + r: f"relay_{r + 1}_momentary" for r in range(4)},
    **{108 + i: f"script_{i + 1}" for i in range(4)},
}  # fmt: skip
SHIFT, ARM_TOGGLE, ARM, DISARM = 1, 2, 3, 4
MODES = {
    5: Mode.MANUAL,
    6: Mode.STABILIZE,
    7: Mode.DEPTH_HOLD,
    8: Mode.POSITION_HOLD,
    9: Mode.AUTO,
    10: Mode.CIRCLE,
    11: Mode.GUIDED,
}
# (function, shifted function) of buttons 0-15 (`Sub::default_js_buttons`); 16-31: none
DEFAULTS = (
    (0, 0), (5, 0), (7, 0), (6, 0),
    (4, 0), (1, 0), (3, 0), (21, 0),
    (48, 0), (23, 27), (22, 26), (42, 47),
    (43, 46), (33, 45), (32, 44), (0, 0),
    *((0, 0),) * 16,
)  # fmt: skip


class Buttons:
    """The buttons held at the pilot's last MANUAL_CONTROL, so that only presses act."""

    def __init__(self):
        self.held = 0  # bit n: button n

    def update(self, core, held: int, value: Callable[[str], float]) -> None:
        """The buttons `held` by one MANUAL_CONTROL taken from the pilot: each newly pressed one runs its
        function on `core` (its BTNn_SFUNCTION while a shift button is held), as the parameters' `value`
        give them."""
        held &= (1 << BUTTONS) - 1
        pressed, self.held = held & ~self.held, held
        if not pressed:
            return
        down = [n for n in range(BUTTONS) if held >> n & 1]
        shift = any(value(f"BTN{n}_FUNCTION") == SHIFT for n in down)
        for n in down:
            if pressed >> n & 1:
                run(core, int(value(f"BTN{n}_{'SFUNCTION' if shift else 'FUNCTION'}")))


def run(core, function: int) -> None:
    """One button function on the core (those Tidehold has no part for do nothing)."""
    if function == DISARM or (function == ARM_TOGGLE and core.armed):
        core.disarm()
    elif function in (ARM_TOGGLE, ARM):
        core.arm()
    elif function in MODES:
        core.set_mode(MODES[function])
