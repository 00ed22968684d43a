"""The link's failsafes, as ArduSub's (`ArduSub/failsafe.cpp`): the ground station's and the pilot's input.

The ground-station failsafe (`failsafe_gcs_check`): once a ground station has been heard, FS_GCS_TIMEOUT
seconds without a GCS heartbeat while armed runs FS_GCS_ENABLE's action once (0 disabled, 1 warn only, 2
disarm, 3 depth hold: ALT_HOLD, or disarm when it is refused (no depth), 4 surface: SURFACE, as ArduSub's),
and says so; a heartbeat ends it ("GCS
Failsafe Cleared", what ArduSub's autotest waits for), and the returning ground station sees the state the
action left (disarmed, or the mode) and takes over from there.

Only heartbeats of MAV_TYPE_GCS from system SYSID_MYGCS (default 255: MAVProxy, QGroundControl, the web GCS)
count, as in ArduSub, and under the ArduSub identity its MANUAL_CONTROL too (`sim.wire.identity`).
Difference: the loss is told once, with the action (ArduSub: "MYGCS: 255, heartbeat lost" every 30 s while
it lasts, and the action's own texts).

The pilot input failsafe (`failsafe_pilot_input_check`): once MANUAL_CONTROL has been heard, FS_PILOT_TMO_S
seconds of silence set the sticks neutral (whatever FS_PILOT_INPUT says: a difference, ArduSub's check does
nothing at 0) and, FS_PILOT_INPUT not 0, run its action once: "Lost manual control", and with 2 disarm. As
in ArduSub the action waits while FS_PILOT_INPUT is 0, so enabling it during the silence runs it then; the
next MANUAL_CONTROL starts it all again.
"""

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sim.wire.names import Mode

__all__ = ["ACTIONS", "MESSAGE_HANDLERS", "GcsFailsafe", "PilotFailsafe", "gcs_heard"]

DISABLED, WARN, DISARM, DEPTH_HOLD, SURFACE = range(5)  # FS_GCS_ENABLE; FS_PILOT_INPUT's 0, 1, 2 alike
ACTIONS = {DISABLED: "off", WARN: "warn only", DISARM: "disarm", DEPTH_HOLD: "depth hold", SURFACE: "surface"}


class GcsFailsafe:
    """Heartbeats and the action: the link calls `heard` on each GCS heartbeat and `check` on its timer."""

    def __init__(self):
        self.last_heartbeat_s: float | None = None  # None: no ground station heard yet
        self.active = False

    def heard(self, now_s: float) -> str | None:
        """A GCS heartbeat; the text to tell when it ends a failsafe."""
        self.last_heartbeat_s = now_s
        if not self.active:
            return None
        self.active = False
        return "GCS Failsafe Cleared"

    def check(self, core, action: int, timeout_s: float, now_s: float) -> str | None:
        """Run `action` on `core` once the silence passes timeout_s while armed; the text to tell, or None."""
        if (
            action == DISABLED
            or self.active
            or self.last_heartbeat_s is None
            or now_s - self.last_heartbeat_s <= timeout_s
            or not core.armed
        ):
            return None
        self.active = True
        if action == DISARM:
            core.disarm()
        elif action == DEPTH_HOLD and not core.set_mode(Mode.DEPTH_HOLD).ok:
            core.disarm()  # as ArduSub when ALT_HOLD is refused (GCS_FAILSAFE_HOLDFAILED): no depth
        elif action == SURFACE:
            core.set_mode(Mode.SURFACE)
        return f"GCS failsafe: no heartbeat for {timeout_s:g} s, {ACTIONS.get(action, 'warn only')}"


class PilotFailsafe:
    """The joystick's silence: the link calls `heard` on each MANUAL_CONTROL taken, `check` on its timer."""

    def __init__(self):
        self.last_input_s: float | None = None  # None: no joystick heard yet
        self.active = False  # the action has run since the joystick was last heard

    def heard(self, now_s: float) -> None:
        self.last_input_s = now_s
        self.active = False

    def check(self, core, action: int, timeout_s: float, now_s: float) -> str | None:
        """Once the silence passes timeout_s: neutral sticks, and `action` on `core` once; the text to tell,
        or None."""
        if self.last_input_s is None or now_s - self.last_input_s <= timeout_s:
            return None
        if np.any(core.manual_input):
            core.set_manual_input(0.0, 0.0, 0.0, 0.0)
        if action == DISABLED or self.active:
            return None
        self.active = True
        if action == DISARM and core.armed:
            core.disarm()
        return "Lost manual control"


def gcs_heard(link, now_s: float) -> None:
    """The ground station SYSID_MYGCS heard: its silence ends, and a failsafe it ends is told."""
    back = link.gcs_failsafe.heard(now_s)
    if back:
        link.statustext(mavlink.MAV_SEVERITY_NOTICE, back)


def on_heartbeat(link, peer, msg, now_s: float) -> None:
    """A HEARTBEAT of the ground station SYSID_MYGCS ends the GCS failsafe's silence."""
    if msg.type == mavlink.MAV_TYPE_GCS and msg.get_srcSystem() == link.params.value("SYSID_MYGCS"):
        gcs_heard(link, now_s)


MESSAGE_HANDLERS = {"HEARTBEAT": on_heartbeat}
