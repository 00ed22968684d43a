"""A plan of mission items as ArduSub flies it, compiled into the core's hover waypoints.

ArduSub's mission logic (`ArduSub/commands_logic.cpp`) is the spec: a NAV command is flown until verified,
the DO and CONDITION commands after it run while it is flown. So compiled, in order:

* NAV_WAYPOINT, NAV_SPLINE_WAYPOINT: the location (lat, lon 0: where the last waypoint was), p1 hold [s],
  p2 acceptance radius [m], p4 yaw [deg]; a spline is flown straight.
* NAV_LOITER_UNLIM / NAV_LOITER_TIME: the location, held for ever / p1 s.
* NAV_LOITER_TURNS: p1 turns round the location, radius p3 [m] (> 0 clockwise; 0: CIRCLE_RADIUS), as 8
  waypoints a turn.
* NAV_RETURN_TO_LAUNCH: home at the surface (`Sub::do_RTL`: ArduSub keeps home at the surface).
* NAV_LAND: the location (lat, lon 0: where the last waypoint was) at the surface (`Sub::do_surface`).
  "At the surface" is SURFACE_DEPTH, the shallowest the vehicle targets (by default the depth at which the
  preset's hull reaches the surface).
* DO_CHANGE_SPEED: p2 [m/s] (> 0; -1 no change) from the NAV item being flown on.
* CONDITION_YAW: p1 [deg] (p4 1: relative to the last heading, p3 < 0 anticlockwise) while the NAV item
  before it is flown.
* CONDITION_DELAY: nothing: it only delays the DO items after it, and no waypoint waits for it.
* DO_JUMP: the waypoints from item p1 to here again, p2 times (-1: as often as MAX_WAYPOINTS allows);
  backwards jumps only.
* DO_SET_HOME: home (p1 1: the last waypoint; 0: the location) for the RTL items after it.

Anything else is refused, naming the item. Every waypoint keeps the sequence number of the item it flies, for
MISSION_CURRENT and MISSION_ITEM_REACHED.
"""

import math
from dataclasses import replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import Waypoint
from autopilot.gcs_link.geodetic import Origin
from sim.wire.mission_items import ABSOLUTE_ALT_FRAMES, GLOBAL_SCALE, LOCAL_SCALE, Item

__all__ = ["MAX_WAYPOINTS", "Plan", "compile_plan", "item_location"]

MAX_WAYPOINTS = 1000
TURN_POINTS = 8  # waypoints per loiter turn
C = mavlink
NAV_AT = (
    C.MAV_CMD_NAV_WAYPOINT,
    C.MAV_CMD_NAV_SPLINE_WAYPOINT,
    C.MAV_CMD_NAV_LOITER_UNLIM,
    C.MAV_CMD_NAV_LOITER_TIME,
)


class Plan:
    """The compiled plan: the core's waypoints and, for each, the index of the item it flies."""

    def __init__(self, waypoints: list[Waypoint], item_of: list[int]):
        self.waypoints, self.item_of = waypoints, item_of


def item_location(item: Item, origin: Origin, last_ned_m: np.ndarray) -> np.ndarray:
    """Local NED of an item's location; lat, lon 0 (global frames): the last position, as ArduPilot."""
    if item.frame == C.MAV_FRAME_LOCAL_NED:
        return np.array([item.x / LOCAL_SCALE, item.y / LOCAL_SCALE, item.z])
    alt = item.z if item.frame in ABSOLUTE_ALT_FRAMES else origin.alt_m + item.z
    pos = origin.to_ned(item.x / GLOBAL_SCALE, item.y / GLOBAL_SCALE, alt)
    if item.x == 0 and item.y == 0:
        pos[:2] = last_ned_m[:2]
    return pos


