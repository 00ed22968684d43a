"""Mission items as MISSION_ITEM_INT carries them, and whether Tidehold can fly one.

The commands ArduSub flies (`autopilot.gcs_link.mission_plan` tells what each does). Items with a location
are in `MAV_FRAME_LOCAL_NED` (x, y in m × 1e4, z down [m], as the MISSION_ITEM_INT definition says) or a
global frame (x, y degE7; z altitude AMSL [m], or above home, i.e. minus the depth, in the relative-altitude
frames). `MAV_CMD_NAV_WAYPOINT`: param1 hold time [s], param2 acceptance radius [m] (0: WP_RADIUS_M), param4
yaw [deg] (NaN: keep the yaw).
"""

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "ABSOLUTE_ALT_FRAMES",
    "FENCE",
    "GLOBAL_SCALE",
    "LOCAL_SCALE",
    "MISSION",
    "RALLY",
    "RELATIVE_ALT_FRAMES",
    "Item",
    "xy_scale",
]

MISSION, FENCE, RALLY = (
    mavlink.MAV_MISSION_TYPE_MISSION,
    mavlink.MAV_MISSION_TYPE_FENCE,
    mavlink.MAV_MISSION_TYPE_RALLY,
)
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT x, y of local frames: m × 1e4
GLOBAL_SCALE = 1e7  # degE7
ABSOLUTE_ALT_FRAMES = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
RELATIVE_ALT_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, *ABSOLUTE_ALT_FRAMES, *RELATIVE_ALT_FRAMES)  # the ones we fly
LOCATION_COMMANDS = frozenset(
    {  # items whose x, y, z are a location
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_LAND,
    }
)
OTHER_COMMANDS = frozenset(
    {  # items without a location (DO_SET_HOME's is read only when param1 is 0)
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink.MAV_CMD_DO_CHANGE_SPEED,
        mavlink.MAV_CMD_CONDITION_DELAY,
        mavlink.MAV_CMD_CONDITION_YAW,
        mavlink.MAV_CMD_DO_JUMP,
        mavlink.MAV_CMD_DO_SET_HOME,
    }
)
GLOBAL_FRAMES = frozenset(
    {
        *ABSOLUTE_ALT_FRAMES,
        *RELATIVE_ALT_FRAMES,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
LOCAL_FRAMES = frozenset(  # x, y in metres
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)


def xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT's x, y per degree (global frames) or metre (local frames); 1 for other frames."""
    return GLOBAL_SCALE if frame in GLOBAL_FRAMES else LOCAL_SCALE if frame in LOCAL_FRAMES else 1.0


@dataclass(frozen=True)
class Item:
    """A mission item as MISSION_ITEM_INT carries it (x, y integers scaled by the frame)."""

    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1

    @staticmethod
    def from_message(msg) -> "Item":
        """From MISSION_ITEM_INT, or MISSION_ITEM (float x, y: scaled here)."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            x, y = (round(v * xy_scale(msg.frame)) if math.isfinite(v) else 0 for v in (x, y))
        return Item(
            msg.frame,
            msg.command,
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            x,
            y,
            msg.z,
            msg.autocontinue,
        )

    def check(self) -> int:
        """MAV_MISSION_RESULT of this item: ACCEPTED, or the reason it cannot be flown (each command's own
        parameters are checked when the plan is compiled)."""
        if self.command in OTHER_COMMANDS and not (
            self.command == mavlink.MAV_CMD_DO_SET_HOME and self.param1 == 0
        ):
            return mavlink.MAV_MISSION_ACCEPTED
        if self.command not in LOCATION_COMMANDS | {mavlink.MAV_CMD_DO_SET_HOME}:
            return mavlink.MAV_MISSION_UNSUPPORTED
        if self.frame not in FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        if not (math.isfinite(self.param1) and self.param1 >= 0):
            return mavlink.MAV_MISSION_INVALID_PARAM1
        if not (math.isfinite(self.param2) and self.param2 >= 0):
            return mavlink.MAV_MISSION_INVALID_PARAM2
        if math.isinf(self.param3):
            return mavlink.MAV_MISSION_INVALID_PARAM3
        if math.isinf(self.param4):
            return mavlink.MAV_MISSION_INVALID_PARAM4
        if self.frame != mavlink.MAV_FRAME_LOCAL_NED:
            if abs(self.x) > 90 * GLOBAL_SCALE:
                return mavlink.MAV_MISSION_INVALID_PARAM5_X
            if abs(self.y) > 180 * GLOBAL_SCALE:
                return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(self.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7
        return mavlink.MAV_MISSION_ACCEPTED

    def message(
        self, target: tuple[int, int], seq: int, current: bool, mission_type: int = MISSION
    ) -> mavlink.MAVLink_mission_item_int_message:
        return mavlink.MAVLink_mission_item_int_message(
            *target,
            seq,
            self.frame,
            self.command,
            int(current),
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            mission_type,
        )
