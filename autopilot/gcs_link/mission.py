"""The mission protocol for hover waypoints: upload, download, clear, with each request checked.

`MissionProtocol` is I/O-free: each handler takes the requester (a hashable peer key and its system and
component ids) and returns the messages to send it. An upload is assembled item by item and handed to the core
only when complete and valid, so a malformed or abandoned upload leaves the stored mission as it was.

The items and what can be flown: `autopilot.gcs_link.mission_items`. Fence and rally lists are always empty.
"""

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import Waypoint
from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission_items import ABSOLUTE_ALT_FRAMES, GLOBAL_SCALE, LOCAL_SCALE, MISSION, Item

__all__ = ["MissionProtocol", "waypoint"]

MAX_ITEMS = 1000
REQUEST_TIMEOUT_S = 1.0  # re-request an item not received within this
REQUEST_RETRIES = 4  # then the upload is abandoned (MAV_MISSION_OPERATION_CANCELLED)


def waypoint(item: Item, origin: Origin) -> Waypoint:
    """The hover waypoint of a checked item, local NED."""
    if item.frame == mavlink.MAV_FRAME_LOCAL_NED:
        pos = np.array([item.x / LOCAL_SCALE, item.y / LOCAL_SCALE, item.z])
    else:
        alt = item.z if item.frame in ABSOLUTE_ALT_FRAMES else origin.alt_m + item.z
        pos = origin.to_ned(item.x / GLOBAL_SCALE, item.y / GLOBAL_SCALE, alt)
    yaw = math.radians(item.param4) if math.isfinite(item.param4) else math.nan
    return Waypoint(pos, yaw, item.param1, item.param2)


def home_item(origin: Origin) -> Item:
    """ArduPilot's item 0: the home position (the local origin)."""
    return Item(
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        0,
        0,
        0,
        0,
        round(origin.lat_deg * GLOBAL_SCALE),
        round(origin.lon_deg * GLOBAL_SCALE),
        origin.alt_m,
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
        self._uploads: dict = {}

    @property
    def seq_offset(self) -> int:
        """Sequence number of the core's waypoint 0."""
        return 1 if self.home_item else 0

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

    def on_item(self, peer, msg, origin: Origin, now_s: float) -> list:
        """MISSION_ITEM_INT (or MISSION_ITEM) of an upload: checked, stored, next requested or finished."""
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
            return [self._ack(upload.target, result)]
        if msg.seq >= self.seq_offset:
            refusal = self.core.limits.position_refusal(waypoint(item, origin).pos_ned_m)
            if refusal is not None:
                del self._uploads[peer]
                return self._limit_refusal(upload, msg.seq, refusal)
        upload.items.append(item)
        upload.deadline_s, upload.retries = now_s + REQUEST_TIMEOUT_S, 0
        if len(upload.items) < upload.count:
            return [self._request(upload)]
        del self._uploads[peer]
        items = upload.items[self.seq_offset :]
        if not self.core.set_mission([waypoint(item, origin) for item in items]).ok:
            return [self._ack(upload.target, mavlink.MAV_MISSION_DENIED)]
        self.items = items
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

    def on_request(self, target, seq: int, mission_type: int, origin: Origin) -> list:
        """MISSION_REQUEST_INT: one stored item."""
        if mission_type != MISSION or not 0 <= seq < len(self.items) + self.seq_offset:
            return [self._ack(target, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        item = home_item(origin) if seq < self.seq_offset else self.items[seq - self.seq_offset]
        current = seq == self.core.mission_current + self.seq_offset
        return [item.message(target, seq, current)]

    def clear(self, target, mission_type: int):
        """MISSION_CLEAR_ALL (or a count of 0): refused while flying it in AUTO."""
        if mission_type not in (MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            return self._ack(
                target, mavlink.MAV_MISSION_ACCEPTED, mission_type
            )  # fence, rally: already empty
        if not self.core.set_mission([]).ok:
            return self._ack(target, mavlink.MAV_MISSION_DENIED, mission_type)
        self.items = []
        return self._ack(target, mavlink.MAV_MISSION_ACCEPTED, mission_type)
