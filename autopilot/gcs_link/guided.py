"""Guided requests: where a ground station sends the vehicle with one command, as ArduSub answers them.

QGroundControl's "Go to location" sends MAV_CMD_DO_REPOSITION as COMMAND_INT and, when that is refused, a
guided mission item (MISSION_ITEM(_INT) with current = 2). ArduSub's handling is the spec:
`GCS_MAVLINK_Sub::handle_command_int_do_reposition` (GUIDED, or the CHANGE_MODE flag to enter it; a sane
lat/lon; the target set before the mode changes) and `GCS_MAVLINK::handle_mission_item` → `Sub::do_guided`
(current = 2: NAV_WAYPOINT or CONDITION_YAW, in GUIDED only, MISSION_ACK ACCEPTED or ERROR; current = 3 an
altitude change). A COMMAND_LONG carrying a location is read as ArduPilot converts it to COMMAND_INT
(`try_command_long_as_command_int`): lat/lon in degrees, altitude AMSL (MAV_FRAME_GLOBAL).
"""

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import Target
from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission_plan import item_location
from sim.model.x12 import POS, YAW
from sim.wire.mission_items import ABSOLUTE_ALT_FRAMES, GLOBAL_SCALE, MISSION, RELATIVE_ALT_FRAMES, Item
from sim.wire.names import Mode

__all__ = ["condition_yaw", "do_reposition", "guided_item", "is_guided_item", "location_ned"]

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
GUIDED_ITEM, ALTITUDE_ITEM = 2, 3  # MISSION_ITEM.current: "guided mode waypoint", "altitude change only"


def location_ned(frame: int, lat_e7: float, lon_e7: float, alt_m: float, origin: Origin) -> np.ndarray | str:
    """Local NED [m] of a global location (degE7; altitude AMSL, or above home in the relative frames);
    or why it cannot be one. Home is the origin. Terrain frames need a rangefinder, which the sim has not."""
    if frame not in (*ABSOLUTE_ALT_FRAMES, *RELATIVE_ALT_FRAMES):
        return f"frame {frame} unsupported"
    if not all(math.isfinite(v) for v in (lat_e7, lon_e7, alt_m)):
        return "location not finite"
    if abs(lat_e7) > 90 * GLOBAL_SCALE or abs(lon_e7) > 180 * GLOBAL_SCALE:
        return "latitude or longitude out of range"
    if lat_e7 == 0 and lon_e7 == 0:  # ArduPilot's Location::sanitize: 0, 0 means "not given"
        return "no latitude and longitude"
    alt = alt_m if frame in ABSOLUTE_ALT_FRAMES else origin.alt_m + alt_m
    return origin.to_ned(lat_e7 / GLOBAL_SCALE, lon_e7 / GLOBAL_SCALE, alt)


def _go_guided(link, pos_ned_m: np.ndarray, yaw_rad: float | None) -> int:
    """Target `pos_ned_m` in GUIDED, entering GUIDED first when in another mode; the MAV_RESULT."""
    core = link.core
    if core.mode is not Mode.GUIDED and not core.set_mode(Mode.GUIDED).ok:
        return FAILED
    yaw = core.target.yaw_rad if yaw_rad is None else yaw_rad
    return ACCEPTED if core.set_target(Target(pos_ned_m, yaw)).ok else FAILED


def do_reposition(link, peer, p, frame: int):
    """MAV_CMD_DO_REPOSITION: p2 flags (CHANGE_MODE), p4 yaw [deg] (NaN: keep), x/y degE7, z altitude.

    Like ArduSub, the ground speed p1 is not used. Unlike ArduSub, a finite yaw is honoured (as MAVLink
    defines it and PX4 does).
    """
    change_mode = math.isfinite(p[1]) and int(p[1]) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    if link.core.mode is not Mode.GUIDED and not change_mode:
        link.refuse(f"Reposition: not in {link.identity.mode_name(Mode.GUIDED)}")
        return DENIED, []
    pos = location_ned(frame, p[4], p[5], p[6], link.origin)
    if isinstance(pos, str):
        link.refuse(f"Reposition refused: {pos}")
        return DENIED, []
    yaw = math.radians(p[3]) if math.isfinite(p[3]) else None
    return _go_guided(link, pos, yaw), []


