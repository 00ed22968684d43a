"""Navigation commands with a sub's meaning, as ArduSub answers them (`GCS_MAVLINK_Sub`), and the origin.

NAV_LOITER_UNLIM holds position (POSHOLD), NAV_LAND surfaces (SURFACE), DO_CHANGE_SPEED sets the speed over
ground of GUIDED and AUTO (ArduSub's `wp_nav.set_speed_NE`: param2 > 0, speed types ground/air only).
NAV_RETURN_TO_LAUNCH, which ArduSub has no mode for, flies to home at the surface (SURFACE_DEPTH) in GUIDED,
as ArduSub's mission RTL item does (`Sub::do_RTL`: home is always at the surface). DO_SET_HOME moves home
(param1 1: here; else the location), at the surface. SET_GPS_GLOBAL_ORIGIN sets the ORIGIN_* parameters and
answers GPS_GLOBAL_ORIGIN (ArduSub answers it only while its EKF has no origin yet; Tidehold always has one,
from the parameters).
"""

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import Target
from autopilot.gcs_link import streams
from autopilot.gcs_link.guided import location_ned
from autopilot.params import apply_params
from sim.model.x12 import POS
from sim.wire.names import Mode

__all__ = ["MESSAGE_HANDLERS", "change_speed", "do_set_home", "land", "loiter_unlim", "return_to_launch"]

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
SPEED_TYPES = (mavlink.SPEED_TYPE_AIRSPEED, mavlink.SPEED_TYPE_GROUNDSPEED)  # airspeed read as ground speed


def _mode(link, mode: Mode) -> int:
    return ACCEPTED if link.core.set_mode(mode).ok else FAILED


def loiter_unlim(link, peer, p):
    return _mode(link, Mode.POSITION_HOLD), []


def land(link, peer, p):
    return _mode(link, Mode.SURFACE), []


def return_to_launch(link, peer, p):
    core = link.core
    if core.mode is not Mode.GUIDED and not core.set_mode(Mode.GUIDED).ok:
        return FAILED, []
    home = np.array([link.home_ned_m[0], link.home_ned_m[1], core.limits.surface_depth_m])
    ok = core.set_target(Target(home, core.target.yaw_rad)).ok
    return (ACCEPTED if ok else FAILED), []


def change_speed(link, peer, p):
    """param1 speed type, param2 speed [m/s] (> 0); -1 and other types: DENIED, as ArduSub."""
    if not (math.isfinite(p[1]) and p[1] > 0) or p[0] not in SPEED_TYPES:
        link.refuse("Change speed: ground speed > 0 only")
        return DENIED, []
    link.core.speed_m_s = p[1]
    return ACCEPTED, []


def do_set_home(link, peer, p, frame: int):
    """param1 1: home here; 0: at the location (x, y degE7; its altitude is ignored: home is at the
    surface)."""
    core = link.core
    if p[0] == 1:
        if not np.all(np.isfinite(core.x12)):
            return FAILED, []
        home = core.x12[POS].copy()
    else:
        home = location_ned(frame, p[4], p[5], 0.0, link.origin)
        if isinstance(home, str):
            link.refuse(f"Set home refused: {home}")
            return DENIED, []
    link.home_ned_m = np.array([home[0], home[1], 0.0])
    return ACCEPTED, [streams.home_position(link)]


def _origin_refusal(link, msg) -> str:
    """SET_GPS_GLOBAL_ORIGIN (lat, lon degE7, alt mm AMSL) → the ORIGIN_* parameters; the refusal or ""."""
    values = {
        "ORIGIN_LAT": msg.latitude * 1e-7,
        "ORIGIN_LON": msg.longitude * 1e-7,
        "ORIGIN_ALT_M": msg.altitude * 1e-3,
    }
    for name, value in values.items():
        reason = link.params.check(name, value)
        if reason:
            return f"Origin refused: {reason}"
    for name, value in values.items():
        link.params.set(name, value)
    apply_params(link.params, link.core, list(values))
    return ""


def on_set_gps_global_origin(link, peer, msg, now_s: float) -> None:
    """SET_GPS_GLOBAL_ORIGIN, answered with GPS_GLOBAL_ORIGIN to every ground station."""
    if msg.target_system != link.sysid:
        return
    reason = _origin_refusal(link, msg)
    if reason:
        link.refuse(reason)
    else:
        link.broadcast(streams.gps_global_origin(link))


MESSAGE_HANDLERS = {"SET_GPS_GLOBAL_ORIGIN": on_set_gps_global_origin}
