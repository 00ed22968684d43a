"""A refused upload of the mission protocol, and the STATUSTEXT that names the item (all three lists)."""

from collections.abc import Callable
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from sim.wire.mission_items import Item

__all__ = ["Refusal", "command_name", "first_refused", "statustext"]

STATUSTEXT_BYTES = 50
C = mavlink
SHORT_NAMES = {  # fence and rally commands, short enough for STATUSTEXT's 50 bytes
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: "inclusion vertex",
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: "exclusion vertex",
    C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: "inclusion circle",
    C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: "exclusion circle",
    C.MAV_CMD_NAV_FENCE_RETURN_POINT: "return point",
    C.MAV_CMD_NAV_RALLY_POINT: "rally point",
}


class Refusal(NamedTuple):
    """result : the MAV_MISSION_RESULT; index : of the item refused among those stored (None: no item is
    named, nor a STATUSTEXT sent); why : what is wrong with it; command : the item's, named before `why`
    (None: not named)"""

    result: int
    index: int | None = None
    why: str = ""
    command: int | None = None


def command_name(command: int) -> str:
    if command in SHORT_NAMES:
        return SHORT_NAMES[command]
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"command {command}"


def result_name(result: int) -> str:
    return mavlink.enums["MAV_MISSION_RESULT"][result].name.removeprefix("MAV_MISSION_")


def first_refused(items: list[Item], check: Callable[[Item], int]) -> Refusal | None:
    """The refusal of the first item `check` does not accept, named by its result; None: all accepted."""
    for i, item in enumerate(items):
        result = check(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            return Refusal(result, i, result_name(result), item.command)
    return None


def statustext(label: str, seq: int, refusal: Refusal) -> mavlink.MAVLink_statustext_message:
    """`Mission item 3 NAV_TAKEOFF: UNSUPPORTED`, `Fence item 2 inclusion vertex: 2 vertices, < 3`."""
    name = "" if refusal.command is None else f" {command_name(refusal.command)}"
    text = f"{label} item {seq}{name}: {refusal.why}".encode()[:STATUSTEXT_BYTES]
    return mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, text, 0, 0)
