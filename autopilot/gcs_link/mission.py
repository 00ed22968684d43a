"""The mission protocol for its three lists: the mission (hover waypoints), the fence and the rally points.
Upload, download, clear, with each request checked, by one machinery for all three (`mission_type`).

`MissionProtocol` is I/O-free: each handler takes the requester (a hashable peer key and its system and
component ids) and returns the messages to send it. An upload (one per peer and list) is assembled item by
item and handed on only when complete and valid, so a malformed or abandoned upload leaves the stored list
as it was; a refused item is named in a STATUSTEXT to the requester. Every MISSION_ACK and MISSION_COUNT
carries the list's mission_type.

Each list has: `mission_type`, `label` (for STATUSTEXT), `items` (as uploaded), `seq_offset` (the sequence
number of items[0]), `check(item)` (its MAV_MISSION_RESULT as it arrives), `accept(items, origin, home_ned_m)`
(install a complete upload, or the `Refusal`) and `clear()` (False: refused). The mission is this class's own
list; the fence and rally lists: `autopilot.gcs_link.fence_rally`.

The mission items and what can be flown: `sim.wire.mission_items`; how a plan becomes the core's waypoints:
`autopilot.gcs_link.mission_plan` (each waypoint keeps its item's sequence number: `seq_of`, `waypoint_of`).
"""

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link.fence_rally import FenceList, RallyList
from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission_plan import compile_plan
from autopilot.gcs_link.mission_store import LIST_NAMES
from autopilot.gcs_link.refusal import Refusal, result_name, statustext
from sim.model.x12 import POS
from sim.wire.mission_items import FENCE, GLOBAL_SCALE, MISSION, RALLY, Item

__all__ = ["MissionProtocol"]

MAX_ITEMS = 1000
REQUEST_TIMEOUT_S = 1.0  # re-request an item not received within this
REQUEST_RETRIES = 4  # then the upload is abandoned (MAV_MISSION_OPERATION_CANCELLED)
PARAM7, PARAM5_X = mavlink.MAV_MISSION_INVALID_PARAM7, mavlink.MAV_MISSION_INVALID_PARAM5_X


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
    mission_type: int
    count: int
    items: list
    deadline_s: float
    retries: int = 0


