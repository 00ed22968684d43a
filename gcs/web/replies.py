"""The web ground station's requests, each answered by a line for the page (`Reply`).

The page is a ground station like any other (`gcs.client.VehicleLink`: sysid 255, a heartbeat at 1 Hz): arm
and mode by COMMAND_LONG answered by COMMAND_ACK, the controller by PARAM_SET CTRL_TYPE answered by its
PARAM_VALUE echo, a hover target by SET_POSITION_TARGET_LOCAL_NED confirmed by POSITION_TARGET_LOCAL_NED.
Refusals carry the vehicle's STATUSTEXT as their reason. A request blocks its caller (a viser callback thread)
until the answer arrives or the tries run out.
"""

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from gcs.client import Ack, VehicleLink
from sim.wire.names import CONTROLLERS, Mode

__all__ = ["Reply", "arm", "go_to", "set_controller", "set_mode"]


@dataclass(frozen=True)
class Reply:
    """What a request came to: ok, and a line for the user (the ACK, or the refusal and its reason)."""

    ok: bool
    text: str


def not_heard(sysid: int) -> Reply:
    return Reply(False, f"vehicle {sysid} not heard on MAVLink")


def with_reason(line: str, reason: str | None) -> str:
    return f"{line} — {reason}" if reason else line


def _command(what: str, ask) -> Reply:
    try:
        ack: Ack = ask()
    except TimeoutError:
        return Reply(False, f"{what}: no COMMAND_ACK")
    return Reply(ack.ok, with_reason(f"{what}: {ack.short_name}", ack.reason))


def arm(link: VehicleLink, sysid: int, arm: bool) -> Reply:
    """COMPONENT_ARM_DISARM; the reply is the COMMAND_ACK (with the refusal's reason)."""
    if sysid not in link.vehicles:
        return not_heard(sysid)
    return _command("Arm" if arm else "Disarm", lambda: link.arm(sysid, arm))


def set_mode(link: VehicleLink, sysid: int, mode: Mode) -> Reply:
    """DO_SET_MODE with the vehicle identity's custom mode."""
    v = link.vehicles.get(sysid)
    if v is None:
        return not_heard(sysid)
    return _command(f"Mode {v.identity.mode_name(mode)}", lambda: link.set_mode(sysid, mode))


def set_controller(link: VehicleLink, sysid: int, name: str) -> Reply:
    """PARAM_SET CTRL_TYPE to the controller's index; the vehicle's PARAM_VALUE echo tells the outcome."""
    if sysid not in link.vehicles:
        return not_heard(sysid)
    if name not in CONTROLLERS:
        return Reply(False, f"unknown controller {name!r}")
    try:
        echo = link.param_set(sysid, "CTRL_TYPE", CONTROLLERS.index(name), mavlink.MAV_PARAM_TYPE_INT32)
    except TimeoutError:
        return Reply(False, f"Controller {name}: no answer")
    if echo.accepted:
        return Reply(True, f"Controller {name}: accepted")
    kept = CONTROLLERS[int(echo.value)] if 0 <= echo.value < len(CONTROLLERS) else f"{echo.value:g}"
    return Reply(False, with_reason(f"Controller {name}: refused, kept {kept}", echo.reason))


def go_to(link: VehicleLink, sysid: int, pos_ned_m: tuple[float, float, float], yaw_rad: float) -> Reply:
    """A hover target; taken when POSITION_TARGET_LOCAL_NED reports it, refused with the vehicle's STATUSTEXT
    (e.g. not in GUIDED)."""
    if not all(math.isfinite(x) for x in (*pos_ned_m, yaw_rad)):
        return Reply(False, "Go: the target must be finite numbers")
    if sysid not in link.vehicles:
        return not_heard(sysid)
    n, e, d = (float(x) for x in pos_ned_m)
    taken, reason = link.set_position_target(sysid, (n, e, d), float(yaw_rad))
    if taken:
        return Reply(True, f"Go {n:.2f} {e:.2f} {d:.2f} m: target set")
    return Reply(False, with_reason("Go: target not taken", reason))
