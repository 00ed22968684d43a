"""COMMAND_LONG / COMMAND_INT: what each supported MAV_CMD does and the MAV_RESULT it answers; and SET_MODE.

A command handler takes the link (`.core`, `.identity`, `.mission`, `.set_interval(peer, msg_id, us)`,
`.refuse(text)`) , the requesting peer and the seven parameters (COMMAND_INT's x, y as numbers), and returns
(MAV_RESULT, messages to send to the requester after the COMMAND_ACK). Anything else is UNSUPPORTED. The
link's message handlers (`MESSAGE_HANDLERS`) answer each command with its COMMAND_ACK, then those messages.
"""

import math

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20 import development

from autopilot.gcs_link import guided, nav_commands, streams
from sim.wire.identity import STANDARD_MODES
from sim.wire.names import Mode

__all__ = ["MESSAGE_HANDLERS", "handle_command"]

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED


def _core_result(result) -> int:
    return ACCEPTED if result.ok else FAILED


def arm_disarm(link, peer, p):
    if p[0] == 1:
        return _core_result(link.core.arm()), []
    if p[0] == 0:
        return _core_result(link.core.disarm()), []
    link.refuse(f"Arm/disarm: param1 must be 0 or 1, not {p[0]:g}")
    return DENIED, []


def do_set_mode(link, peer, p):
    if not math.isfinite(p[0]) or not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        link.refuse("Set mode: only custom modes are supported")
        return DENIED, []
    home = link.identity.return_mode
    if home is not None and link.identity.custom_from_command(p[1], p[2]) == home:
        return nav_commands.return_to_launch(link, peer, p)  # PX4's AUTO.RTL: home, in GUIDED
    mode = link.identity.mode_from_command(p[1], p[2])
    if mode is None:
        link.refuse(f"Set mode: unknown mode {p[1]:g}/{p[2]:g}")
        return DENIED, []
    return _core_result(link.core.set_mode(mode)), []


def do_set_standard_mode(link, peer, p):
    modes = [m for m, standard in STANDARD_MODES.items() if standard == p[0]]
    if not modes:
        link.refuse(f"Set mode: standard mode {p[0]:g} unsupported")
        return DENIED, []
    return _core_result(link.core.set_mode(modes[0])), []


def request_message(link, peer, p):
    msg_id = int(p[0]) if math.isfinite(p[0]) else -1
    if msg_id == development.MAVLINK_MSG_ID_AVAILABLE_MODES:
        messages = streams.available_modes(link)
        index = int(p[1]) if math.isfinite(p[1]) else -1
        if index == 0:
            return ACCEPTED, messages
        if 1 <= index <= len(messages):
            return ACCEPTED, [messages[index - 1]]
        return DENIED, []
    builder = streams.BUILDERS.get(msg_id)
    if builder is None:
        return UNSUPPORTED, []
    message = builder(link)
    return (ACCEPTED, [message]) if message is not None else (TEMPORARILY_REJECTED, [])


def set_message_interval(link, peer, p):
    msg_id = int(p[0]) if math.isfinite(p[0]) else -1
    if msg_id not in streams.BUILDERS:
        return UNSUPPORTED, []
    interval_us = p[1]
    if not math.isfinite(interval_us) or (interval_us < 0 and interval_us != -1):
        link.refuse(f"Message interval {interval_us:g} us invalid")
        return DENIED, []
    link.set_interval(peer, msg_id, interval_us)
    return ACCEPTED, []


def get_message_interval(link, peer, p):
    msg_id = int(p[0]) if math.isfinite(p[0]) else -1
    if msg_id not in streams.BUILDERS:
        return UNSUPPORTED, []
    interval_s = peer.intervals_s.get(msg_id)
    interval_us = -1 if interval_s is None else round(interval_s * 1e6)
    return ACCEPTED, [mavlink.MAVLink_message_interval_message(msg_id, interval_us)]


def get_home_position(link, peer, p):
    return ACCEPTED, [streams.home_position(link)]


def autopilot_capabilities(link, peer, p):
    return ACCEPTED, [streams.autopilot_version(link)]


