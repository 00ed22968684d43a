"""The MISSION_* messages on the link: each handed to the mission protocol (`mission.MissionProtocol`, as
ArduPilot's MissionItemProtocol) and its replies sent to the requester; a list (mission, fence, rally) a
request changed is saved (`mission_store`) before the MISSION_ACK, so that what was accepted is kept; after a
restart the saved mission is loaded again and, with AUTO_RESUME, AUTO resumed at the saved waypoint.

A MISSION_ITEM(_INT) with current = 2 or 3 is no upload but a guided request (`guided.guided_item`).
"""

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link import guided, streams
from sim.wire.mission_items import FENCE, RALLY
from sim.wire.names import Mode

__all__ = ["MESSAGE_HANDLERS", "restore", "resume_auto"]


def restore(link) -> None:
    """Load the saved fence, rally points and mission at start; AUTO_RESUME: resume AUTO at the mission's
    waypoint once state frames arrive."""
    for kind in (FENCE, RALLY):  # the fence first: the mission must keep it
        items, warning = link.mission_store.load(kind)
        if warning:
            link.warnings.append(warning)
        if items:
            link.warnings.append(link.mission.restore(kind, items, link.origin, link.home_ned_m))
    items, warning = link.mission_store.load()
    if warning:
        link.warnings.append(warning)
    if items and not link.mission.install(items, link.origin, link.home_ned_m):
        auto, current = link.mission_store.load_progress()
        if auto and link.params.value("AUTO_RESUME") and 0 <= current < len(link.core.mission):
            link.resume_at = current
            item = link.mission.seq_of(current)
            link.warnings.append(f"mission of {len(items)} items restored; resuming AUTO at item {item}")
        else:
            link.warnings.append(f"mission of {len(items)} items restored; holding, AUTO not resumed")
    elif items:
        link.warnings.append(f"saved mission refused now ({link.core.events[-1][1]}): not loaded")


def resume_auto(link) -> None:
    """AUTO_RESUME after a restart: back to AUTO at the saved waypoint once state frames arrive."""
    if link.resume_at is None or not np.all(np.isfinite(link.core.x12)):
        return
    seq, link.resume_at = link.resume_at, None
    if link.core.set_mission_current(seq).ok and link.core.set_mode(Mode.AUTO).ok:
        item = link.mission.seq_of(seq)
        link.statustext(mavlink.MAV_SEVERITY_NOTICE, f"Restarted: AUTO resumed at item {item}")


def _reply(link, peer, replies) -> None:
    for reply in replies:
        link.send(peer, reply)


def _kept(link, before: dict) -> None:
    """Save each list a request changed: before the MISSION_ACK, so that accepted is kept."""
    for kind, items in link.mission.stored().items():
        problem = link.mission_store.save(items, kind) if items is not before[kind] else None
        if problem:
            link.refuse(problem)


def on_count(link, peer, msg, now_s: float) -> None:
    if link.for_us(msg):
        before = link.mission.stored()
        replies = link.mission.on_count(peer.addr, link.source(msg), msg.count, msg.mission_type, now_s)
        _kept(link, before)
        _reply(link, peer, replies)


def on_item(link, peer, msg, now_s: float) -> None:
    if not link.for_us(msg):
        return
    if guided.is_guided_item(msg):  # a guided request (QGroundControl's "Go to location"), not an upload
        result = guided.guided_item(link, msg)
        link.send(peer, mavlink.MAVLink_mission_ack_message(*link.source(msg), result, msg.mission_type))
        return
    before = link.mission.stored()
    replies = link.mission.on_item(peer.addr, msg, link.origin, link.home_ned_m, now_s)
    _kept(link, before)
    _reply(link, peer, replies)


def on_request_list(link, peer, msg, now_s: float) -> None:
    if link.for_us(msg):
        _reply(link, peer, link.mission.on_request_list(link.source(msg), msg.mission_type))


def on_request_int(link, peer, msg, now_s: float) -> None:
    if link.for_us(msg):
        where = link.origin, link.home_ned_m
        _reply(link, peer, link.mission.on_request(link.source(msg), msg.seq, msg.mission_type, *where))


def on_clear_all(link, peer, msg, now_s: float) -> None:
    if link.for_us(msg):
        before = link.mission.stored()
        reply = link.mission.clear(link.source(msg), msg.mission_type)
        _kept(link, before)
        _reply(link, peer, [reply])


def on_set_current(link, peer, msg, now_s: float) -> None:
    if link.for_us(msg):
        index = link.mission.waypoint_of(msg.seq)
        link.core.set_mission_current(-1 if index is None else index)
        link.send(peer, streams.mission_current(link))


MESSAGE_HANDLERS = {
    "MISSION_COUNT": on_count,
    "MISSION_ITEM_INT": on_item,
    "MISSION_ITEM": on_item,
    "MISSION_REQUEST_LIST": on_request_list,
    "MISSION_REQUEST_INT": on_request_int,
    "MISSION_CLEAR_ALL": on_clear_all,
    "MISSION_SET_CURRENT": on_set_current,
}
