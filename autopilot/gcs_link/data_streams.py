"""REQUEST_DATA_STREAM (deprecated, still what MAVProxy and older ground stations send), as ArduPilot's
`GCS_MAVLINK::handle_request_data_stream`: it sets a stream group's SR0_ parameter and so the group's rate on
every link; MAV_DATA_STREAM_ALL sets every group but PARAMS. Unlike ArduPilot, which ignores them silently,
an unknown stream, a start_stop other than 0/1 or a rate out of the parameter's range is refused with a
STATUSTEXT and changes nothing.
"""

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs_link import streams

__all__ = ["MESSAGE_HANDLERS"]

GROUP_OF_STREAM = {  # MAV_DATA_STREAM_* → the SR0_ group (PARAMS and ADSB have no MAV_DATA_STREAM)
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: "RAW_SENS",
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: "EXT_STAT",
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: "RC_CHAN",
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: "RAW_CTRL",
    mavlink.MAV_DATA_STREAM_POSITION: "POSITION",
    mavlink.MAV_DATA_STREAM_EXTRA1: "EXTRA1",
    mavlink.MAV_DATA_STREAM_EXTRA2: "EXTRA2",
    mavlink.MAV_DATA_STREAM_EXTRA3: "EXTRA3",
}
ALL_GROUPS = tuple(g for g in streams.STREAM_GROUPS if g != "PARAMS")  # ArduPilot keeps PARAMS "internal"


def on_request_data_stream(link, peer, msg, now_s: float) -> None:
    if not link.for_us(msg):
        return
    stream = msg.req_stream_id
    if stream == mavlink.MAV_DATA_STREAM_ALL:
        groups = ALL_GROUPS
    elif stream in GROUP_OF_STREAM:
        groups = (GROUP_OF_STREAM[stream],)
    else:
        link.refuse(f"Data stream {stream}: unknown")
        return
    if msg.start_stop not in (0, 1):
        link.refuse(f"Data stream {stream}: start_stop must be 0 or 1, not {msg.start_stop}")
        return
    hz = msg.req_message_rate if msg.start_stop == 1 else 0
    reason = link.params.check(f"SR0_{groups[0]}", hz)  # every SR0_ has the same range
    if reason:
        link.refuse(reason)
        return
    for group in groups:
        link.params.set(f"SR0_{group}", hz)
        link.set_group_rate(group, hz)


MESSAGE_HANDLERS = {"REQUEST_DATA_STREAM": on_request_data_stream}