def mission_start(link, peer, p):
    """Fly the mission in AUTO, from item param1 when given (0 and the home item: from the first waypoint)."""
    first = 0.0 if math.isnan(p[0]) else p[0]  # NaN: not given
    if not math.isfinite(first) or first != int(first):
        return DENIED, []
    if first:
        index = link.mission.waypoint_of(max(int(first), link.mission.seq_offset))
        if index is None or not link.core.set_mission_current(index).ok:
            return DENIED, []
    return _core_result(link.core.set_mode(Mode.AUTO)), []


def set_mission_current(link, peer, p):
    index = link.mission.waypoint_of(int(p[0])) if math.isfinite(p[0]) and p[0] == int(p[0]) else None
    if index is None or not link.core.set_mission_current(index).ok:
        return DENIED, []
    return ACCEPTED, [streams.mission_current(link)]


def reboot(link, peer, p):
    """PREFLIGHT_REBOOT_SHUTDOWN p1 1: restart the autopilot, refused while armed (as ArduPilot). The process
    stops with REBOOT_EXIT_CODE and tidehold-sitl starts it again; parameters and mission are in their files.
    """
    if p[0] != 1:
        return UNSUPPORTED, []
    if link.core.armed:
        link.refuse("Reboot refused: disarm first")
        return FAILED, []
    link.reboot_requested = True
    return ACCEPTED, []


HANDLERS = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    mavlink.MAV_CMD_DO_SET_MODE: do_set_mode,
    mavlink.MAV_CMD_DO_SET_STANDARD_MODE: do_set_standard_mode,
    mavlink.MAV_CMD_REQUEST_MESSAGE: request_message,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: set_message_interval,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: get_message_interval,
    mavlink.MAV_CMD_GET_HOME_POSITION: get_home_position,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: autopilot_capabilities,
    mavlink.MAV_CMD_MISSION_START: mission_start,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: set_mission_current,
    mavlink.MAV_CMD_CONDITION_YAW: guided.condition_yaw,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: nav_commands.loiter_unlim,
    mavlink.MAV_CMD_NAV_LAND: nav_commands.land,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: nav_commands.return_to_launch,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: nav_commands.change_speed,
    mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: reboot,
}
# Commands carrying a location: their handlers take the frame too (COMMAND_INT's x, y degE7).
LOCATION_HANDLERS = {
    mavlink.MAV_CMD_DO_REPOSITION: guided.do_reposition,
    mavlink.MAV_CMD_DO_SET_HOME: nav_commands.do_set_home,
}


def handle_command(link, peer, command: int, params: tuple[float, ...], frame: int | None = None):
    """Run `command` with its seven parameters; returns (MAV_RESULT, messages for the requester).

    frame : COMMAND_INT's frame; None for COMMAND_LONG, whose location (params 5, 6 in degrees, 7 AMSL) is
    read as ArduPilot converts it to COMMAND_INT (MAV_FRAME_GLOBAL, degE7).
    """
    p = [float(v) for v in params]
    if command in LOCATION_HANDLERS:
        if frame is None:
            frame, p[4], p[5] = mavlink.MAV_FRAME_GLOBAL, p[4] * 1e7, p[5] * 1e7
        return LOCATION_HANDLERS[command](link, peer, p, frame)
    handler = HANDLERS.get(command)
    if handler is None:
        return UNSUPPORTED, []
    return handler(link, peer, p)


def _answer(link, peer, msg, params: tuple, frame: int | None = None) -> None:
    if not link.for_us(msg):
        return
    result, replies = handle_command(link, peer, msg.command, params, frame)
    link.send(peer, mavlink.MAVLink_command_ack_message(msg.command, result, 0, 0, *link.source(msg)))
    for reply in replies:
        link.send(peer, reply)


def on_command_long(link, peer, msg, now_s: float) -> None:
    params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    _answer(link, peer, msg, params)


def on_command_int(link, peer, msg, now_s: float) -> None:
    params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
    _answer(link, peer, msg, params, msg.frame)


def on_set_mode(link, peer, msg, now_s: float) -> None:
    if msg.target_system != link.sysid:
        return
    mode = None
    if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        mode = link.identity.mode_from_custom(msg.custom_mode)
    if mode is None:
        link.refuse(f"SET_MODE: unknown mode {msg.custom_mode}")
    else:
        link.core.set_mode(mode)


MESSAGE_HANDLERS = {"COMMAND_LONG": on_command_long, "COMMAND_INT": on_command_int, "SET_MODE": on_set_mode}