def compile_plan(
    items: list[Item],
    origin: Origin,
    home_ned_m: np.ndarray,
    start_ned_m: np.ndarray,
    circle_radius_m: float,
    surface_depth_m: float,
    seq_offset: int = 0,
) -> Plan | tuple[int, int]:
    """The plan of checked `items`, or (MAV_MISSION_RESULT, index of the item refused).

    start_ned_m : where the vehicle is (a first item without lat/lon, a loiter's entry angle);
    surface_depth_m : the depth "at the surface" means (SURFACE_DEPTH): where RTL and NAV_LAND go;
    seq_offset : the sequence number of items[0] (DO_JUMP's p1 is a sequence number)
    """
    waypoints: list[Waypoint] = []
    item_of: list[int] = []
    first_waypoint: list[int] = []  # per item: index of the first waypoint compiled from it or after it
    home = np.array([home_ned_m[0], home_ned_m[1], surface_depth_m])
    pending_speed = math.nan

    def last_pos() -> np.ndarray:
        return waypoints[-1].pos_ned_m if waypoints else np.asarray(start_ned_m, float)

    def add(i: int, wp: Waypoint) -> None:
        nonlocal pending_speed
        if not math.isnan(pending_speed):
            wp, pending_speed = replace(wp, speed_m_s=pending_speed), math.nan
        waypoints.append(wp)
        item_of.append(i)

    def amend_last(**changes) -> None:
        waypoints[-1] = replace(waypoints[-1], **changes)

    for i, item in enumerate(items):
        first_waypoint.append(len(waypoints))
        cmd, p1, p2, p3, p4 = item.command, item.param1, item.param2, item.param3, item.param4
        yaw = math.radians(p4) if math.isfinite(p4) else math.nan
        if cmd in NAV_AT:
            pos = item_location(item, origin, last_pos())
            hold = {C.MAV_CMD_NAV_LOITER_UNLIM: math.inf, C.MAV_CMD_NAV_LOITER_TIME: p1}.get(cmd, p1)
            radius = p2 if cmd == C.MAV_CMD_NAV_WAYPOINT else 0.0
            if not (math.isfinite(hold) or cmd == C.MAV_CMD_NAV_LOITER_UNLIM) or hold < 0:
                return C.MAV_MISSION_INVALID_PARAM1, i
            add(i, Waypoint(pos, yaw if cmd != C.MAV_CMD_NAV_LOITER_TIME else math.nan, hold, radius))
        elif cmd == C.MAV_CMD_NAV_LOITER_TURNS:
            if not (math.isfinite(p1) and p1 > 0) or not math.isfinite(p3):
                return C.MAV_MISSION_INVALID_PARAM1 if not p1 > 0 else C.MAV_MISSION_INVALID_PARAM3, i
            center = item_location(item, origin, last_pos())
            r = abs(p3) or circle_radius_m
            direction = -1.0 if p3 < 0 else 1.0
            start = last_pos()
            a0 = math.atan2(start[1] - center[1], start[0] - center[0])
            for k in range(round(p1 * TURN_POINTS) + 1):
                a = a0 + direction * 2 * math.pi * k / TURN_POINTS
                add(i, Waypoint(center + np.array([r * math.cos(a), r * math.sin(a), 0.0]), math.nan))
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            add(i, Waypoint(home.copy(), math.nan))
        elif cmd == C.MAV_CMD_NAV_LAND:
            pos = item_location(item, origin, last_pos())
            add(i, Waypoint(np.array([pos[0], pos[1], surface_depth_m]), math.nan))
        elif cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if not (math.isfinite(p2) and (p2 > 0 or p2 == -1)):
                return C.MAV_MISSION_INVALID_PARAM2, i
            if p2 > 0:
                if waypoints:
                    amend_last(speed_m_s=p2)
                else:
                    pending_speed = p2
        elif cmd == C.MAV_CMD_CONDITION_YAW:
            if not 0 <= p1 <= 360 or p4 not in (0, 1):
                return C.MAV_MISSION_INVALID_PARAM1 if not 0 <= p1 <= 360 else C.MAV_MISSION_INVALID_PARAM4, i
            if waypoints:
                base = waypoints[-1].yaw_rad if p4 == 1 and math.isfinite(waypoints[-1].yaw_rad) else 0.0
                sign = -1.0 if p4 == 1 and p3 < 0 else 1.0
                amend_last(yaw_rad=math.remainder(base + sign * math.radians(p1), 2 * math.pi))
        elif cmd == C.MAV_CMD_CONDITION_DELAY:
            if not (math.isfinite(p1) and p1 >= 0):
                return C.MAV_MISSION_INVALID_PARAM1, i
        elif cmd == C.MAV_CMD_DO_JUMP:
            target = round(p1) - seq_offset if math.isfinite(p1) else -1
            if not 0 <= target < i:
                return C.MAV_MISSION_INVALID_PARAM1, i
            if not (math.isfinite(p2) and (p2 >= 0 or p2 == -1)):
                return C.MAV_MISSION_INVALID_PARAM2, i
            loop = list(
                zip(waypoints[first_waypoint[target] :], item_of[first_waypoint[target] :], strict=True)
            )
            repeats = 0
            while loop and (p2 == -1 or repeats < p2) and len(waypoints) + len(loop) <= MAX_WAYPOINTS:
                for wp, seq in loop:
                    add(seq, wp)
                repeats += 1
        elif cmd == C.MAV_CMD_DO_SET_HOME:
            pos = last_pos() if p1 == 1 else item_location(item, origin, last_pos())
            home = np.array([pos[0], pos[1], surface_depth_m])
        else:
            return C.MAV_MISSION_UNSUPPORTED, i
        if len(waypoints) > MAX_WAYPOINTS:
            return C.MAV_MISSION_NO_SPACE, i
    return Plan(waypoints, item_of)
