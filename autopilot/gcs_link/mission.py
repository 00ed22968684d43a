"""The mission protocol for hover waypoints: upload, download, clear, with each request checked.

`MissionProtocol` is I/O-free: each handler takes the requester (a hashable peer key and its system and
component ids) and returns the messages to send it. An upload is assembled item by item and handed to the core
only when complete and valid, so a malformed or abandoned upload leaves the stored mission as it was; a
refused item is named in a STATUSTEXT to the requester.

The items and what can be flown: `sim.wire.mission_items`; how a plan becomes the core's waypoints:
`autopilot.gcs_link.mission_plan` (each waypoint keeps its item's sequence number: `seq_of`, `waypoint_of`).
Fence and rally lists are always empty.
"""

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission_plan import compile_plan
from sim.wire.mission_items import GLOBAL_SCALE, MISSION, Item

__all__ = ["MissionProtocol"]

MAX_ITEMS = 1000
REQUEST_TIMEOUT_S = 1.0  # re-request an item not received within this
REQUEST_RETRIES = 4  # then the upload is abandoned (MAV_MISSION_OPERATION_CANCELLED)


def refusal(seq: int, command: int, result: int):
    """A STATUSTEXT naming the refused item, its command and the MAV_MISSION_RESULT."""
    name = mavlink.enums["MAV_CMD"].get(command)
    name = name.name.removeprefix("MAV_CMD_") if name is not None else f"command {command}"
    why = mavlink.enums["MAV_MISSION_RESULT"][result].name.removeprefix("MAV_MISSION_")
    text = f"Mission item {seq} {name}: {why}".encode()[:50]
    return mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, text, 0, 0)


def home_item(origin: Origin, home_ned_m: np.ndarray) -> Item:
    """ArduPilot's item 0: the home position."""
    lat, lon, alt = origin.to_geodetic(home_ned_m)
    return Item(
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        0,
        0,
        0,
        0,
        round(lat * GLOBAL_SCALE),
        round(lon * GLOBAL_SCALE),
        alt,
    )


@dataclass
class _Upload:
    target: tuple[int, int]
    count: int
    items: list
    deadline_s: float
    retries: int = 0