def condition_yaw(link, peer, p):
    """MAV_CMD_CONDITION_YAW: p1 heading [deg, 0..360], p3 direction (-1 ccw, 1 cw), p4 1 relative / 0
    absolute. ArduSub's checks; the new heading becomes the GUIDED target's (the rate p2 is not used)."""
    if not (0.0 <= p[0] <= 360.0) or p[3] not in (0.0, 1.0):
        link.refuse("Condition yaw: angle 0..360, param4 0 or 1")
        return DENIED, []
    core = link.core
    if core.mode is not Mode.GUIDED:
        link.refuse(f"Condition yaw: not in {link.identity.mode_name(Mode.GUIDED)}")
        return FAILED, []
    if p[3] == 1.0:  # relative: turn by p1 in the direction p3 from the current heading
        sign = -1.0 if p[2] < 0 else 1.0
        yaw = float(core.x12[YAW]) + sign * math.radians(p[0])
    else:
        yaw = math.radians(p[0])
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return (ACCEPTED if core.set_target(Target(core.target.pos_ned_m, yaw)).ok else FAILED), []


def guided_item(link, msg) -> int:
    """The MAV_MISSION_RESULT of a MISSION_ITEM(_INT) with current = 2 (fly there now) or 3 (change only
    the depth), which is not stored in the mission. GUIDED only, as ArduSub's `do_guided`."""
    core = link.core
    if core.mode is not Mode.GUIDED:
        link.refuse(f"Guided item: not in {link.identity.mode_name(Mode.GUIDED)}")
        return mavlink.MAV_MISSION_ERROR
    item = Item.from_message(msg)
    if msg.current == ALTITUDE_ITEM:  # ArduSub leaves this a to-do; here the target's depth changes
        if item.frame not in (*ABSOLUTE_ALT_FRAMES, *RELATIVE_ALT_FRAMES) or not math.isfinite(item.z):
            return mavlink.MAV_MISSION_ERROR
        alt = item.z if item.frame in ABSOLUTE_ALT_FRAMES else link.origin.alt_m + item.z
        target = np.array([*core.target.pos_ned_m[:2], link.origin.alt_m - alt])
        ok = core.set_target(Target(target, core.target.yaw_rad)).ok
        return mavlink.MAV_MISSION_ACCEPTED if ok else mavlink.MAV_MISSION_ERROR
    if item.command == mavlink.MAV_CMD_CONDITION_YAW:
        result, _ = condition_yaw(link, None, [item.param1, item.param2, item.param3, item.param4])
        return mavlink.MAV_MISSION_ACCEPTED if result == ACCEPTED else mavlink.MAV_MISSION_ERROR
    result = item.check()  # NAV_WAYPOINT in a frame we fly, finite numbers
    if result != mavlink.MAV_MISSION_ACCEPTED:
        return result
    if item.frame != mavlink.MAV_FRAME_LOCAL_NED and item.x == 0 and item.y == 0:
        return mavlink.MAV_MISSION_ERROR  # Location::sanitize: no position given
    pos = item_location(item, link.origin, core.x12[POS])
    yaw = math.radians(item.param4) if math.isfinite(item.param4) else None
    ok = _go_guided(link, pos, yaw) == ACCEPTED
    return mavlink.MAV_MISSION_ACCEPTED if ok else mavlink.MAV_MISSION_ERROR


def is_guided_item(msg) -> bool:
    """Whether a MISSION_ITEM(_INT) is a guided request, not part of an upload."""
    return msg.current in (GUIDED_ITEM, ALTITUDE_ITEM) and msg.mission_type == MISSION