class MissionProtocol:
    """The three lists and the uploads in progress (one per peer and list).

    core : the AutopilotCore that flies the mission and keeps the fence
    home_item : whether mission item 0 is the home position (ArduPilot identity)
    """

    mission_type = MISSION
    label = "Mission"

    def __init__(self, core, home_item: bool):
        self.core = core
        self.home_item = home_item
        self.items: list[Item] = []  # as uploaded, without the home item
        self.item_of: list[int] = []  # per core waypoint, the index in `items` of the item it flies
        self.fence = FenceList(core)
        self.rally = RallyList()
        self._lists = {MISSION: self, FENCE: self.fence, RALLY: self.rally}
        self._uploads: dict = {}  # (peer, mission_type): _Upload

    @property
    def seq_offset(self) -> int:
        """Sequence number of the core's waypoint 0."""
        return 1 if self.home_item else 0

    def stored(self) -> dict[int, list[Item]]:
        """Each list's items (a new list object whenever it changes)."""
        return {kind: lst.items for kind, lst in self._lists.items()}

    # ---- the mission as a list ----------------------------------------------------------------------------

    @staticmethod
    def check(item: Item) -> int:
        return item.check()

    def install(self, items: list[Item], origin: Origin, home_ned_m: np.ndarray) -> str:
        """Compile `items` and hand them to the core; the refusal ("" when installed)."""
        refused = self.accept(items, origin, home_ned_m)
        return "" if refused is None else refused.why or "refused"

    def accept(self, items: list[Item], origin: Origin, home_ned_m: np.ndarray) -> Refusal | None:
        """Compile `items` (RTL going to `home_ned_m`), check every waypoint against the limits and hand
        them to the core; the refusal, naming the coordinate's code for a limit (PARAM7 depth, PARAM5_X
        horizontal)."""
        core = self.core
        here = core.x12[POS] if np.all(np.isfinite(core.x12)) else np.zeros(3)
        surface_m = core.limits.surface_depth_m
        plan = compile_plan(items, origin, home_ned_m, here, core.circle_radius_m, surface_m, self.seq_offset)
        if isinstance(plan, tuple):
            result, index = plan
            return Refusal(result, index, result_name(result), items[index].command)
        for waypoint, index in zip(plan.waypoints, plan.item_of, strict=True):
            limit = core.limits.position_refusal(waypoint.pos_ned_m)
            if limit is not None:
                vertical = "DEPTH" in limit or "ALT" in limit
                return Refusal(PARAM7 if vertical else PARAM5_X, index, limit)
        result = core.set_mission(plan.waypoints)
        if not result.ok:
            return Refusal(mavlink.MAV_MISSION_DENIED, why=result.reason)
        self.items, self.item_of = items, plan.item_of
        return None

    def clear_list(self) -> bool:
        """The mission cleared; refused while flying it in AUTO."""
        if not self.core.set_mission([]).ok:
            return False
        self.items, self.item_of = [], []
        return True

    def seq_of(self, index: int) -> int:
        """The sequence number of the item that the core's waypoint `index` flies."""
        return (self.item_of[index] if index < len(self.item_of) else index) + self.seq_offset

    def waypoint_of(self, seq: int) -> int | None:
        """The core's first waypoint flying item `seq` or one after it (None: none does)."""
        return next((k for k, i in enumerate(self.item_of) if i >= seq - self.seq_offset), None)

    # ---- the protocol, for every list ---------------------------------------------------------------------

    def restore(self, mission_type: int, items: list[Item], origin: Origin, home_ned_m: np.ndarray) -> str:
        """A fence or rally list saved before a restart, installed again: what to tell the user."""
        name = LIST_NAMES[mission_type]
        refused = self._lists[mission_type].accept(items, origin, home_ned_m)
        if refused is not None:
            return f"saved {name} refused now (item {refused.index}: {refused.why}): not loaded"
        return f"{name} of {len(items)} item{'s' * (len(items) != 1)} restored"

    def _ack(self, target, result: int, mission_type: int):
        return mavlink.MAVLink_mission_ack_message(*target, result, mission_type)

    def _request(self, upload: _Upload):
        return mavlink.MAVLink_mission_request_int_message(
            *upload.target, len(upload.items), upload.mission_type
        )

    def _refuse(self, upload: _Upload, refusal: Refusal, offset: int) -> list:
        """The STATUSTEXT naming the refused item (when one is), then the MISSION_ACK."""
        replies = []
        if refusal.index is not None:
            label = self._lists[upload.mission_type].label
            replies.append(statustext(label, refusal.index + offset, refusal))
        return [*replies, self._ack(upload.target, refusal.result, upload.mission_type)]

    def on_count(self, peer, target, count: int, mission_type: int, now_s: float) -> list:
        """MISSION_COUNT: start an upload (a count of 0 clears the list)."""
        if mission_type not in self._lists:
            return [self._ack(target, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if count > MAX_ITEMS:
            return [self._ack(target, mavlink.MAV_MISSION_NO_SPACE, mission_type)]
        self._uploads.pop((peer, mission_type), None)
        if count == 0:
            return [self.clear(target, mission_type)]
        upload = _Upload(target, mission_type, count, [], now_s + REQUEST_TIMEOUT_S)
        self._uploads[peer, mission_type] = upload
        return [self._request(upload)]

    def on_item(self, peer, msg, origin: Origin, home_ned_m: np.ndarray, now_s: float) -> list:
        """MISSION_ITEM_INT (or MISSION_ITEM) of an upload: checked, stored, next requested or finished (a
        mission's plan compiled with RTL going to `home_ned_m`)."""
        upload = self._uploads.get((peer, msg.mission_type))
        if upload is None:
            return []
        expected = len(upload.items)
        if msg.seq < expected:  # a duplicate: our request crossed their resend
            return []
        key = (peer, msg.mission_type)
        if msg.seq > expected:
            del self._uploads[key]
            return [self._ack(upload.target, mavlink.MAV_MISSION_INVALID_SEQUENCE, upload.mission_type)]
        lst = self._lists[upload.mission_type]
        item = Item.from_message(msg)
        result = lst.check(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            del self._uploads[key]
            return self._refuse(upload, Refusal(result, msg.seq, result_name(result), item.command), 0)
        upload.items.append(item)
        upload.deadline_s, upload.retries = now_s + REQUEST_TIMEOUT_S, 0
        if len(upload.items) < upload.count:
            return [self._request(upload)]
        del self._uploads[key]
        refused = lst.accept(upload.items[lst.seq_offset :], origin, home_ned_m)
        if refused is not None:
            return self._refuse(upload, refused, lst.seq_offset)
        return [self._ack(upload.target, mavlink.MAV_MISSION_ACCEPTED, upload.mission_type)]

    def on_timer(self, now_s: float) -> list:
        """(peer, message): re-requests of overdue items, and the cancel of uploads that stopped."""
        out = []
        for (peer, mission_type), upload in list(self._uploads.items()):
            if now_s < upload.deadline_s:
                continue
            if upload.retries >= REQUEST_RETRIES:
                del self._uploads[peer, mission_type]
                cancelled = self._ack(upload.target, mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)
                out.append((peer, cancelled))
            else:
                upload.retries += 1
                upload.deadline_s = now_s + REQUEST_TIMEOUT_S
                out.append((peer, self._request(upload)))
        return out

    def on_request_list(self, target, mission_type: int) -> list:
        """MISSION_REQUEST_LIST: the count (the mission's with home for ArduPilot)."""
        lst = self._lists.get(mission_type)
        if lst is None:
            return [self._ack(target, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        return [mavlink.MAVLink_mission_count_message(*target, len(lst.items) + lst.seq_offset, mission_type)]

    def on_request(self, target, seq: int, mission_type: int, origin: Origin, home_ned_m: np.ndarray) -> list:
        """MISSION_REQUEST_INT: one stored item."""
        lst = self._lists.get(mission_type)
        if lst is None or not 0 <= seq < len(lst.items) + lst.seq_offset:
            return [self._ack(target, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if seq < lst.seq_offset:
            return [home_item(origin, home_ned_m).message(target, seq, False)]
        current = mission_type == MISSION and seq == self.seq_of(self.core.mission_current)
        return [lst.items[seq - lst.seq_offset].message(target, seq, current, mission_type)]

    def clear(self, target, mission_type: int):
        """MISSION_CLEAR_ALL (or a count of 0) of one list, or of all three (MAV_MISSION_TYPE_ALL): the
        mission's clear is refused while flying it in AUTO, and then nothing is cleared."""
        every = mission_type == mavlink.MAV_MISSION_TYPE_ALL
        if not every and mission_type not in self._lists:
            return self._ack(target, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
        first = self if every else self._lists[mission_type]
        if not first.clear_list():
            return self._ack(target, mavlink.MAV_MISSION_DENIED, mission_type)
        if every:
            self.fence.clear_list()
            self.rally.clear_list()
        return self._ack(target, mavlink.MAV_MISSION_ACCEPTED, mission_type)