class MissionProtocol:
    """Stored mission items and the uploads in progress (one per peer).

    core : the AutopilotCore that flies the mission
    home_item : whether item 0 is the home position (ArduPilot identity)
    """

    def __init__(self, core, home_item: bool):
        self.core = core
        self.home_item = home_item
        self.items: list[Item] = []  # as uploaded, without the home item
        self.item_of: list[int] = []  # per core waypoint, the index in `items` of the item it flies
        self._uploads: dict = {}

    @property
    def seq_offset(self) -> int:
        """Sequence number of the core's waypoint 0."""
        return 1 if self.home_item else 0

    def install(self, items: list[Item], origin: Origin, home_ned_m: np.ndarray) -> str:
        """Compile `items` and hand them to the core; the refusal ("" when installed)."""
        core = self.core
        here = core.x12[:3] if np.all(np.isfinite(core.x12)) else np.zeros(3)
        plan = compile_plan(items, origin, home_ned_m, here, core.circle_radius_m, self.seq_offset)
        if isinstance(plan, tuple):
            return f"item {plan[1] + self.seq_offset} refused"
        result = core.set_mission(plan.waypoints)
        if not result.ok:
            return result.reason
        self.items, self.item_of = items, plan.item_of
        return ""

    def seq_of(self, index: int) -> int:
        """The sequence number of the item that the core's waypoint `index` flies."""
        return (self.item_of[index] if index < len(self.item_of) else index) + self.seq_offset

    def waypoint_of(self, seq: int) -> int | None:
        """The core's first waypoint flying item `seq` or one after it (None: none does)."""
        return next((k for k, i in enumerate(self.item_of) if i >= seq - self.seq_offset), None)

    def _ack(self, target, result: int, mission_type: int = MISSION):
        return mavlink.MAVLink_mission_ack_message(*target, result, mission_type)

    def _request(self, upload: _Upload):
        return mavlink.MAVLink_mission_request_int_message(*upload.target, len(upload.items), MISSION)

    def on_count(self, peer, target, count: int, mission_type: int, now_s: float) -> list:
        """MISSION_COUNT: start an upload (a count of 0 clears the mission)."""
        if mission_type != MISSION:
            return [self._ack(target, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if count > MAX_ITEMS:
            return [self._ack(target, mavlink.MAV_MISSION_NO_SPACE)]
        self._uploads.pop(peer, None)
        if count == 0:
            return [self.clear(target, mission_type)]
        upload = _Upload(target, count, [], now_s + REQUEST_TIMEOUT_S)
        self._uploads[peer] = upload
        return [self._request(upload)]

    def on_item(self, peer, msg, origin: Origin, home_ned_m: np.ndarray, now_s: float) -> list:
        """MISSION_ITEM_INT (or MISSION_ITEM) of an upload: checked, stored, next requested or finished (the
        plan compiled with RTL going to `home_ned_m`)."""
        upload = self._uploads.get(peer)
        if upload is None or msg.mission_type != MISSION:
            return []
        expected = len(upload.items)
        if msg.seq < expected:  # a duplicate: our request crossed their resend
            return []
        if msg.seq > expected:
            del self._uploads[peer]
            return [self._ack(upload.target, mavlink.MAV_MISSION_INVALID_SEQUENCE)]
        item = Item.from_message(msg)
        result = item.check()
        if result != mavlink.MAV_MISSION_ACCEPTED:
            del self._uploads[peer]
            return [self._ack(upload.target, result), refusal(msg.seq, item.command, result)]
        upload.items.append(item)
        upload.deadline_s, upload.retries = now_s + REQUEST_TIMEOUT_S, 0
        if len(upload.items) < upload.count:
            return [self._request(upload)]
        del self._uploads[peer]
        items = upload.items[self.seq_offset :]
        core = self.core
        here = core.x12[:3] if np.all(np.isfinite(core.x12)) else np.zeros(3)
        plan = compile_plan(items, origin, home_ned_m, here, core.circle_radius_m, self.seq_offset)
        if isinstance(plan, tuple):
            result, index = plan
            seq = index + self.seq_offset
            return [self._ack(upload.target, result), refusal(seq, items[index].command, result)]
        for waypoint, index in zip(plan.waypoints, plan.item_of, strict=True):
            limit = core.limits.position_refusal(waypoint.pos_ned_m)
            if limit is not None:
                return self._limit_refusal(upload, index + self.seq_offset, limit)
        if self.install(items, origin, home_ned_m):
            return [self._ack(upload.target, mavlink.MAV_MISSION_DENIED)]
        return [self._ack(upload.target, mavlink.MAV_MISSION_ACCEPTED)]

    def _limit_refusal(self, upload: _Upload, seq: int, refusal: str) -> list:
        """An item outside the limits: MISSION_ACK naming the coordinate, STATUSTEXT naming the limit."""
        vertical = "DEPTH" in refusal or "ALT" in refusal
        code = mavlink.MAV_MISSION_INVALID_PARAM7 if vertical else mavlink.MAV_MISSION_INVALID_PARAM5_X
        text = f"Mission item {seq}: {refusal}".encode()[:50]
        return [
            mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, text, 0, 0),
            self._ack(upload.target, code),
        ]

    def on_timer(self, now_s: float) -> list:
        """(peer, message): re-requests of overdue items, and the cancel of uploads that stopped."""
        out = []
        for peer, upload in list(self._uploads.items()):
            if now_s < upload.deadline_s:
                continue
            if upload.retries >= REQUEST_RETRIES:
                del self._uploads[peer]
                out.append((peer, self._ack(upload.target, mavlink.MAV_MISSION_OPERATION_CANCELLED)))
            else:
                upload.retries += 1
                upload.deadline_s = now_s + REQUEST_TIMEOUT_S
                out.append((peer, self._request(upload)))
        return out

    def on_request_list(self, target, mission_type: int) -> list:
        """MISSION_REQUEST_LIST: the count (home included for ArduPilot; fence and rally: 0)."""
        count = len(self.items) + self.seq_offset if mission_type == MISSION else 0
        return [mavlink.MAVLink_mission_count_message(*target, count, mission_type)]

    def on_request(self, target, seq: int, mission_type: int, origin: Origin, home_ned_m: np.ndarray) -> list:
        """MISSION_REQUEST_INT: one stored item."""
        if mission_type != MISSION or not 0 <= seq < len(self.items) + self.seq_offset:
            return [self._ack(target, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        item = home_item(origin, home_ned_m) if seq < self.seq_offset else self.items[seq - self.seq_offset]
        current = seq == self.seq_of(self.core.mission_current)
        return [item.message(target, seq, current)]

    def clear(self, target, mission_type: int):
        """MISSION_CLEAR_ALL (or a count of 0): refused while flying it in AUTO."""
        if mission_type not in (MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            return self._ack(
                target, mavlink.MAV_MISSION_ACCEPTED, mission_type
            )  # fence, rally: already empty
        if not self.core.set_mission([]).ok:
            return self._ack(target, mavlink.MAV_MISSION_DENIED, mission_type)
        self.items, self.item_of = [], []
        return self._ack(target, mavlink.MAV_MISSION_ACCEPTED, mission_type)
