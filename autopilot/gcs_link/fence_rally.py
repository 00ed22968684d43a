"""The fence and rally lists of the mission protocol (MAV_MISSION_TYPE_FENCE, _RALLY), as ArduPilot has them.

ArduPilot's `MissionItemProtocol_Fence.cpp`, `AC_PolyFence_loader.cpp` (validate_fence) and
`MissionItemProtocol_Rally.cpp` are the spec. Each item is checked as it arrives (the MAV_MISSION_RESULT
ArduPilot gives it); a complete fence is checked whole and refused with MAV_MISSION_ERROR, naming the item,
as validate_fence refuses it. An accepted fence becomes the core's `Limits.zones` (vertices and centres
converted to world NED through the origin: lat/lon only, the altitude of a fence item is ignored, as in
ArduPilot). Rally points are kept and returned, never flown to (ArduSub does not either: it has no RTL mode).

Fence items: POLYGON_VERTEX_INCLUSION / _EXCLUSION (param1: the polygon's vertex count, on each of its
vertices), CIRCLE_INCLUSION / _EXCLUSION (param1: radius [m]), RETURN_POINT (at most one; kept, not flown
to); global frames (terrain frames too: the altitude is not used). Rally items: RALLY_POINT in the
relative-altitude frames, z [m] an int16 as ArduPilot stores it.
"""

import math
from dataclasses import replace

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.refusal import Refusal, first_refused
from autopilot.zones import CircleZone, PolygonZone, Zone
from sim.wire.mission_items import FENCE, GLOBAL_SCALE, RALLY, Item

__all__ = ["FenceList", "RallyList"]

C = mavlink
POLYGONS = {  # command: inclusion
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False,
}
CIRCLES = {C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False}
RETURN_POINT = C.MAV_CMD_NAV_FENCE_RETURN_POINT
FENCE_FRAMES = frozenset(
    {
        C.MAV_FRAME_GLOBAL,
        C.MAV_FRAME_GLOBAL_INT,
        C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
RALLY_FRAMES = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
MAX_VERTICES = 255  # ArduPilot stores a polygon's vertex count in a byte


def _latlon_ok(item: Item) -> bool:
    return abs(item.x) <= 90 * GLOBAL_SCALE and abs(item.y) <= 180 * GLOBAL_SCALE


def check_fence_item(item: Item) -> int:
    """ArduPilot's conversion of one fence item: frame, then param1, then the command."""
    if item.frame not in FENCE_FRAMES:
        return C.MAV_MISSION_UNSUPPORTED_FRAME
    if not math.isfinite(item.param1):
        return C.MAV_MISSION_INVALID_PARAM1
    if item.command in POLYGONS:
        return C.MAV_MISSION_ACCEPTED if 0 <= item.param1 <= MAX_VERTICES else C.MAV_MISSION_INVALID_PARAM1
    if item.command in CIRCLES or item.command == RETURN_POINT:
        return C.MAV_MISSION_ACCEPTED
    return C.MAV_MISSION_UNSUPPORTED


def _refused(items: list[Item], i: int, why: str) -> Refusal:
    return Refusal(C.MAV_MISSION_ERROR, i, why, items[i].command)


def fence_problem(items: list[Item]) -> Refusal | None:
    """ArduPilot's validate_fence: the first item it refuses (MAV_MISSION_ERROR), or None.

    A polygon's vertices follow each other, all of its kind and each with its vertex count (3 or more);
    circles have a radius > 0; one return point at most; every latitude and longitude in range."""
    kind, count, left = None, 0, 0  # the polygon being read: its command, vertex count, vertices to come
    seen_return_point = False
    for i, item in enumerate(items):
        cmd = item.command
        if cmd in POLYGONS:
            n = int(item.param1)
            if n < 3:
                return _refused(items, i, f"{n} vertices, < 3")
            if left == 0:
                kind, count, left = cmd, n, n
            elif cmd != kind:
                return _refused(items, i, "polygon cut short")
            elif n != count:
                return _refused(items, i, f"count {n}, want {count}")
            left -= 1
        elif left:
            return _refused(items, i, "polygon cut short")
        elif cmd in CIRCLES and not item.param1 > 0:
            return _refused(items, i, "radius not > 0")
        elif cmd == RETURN_POINT:
            if seen_return_point:
                return _refused(items, i, "2nd return point")
            seen_return_point = True
        if not _latlon_ok(item):
            return _refused(items, i, "bad lat or lon")
    if left:
        return _refused(items, len(items) - 1, "polygon cut short")
    return None


def fence_zones(items: list[Item], origin: Origin) -> tuple[Zone, ...]:
    """The zones of a valid fence, in world NED; each named by its shape and the sequence number of its first
    item ("polygon #0": refusals say "outside" an inclusion zone, "inside" an exclusion zone)."""
    zones: list[Zone] = []

    def ne(item: Item) -> tuple[float, float]:
        north, east, _ = origin.to_ned(item.x / GLOBAL_SCALE, item.y / GLOBAL_SCALE, origin.alt_m)
        return float(north), float(east)

    i = 0
    while i < len(items):
        item = items[i]
        if item.command in POLYGONS:
            n = int(item.param1)
            vertices = tuple(ne(v) for v in items[i : i + n])
            zones.append(PolygonZone(POLYGONS[item.command], vertices, f"polygon #{i}"))
            i += n
            continue
        if item.command in CIRCLES:
            radius = float(item.param1)
            zones.append(CircleZone(CIRCLES[item.command], ne(item), radius, f"circle #{i}"))
        i += 1
    return tuple(zones)


class FenceList:
    """The fence items as uploaded, and their zones in the core's limits."""

    mission_type = FENCE
    label = "Fence"
    seq_offset = 0

    def __init__(self, core):
        self.core = core
        self.items: list[Item] = []

    @staticmethod
    def check(item: Item) -> int:
        return check_fence_item(item)

    def accept(self, items: list[Item], origin: Origin, home_ned_m) -> Refusal | None:
        """Install `items` (each checked again: they may come from a file) as the fence; why not."""
        problem = first_refused(items, check_fence_item) or fence_problem(items)
        if problem is not None:
            return problem
        self.core.limits = replace(self.core.limits, zones=fence_zones(items, origin))
        self.items = items
        return None

    def clear_list(self) -> bool:
        self.core.limits = replace(self.core.limits, zones=())
        self.items = []
        return True


class RallyList:
    """The rally points as uploaded."""

    mission_type = RALLY
    label = "Rally"
    seq_offset = 0

    def __init__(self):
        self.items: list[Item] = []

    @staticmethod
    def check(item: Item) -> int:
        """ArduPilot's conversion of a rally item (its altitude [m] is an int16 there)."""
        if item.command != C.MAV_CMD_NAV_RALLY_POINT:
            return C.MAV_MISSION_UNSUPPORTED
        if item.frame not in RALLY_FRAMES:
            return C.MAV_MISSION_UNSUPPORTED_FRAME
        if abs(item.x) > 90 * GLOBAL_SCALE:
            return C.MAV_MISSION_INVALID_PARAM5_X
        if abs(item.y) > 180 * GLOBAL_SCALE:
            return C.MAV_MISSION_INVALID_PARAM6_Y
        if not -(2**15) <= item.z <= 2**15 - 1:  # NaN too
            return C.MAV_MISSION_INVALID_PARAM7
        return C.MAV_MISSION_ACCEPTED

    def accept(self, items: list[Item], origin: Origin, home_ned_m) -> Refusal | None:
        problem = first_refused(items, self.check)
        if problem is None:
            self.items = items
        return problem

    def clear_list(self) -> bool:
        self.items = []
        return True
