"""The mission protocol for hover waypoints: upload, download, clear, with each request checked.

`MissionProtocol` is I/O-free: each handler takes the requester (a hashable peer key and its system and
component ids) and returns the messages to send it. An upload is assembled item by item and handed to the core
only when complete and valid, so a malformed or abandoned upload leaves the stored mission as it was.

Items are `MAV_CMD_NAV_WAYPOINT`: param1 hold time [s], param2 acceptance radius [m] (0: WP_RADIUS_M),
param4 yaw [deg] (NaN: keep the yaw), in `MAV_FRAME_LOCAL_NED` (x, y in m × 1e4, z down [m], as the
MISSION_ITEM_INT definition says) or a global frame (x, y degE7; z altitude AMSL [m], or above home, i.e. minus
the depth, in the relative-altitude frames). Fence and rally lists are always empty.
"""

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import Waypoint
from autopilot.gcs_link.geodetic import Origin

__all__ = ["Item", "MissionProtocol", "xy_scale"]

MAX_ITEMS = 1000
REQUEST_TIMEOUT_S = 1.0  # re-request an item not received within this
REQUEST_RETRIES = 4  # then the upload is abandoned (MAV_MISSION_OPERATION_CANCELLED)
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT x, y of local frames: m × 1e4
GLOBAL_SCALE = 1e7  # degE7
ABSOLUTE_ALT_FRAMES = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
RELATIVE_ALT_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, *ABSOLUTE_ALT_FRAMES, *RELATIVE_ALT_FRAMES)
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})  # MAV_FRAME_GLOBAL*
LOCAL_FRAMES = frozenset({1, 7, 8, 9, 12, 20, 21})  # MAV_FRAME_LOCAL*, MAV_FRAME_BODY*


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
        return Item(msg.frame, msg.command, msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z,
                    msg.autocontinue)

    def check(self) -> int:
        """MAV_MISSION_RESULT of this item: ACCEPTED, or the reason it cannot be flown."""
        if self.command != mavlink.MAV_CMD_NAV_WAYPOINT:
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

    def waypoint(self, origin: Origin) -> Waypoint:
        """The hover waypoint of a checked item, local NED."""
        if self.frame == mavlink.MAV_FRAME_LOCAL_NED:
            pos = np.array([self.x / LOCAL_SCALE, self.y / LOCAL_SCALE, self.z])
        else:
            alt = self.z if self.frame in ABSOLUTE_ALT_FRAMES else origin.alt_m + self.z
            pos = origin.to_ned(self.x / GLOBAL_SCALE, self.y / GLOBAL_SCALE, alt)
        yaw = math.radians(self.param4) if math.isfinite(self.param4) else math.nan
        return Waypoint(pos, yaw, self.param1, self.param2)

    def message(self, target: tuple[int, int], seq: int, current: bool) -> mavlink.MAVLink_mission_item_int_message:
        return mavlink.MAVLink_mission_item_int_message(
            *target, seq, self.frame, self.command, int(current), self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z, MISSION,
        )


def home_item(origin: Origin) -> Item:
    """ArduPilot's item 0: the home position (the local origin)."""
    return Item(mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0,
                round(origin.lat_deg * GLOBAL_SCALE), round(origin.lon_deg * GLOBAL_SCALE), origin.alt_m)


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
        upload.items.append(item)
        upload.deadline_s, upload.retries = now_s + REQUEST_TIMEOUT_S, 0
        if len(upload.items) < upload.count:
            return [self._request(upload)]
        del self._uploads[peer]
        items = upload.items[self.seq_offset:]
        if not self.core.set_mission([item.waypoint(origin) for item in items]).ok:
            return [self._ack(upload.target, mavlink.MAV_MISSION_DENIED)]
        self.items = items
        return [self._ack(upload.target, mavlink.MAV_MISSION_ACCEPTED)]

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
            return self._ack(target, mavlink.MAV_MISSION_ACCEPTED, mission_type)  # fence, rally: already empty
        if not self.core.set_mission([]).ok:
            return self._ack(target, mavlink.MAV_MISSION_DENIED, mission_type)
        self.items = []
        return self._ack(target, mavlink.MAV_MISSION_ACCEPTED, mission_type)
