"""The parameter protocol, as ArduPilot's GCS_Param: PARAM_REQUEST_LIST, PARAM_REQUEST_READ (index ≥ 0 wins,
else the name) and PARAM_SET, each answered with PARAM_VALUE.

A PARAM_SET is validated (`Params.set`) and applied to the core (`apply_params`); a refused value is answered
with PARAM_VALUE echoing the unchanged value and a STATUSTEXT saying why, a change is echoed to every ground
station and handed to the components that apply it (`link.param_hooks`). Integers go on the wire as the
identity encodes them (ArduPilot: the value as a float; PX4: the int32's bytes).
"""

from pymavlink.dialects.v20 import common as mavlink

from autopilot.params import apply_params

__all__ = ["MESSAGE_HANDLERS", "param_value"]

INT_PARAM_TYPES = frozenset(range(mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_INT64 + 1)) - {
    mavlink.MAV_PARAM_TYPE_REAL32
}


def param_value(link, index: int) -> mavlink.MAVLink_param_value_message:
    """PARAM_VALUE of the parameter at `index`."""
    d, value = link.params.by_index(index)
    if d.integer:
        wire, kind = link.identity.encode_int(int(value)), mavlink.MAV_PARAM_TYPE_INT32
    else:
        wire, kind = value, mavlink.MAV_PARAM_TYPE_REAL32
    return mavlink.MAVLink_param_value_message(d.name.encode(), wire, kind, len(link.params), index)


def on_request_list(link, peer, msg, now_s: float) -> None:
    if link.for_us(msg):
        for index in range(len(link.params)):
            link.send(peer, param_value(link, index))


def on_request_read(link, peer, msg, now_s: float) -> None:
    if not link.for_us(msg):
        return
    params = link.params
    if msg.param_index >= 0:
        index = msg.param_index if msg.param_index < len(params) else None
    else:
        index = params.index(msg.param_id) if msg.param_id in params else None
    if index is None:
        link.refuse(f"Param {msg.param_id or msg.param_index}: unknown", now_s)
    else:
        link.send(peer, param_value(link, index))


def on_set(link, peer, msg, now_s: float) -> None:
    if not link.for_us(msg):
        return
    params, name = link.params, msg.param_id
    if name not in params:
        link.refuse(f"Param {name}: unknown")
        return
    index = params.index(name)
    value = msg.param_value
    if msg.param_type in INT_PARAM_TYPES:
        value = link.identity.decode_int(value)
    old = params.value(name)
    reason = params.set(name, value)
    if not reason:
        reason = apply_params(params, link.core, [name])
        if reason:
            params.set(name, old)
    if reason:
        link.refuse(reason)
        link.send(peer, param_value(link, index))
        return
    link.broadcast(param_value(link, index))
    if name in link.param_hooks:
        link.param_hooks[name](params.value(name))
    if params.defs[index].restart and value != old:
        link.statustext(mavlink.MAV_SEVERITY_NOTICE, f"{name}: takes effect after a restart")


MESSAGE_HANDLERS = {
    "PARAM_REQUEST_LIST": on_request_list,
    "PARAM_REQUEST_READ": on_request_read,
    "PARAM_SET": on_set,
}
