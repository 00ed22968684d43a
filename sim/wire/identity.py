"""Identity profiles: how the autopilot presents itself to ground stations.

The identity decides HEARTBEAT.autopilot, the custom-mode encoding of the internal modes, the encoding of
integer parameters and whether mission item 0 is the home position. `ardusub` (the default) is what MAVProxy,
pymavlink and QGroundControl know for a submarine; `px4` is what MAVSDK needs to switch to offboard mode.
"""

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from sim.wire.names import Mode

__all__ = ["IDENTITIES", "Identity"]

# MAV_STANDARD_MODE of the internal modes (the Standard Modes protocol); the others are non-standard (0).
STANDARD_MODES = {
    Mode.POSITION_HOLD: mavlink.MAV_STANDARD_MODE_POSITION_HOLD,
    Mode.DEPTH_HOLD: mavlink.MAV_STANDARD_MODE_ALTITUDE_HOLD,
    Mode.AUTO: mavlink.MAV_STANDARD_MODE_MISSION,
    Mode.CIRCLE: mavlink.MAV_STANDARD_MODE_ORBIT,
    Mode.SURFACE: mavlink.MAV_STANDARD_MODE_LAND,
}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's custom_mode word: main mode in byte 2, sub mode in byte 3."""
    return (main << 16) | (sub << 24)


@dataclass(frozen=True)
class Identity:
    """One profile.

    autopilot : MAV_AUTOPILOT of the heartbeat
    modes : internal mode → (custom_mode, name) that the heartbeat reports
    aliases : further custom_mode words that select an internal mode (e.g. PX4's AUTO.LOITER, MAVSDK's hold)
    bytewise_ints : integer parameters travel as their int32 bits in the float (PX4), not cast (ArduPilot)
    home_item : mission item 0 is the home position (ArduPilot), not a waypoint
    return_mode : the custom_mode word that asks to return home (PX4's AUTO.RTL: MAVSDK's return_to_launch)
    pilot_from_my_gcs : MANUAL_CONTROL only from system SYSID_MYGCS (ArduSub); PX4 takes any system's
    manual_control_is_heartbeat : SYSID_MYGCS's MANUAL_CONTROL keeps the GCS failsafe's count as its heartbeat
        does (ArduPilot's `GCS_MAVLINK::handle_manual_control`: `sysid_mygcs_seen`); PX4 counts heartbeats
    surfaced_is_landed : EXTENDED_SYS_STATE tells a sub holding at the surface ON_GROUND and one surfacing
        LANDING, as PX4's land detector tells a landed / landing vehicle (MAVSDK's in_air ends there);
        otherwise IN_AIR whenever armed (ArduSub)
    joystick_buttons : MANUAL_CONTROL's buttons run their BTNn_FUNCTION (ArduSub); PX4 has no such mapping
    surface_done_mode : the mode SURFACE hands over to at the surface (ArduSub's ALT_HOLD, ModeReason
        SURFACE_COMPLETE); None: SURFACE holds there (PX4's AUTO.LAND never changes mode on landing)
    """

    name: str
    autopilot: int
    modes: dict
    aliases: dict
    bytewise_ints: bool
    home_item: bool
    return_mode: int | None = None
    pilot_from_my_gcs: bool = False
    manual_control_is_heartbeat: bool = False
    surfaced_is_landed: bool = False
    joystick_buttons: bool = False
    surface_done_mode: Mode | None = None

    def custom_mode(self, mode: Mode) -> int:
        return self.modes[mode][0]

    def mode_name(self, mode: Mode) -> str:
        return self.modes[mode][1]

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        """The internal mode a custom_mode word selects (None: not one of ours)."""
        for mode, (number, _) in self.modes.items():
            if number == custom_mode:
                return mode
        return self.aliases.get(custom_mode)

    def mode_from_command(self, param2: float, param3: float) -> Mode | None:
        """The mode of MAV_CMD_DO_SET_MODE's custom main mode (param2) and sub mode (param3, PX4)."""
        custom = self.custom_from_command(param2, param3)
        return None if custom is None else self.mode_from_custom(custom)

    def custom_from_command(self, param2: float, param3: float) -> int | None:
        """The custom_mode word of MAV_CMD_DO_SET_MODE's param2 (and param3, PX4); None when malformed."""
        if not math.isfinite(param3):
            param3 = 0.0  # ArduPilot ignores the sub mode; some ground stations send NaN there
        if not math.isfinite(param2) or param2 != int(param2) or param3 != int(param3):
            return None
        main, sub = int(param2), int(param3)
        if not (0 <= main < 256 and 0 <= sub < 256):
            return None
        if self.bytewise_ints:
            return px4_custom_mode(main, sub)
        return main if sub == 0 else None

    def encode_int(self, value: int) -> float:
        """The PARAM_VALUE float carrying an integer parameter."""
        if self.bytewise_ints:
            return struct.unpack("<f", struct.pack("<i", int(value)))[0]
        return float(value)

    def decode_int(self, value: float) -> float:
        """The integer a PARAM_SET float carries (as a float: it is validated afterwards)."""
        if self.bytewise_ints:
            return float(struct.unpack("<i", struct.pack("<f", value))[0])
        return value

    @property
    def capabilities(self) -> int:
        """AUTOPILOT_VERSION capability bits: only what this link implements."""
        encode = (
            mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            if self.bytewise_ints
            else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        )
        return (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            | encode
        )


ARDUSUB = Identity(
    name="ardusub",
    autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={  # ArduSub/mode.h Mode::Number
        Mode.STABILIZE: (0, "STABILIZE"),
        Mode.DEPTH_HOLD: (2, "ALT_HOLD"),
        Mode.AUTO: (3, "AUTO"),
        Mode.GUIDED: (4, "GUIDED"),
        Mode.CIRCLE: (7, "CIRCLE"),
        Mode.SURFACE: (9, "SURFACE"),
        Mode.POSITION_HOLD: (16, "POSHOLD"),
        Mode.MANUAL: (19, "MANUAL"),
    },
    aliases={},
    bytewise_ints=False,
    home_item=True,
    pilot_from_my_gcs=True,  # GCS_MAVLINK_Sub::handle_message: "Only accept control from our gcs"
    manual_control_is_heartbeat=True,  # "a manual control message is considered to be a 'heartbeat'"
    joystick_buttons=True,  # ArduSub/joystick.cpp
    surface_done_mode=Mode.DEPTH_HOLD,  # ModeSurface::run: "Already at surface, hold depth at surface"
)

PX4_MAIN_MANUAL, PX4_MAIN_ALTCTL, PX4_MAIN_POSCTL, PX4_MAIN_AUTO = 1, 2, 3, 4
PX4_MAIN_OFFBOARD, PX4_MAIN_STABILIZED = 6, 7
PX4_SUB_AUTO_LOITER, PX4_SUB_AUTO_MISSION, PX4_SUB_AUTO_RTL, PX4_SUB_AUTO_LAND = 3, 4, 5, 6
PX4_SUB_POSCTL_ORBIT = 1

PX4 = Identity(
    name="px4",
    autopilot=mavlink.MAV_AUTOPILOT_PX4,
    modes={  # px4_custom_mode.h
        Mode.MANUAL: (px4_custom_mode(PX4_MAIN_MANUAL), "MANUAL"),
        Mode.DEPTH_HOLD: (px4_custom_mode(PX4_MAIN_ALTCTL), "ALTCTL"),
        Mode.POSITION_HOLD: (px4_custom_mode(PX4_MAIN_POSCTL), "POSCTL"),
        Mode.AUTO: (px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_MISSION), "MISSION"),
        Mode.GUIDED: (px4_custom_mode(PX4_MAIN_OFFBOARD), "OFFBOARD"),
        Mode.STABILIZE: (px4_custom_mode(PX4_MAIN_STABILIZED), "STABILIZED"),
        Mode.CIRCLE: (px4_custom_mode(PX4_MAIN_POSCTL, PX4_SUB_POSCTL_ORBIT), "ORBIT"),
        Mode.SURFACE: (px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND), "LAND"),
    },
    aliases={px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER): Mode.POSITION_HOLD},
    bytewise_ints=True,
    home_item=False,
    return_mode=px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_RTL),
    surfaced_is_landed=True,
)

IDENTITIES = {i.name: i for i in (ARDUSUB, PX4)}
