"""The web ground station's MAVLink side: one UDP socket, every autopilot that streams to it.

It is a ground station like any other (sysid 255, MAV_COMP_ID_MISSIONPLANNER): it listens where autopilots
stream (UDP 14550, sim.wire.ports), answers each vehicle from the address it heard it on, sends a GCS
heartbeat at 1 Hz, and asks for things with the ordinary messages: COMMAND_LONG (arm, mode) answered by
COMMAND_ACK, PARAM_SET (the controller) answered by PARAM_VALUE, SET_POSITION_TARGET_LOCAL_NED (a hover
target) confirmed by POSITION_TARGET_LOCAL_NED. Refusals carry the vehicle's STATUSTEXT as their reason.

A background thread receives; the requests block their caller (a viser callback thread) until the answer
arrives or the tries run out.

With a signing key it signs what it sends and hears only correctly signed messages
(`sim.wire.signing`).
"""

import contextlib
import math
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from sim.wire.datagram import pack, parse_datagram
from sim.wire.identity import IDENTITIES, Identity
from sim.wire.names import CONTROLLERS, Mode
from sim.wire.position_target import MASK_POSITION_YAW
from sim.wire.signing import Signing

__all__ = ["GroundLink", "Reply", "VehicleLinkState"]

GCS_SYSID, GCS_COMPID = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
HEARTBEAT_PERIOD_S = 1.0
LINK_TIMEOUT_S = 3.0  # a vehicle whose heartbeat is older is shown as lost (MAVSDK's 3 s)
TRIES, ANSWER_WAIT_S = 3, 1.5  # as tidehold-gcs: an answer may take a while on a loaded machine
REASON_WAIT_S = 0.3  # a refusal's STATUSTEXT follows its ACK closely
POSITION_TOLERANCE_M = 1e-3
TEXTS_KEPT = 20


@dataclass(frozen=True)
class Reply:
    """What a request came to: ok, and a line for the user (the ACK, or the refusal and its reason)."""

    ok: bool
    text: str


@dataclass
class VehicleLinkState:
    """One vehicle as its MAVLink stream shows it (component 1 of a system id)."""

    sysid: int
    address: tuple[str, int]
    identity: Identity
    heartbeat_s: float  # time.monotonic() of the last heartbeat
    armed: bool = False
    custom_mode: int = 0
    position_ned_m: tuple[float, float, float] | None = None  # LOCAL_POSITION_NED
    target_ned_m: tuple[float, float, float] | None = None  # POSITION_TARGET_LOCAL_NED
    texts: deque = field(default_factory=lambda: deque(maxlen=TEXTS_KEPT))  # (time.monotonic(), text)

    @property
    def mode(self) -> Mode | None:
        return self.identity.mode_from_custom(self.custom_mode)

    def mode_name(self) -> str:
        mode = self.mode
        return self.identity.mode_name(mode) if mode is not None else f"mode {self.custom_mode}"


class GroundLink:
    """The MAVLink ground station of the web GCS.

    Parameters
    ----------
    listen : (host, port) to bind, where autopilots stream (port 0: any free one)
    key : MAVLink 2 signing key (None: unsigned)
    """

    def __init__(self, listen: tuple[str, int], key: bytes | None = None):
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(listen)
        self._sock.settimeout(0.1)
        self.signing = Signing(key)
        self._mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.signing.attach(self._mav, link_id=0)
        self._parsers: dict = {}
        self._changed = threading.Condition()
        self.vehicles: dict[int, VehicleLinkState] = {}
        self._acks: dict[tuple[int, int], int] = {}  # (sysid, command) → MAV_RESULT
        self._params: dict[tuple[int, str], float] = {}  # (sysid, name) → last PARAM_VALUE
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavlink-rx", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._sock.close()

    def alive(self, sysid: int) -> bool:
        v = self.vehicles.get(sysid)
        return v is not None and time.monotonic() - v.heartbeat_s < LINK_TIMEOUT_S

    # ---- requests -----------------------------------------------------------------------------------------

    def arm(self, sysid: int, arm: bool) -> Reply:
        """COMPONENT_ARM_DISARM; the reply is the COMMAND_ACK (with the refusal's reason)."""
        what = "Arm" if arm else "Disarm"
        return self._command(sysid, what, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def set_mode(self, sysid: int, mode: Mode) -> Reply:
        """DO_SET_MODE with the vehicle identity's custom mode number."""
        v = self.vehicles.get(sysid)
        if v is None:
            return Reply(False, f"vehicle {sysid} not heard on MAVLink")
        number = v.identity.custom_mode(mode)
        main, sub = (
            ((number >> 16) & 0xFF, (number >> 24) & 0xFF) if v.identity.bytewise_ints else (number, 0)
        )
        return self._command(
            sysid,
            f"Mode {v.identity.mode_name(mode)}",
            mavlink.MAV_CMD_DO_SET_MODE,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            main,
            sub,
        )

    def set_controller(self, sysid: int, name: str) -> Reply:
        """PARAM_SET CTRL_TYPE to the controller's index; the vehicle's PARAM_VALUE echo tells the outcome."""
        v = self.vehicles.get(sysid)
        if v is None:
            return Reply(False, f"vehicle {sysid} not heard on MAVLink")
        if name not in CONTROLLERS:
            return Reply(False, f"unknown controller {name!r}")
        value = float(CONTROLLERS.index(name))
        message = mavlink.MAVLink_param_set_message(
            sysid,
            AUTOPILOT_COMPID,
            b"CTRL_TYPE",
            v.identity.encode_int(int(value)),
            mavlink.MAV_PARAM_TYPE_INT32,
        )
        since = time.monotonic()
        with self._changed:
            self._params.pop((sysid, "CTRL_TYPE"), None)
        for _ in range(TRIES):
            self._send(sysid, message)
            if self._wait(lambda: (sysid, "CTRL_TYPE") in self._params, ANSWER_WAIT_S):
                echoed = self._params[(sysid, "CTRL_TYPE")]
                if echoed == value:
                    return Reply(True, f"Controller {name}: accepted")
                kept = CONTROLLERS[int(echoed)] if 0 <= echoed < len(CONTROLLERS) else f"{echoed:g}"
                return Reply(
                    False, self._with_reason(sysid, f"Controller {name}: refused, kept {kept}", since)
                )
        return Reply(False, f"Controller {name}: no answer")

    def go_to(self, sysid: int, pos_ned_m: tuple[float, float, float], yaw_rad: float) -> Reply:
        """SET_POSITION_TARGET_LOCAL_NED; accepted when POSITION_TARGET_LOCAL_NED reports it, refused with
        the vehicle's STATUSTEXT (e.g. not in GUIDED)."""
        if not all(math.isfinite(x) for x in (*pos_ned_m, yaw_rad)):
            return Reply(False, "Go: the target must be finite numbers")
        if sysid not in self.vehicles:
            return Reply(False, f"vehicle {sysid} not heard on MAVLink")
        n, e, d = (float(x) for x in pos_ned_m)
        message = mavlink.MAVLink_set_position_target_local_ned_message(
            0,
            sysid,
            AUTOPILOT_COMPID,
            mavlink.MAV_FRAME_LOCAL_NED,
            MASK_POSITION_YAW,
            n,
            e,
            d,
            0,
            0,
            0,
            0,
            0,
            0,
            float(yaw_rad),
            0,
        )
        since = time.monotonic()

        def reported() -> bool:
            t = self.vehicles[sysid].target_ned_m
            return t is not None and math.dist(t, (n, e, d)) < POSITION_TOLERANCE_M

        with self._changed:
            self.vehicles[sysid].target_ned_m = None  # only a report after this request counts

        for _ in range(TRIES):
            self._send(sysid, message)
            if self._wait(reported, ANSWER_WAIT_S):
                return Reply(True, f"Go {n:.2f} {e:.2f} {d:.2f} m: target set")
            if self._reason(sysid, since):
                break
        return Reply(False, self._with_reason(sysid, "Go: target not taken", since))

    # ---- internals ----------------------------------------------------------------------------------------

    def _command(self, sysid: int, what: str, command: int, *params: float) -> Reply:
        if sysid not in self.vehicles:
            return Reply(False, f"vehicle {sysid} not heard on MAVLink")
        p = [*params, *[0.0] * (7 - len(params))]
        since = time.monotonic()
        with self._changed:
            self._acks.pop((sysid, command), None)
        for attempt in range(TRIES):
            self._send(
                sysid, mavlink.MAVLink_command_long_message(sysid, AUTOPILOT_COMPID, command, attempt, *p)
            )
            if self._wait(lambda: (sysid, command) in self._acks, ANSWER_WAIT_S):
                result = self._acks[(sysid, command)]
                name = mavlink.enums["MAV_RESULT"][result].name.removeprefix("MAV_RESULT_")
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    return Reply(True, f"{what}: {name}")
                self._wait(lambda: self._reason(sysid, since), REASON_WAIT_S)
                return Reply(False, self._with_reason(sysid, f"{what}: {name}", since))
        return Reply(False, f"{what}: no COMMAND_ACK")

    def _reason(self, sysid: int, since_s: float) -> str | None:
        texts = [text for t, text in self.vehicles[sysid].texts if t >= since_s]
        return texts[-1] if texts else None

    def _with_reason(self, sysid: int, line: str, since_s: float) -> str:
        reason = self._reason(sysid, since_s)
        return f"{line} — {reason}" if reason else line

    def _wait(self, condition, timeout_s: float):
        """condition()'s first true value within timeout_s (checked whenever a message arrives)."""
        with self._changed:
            return self._changed.wait_for(condition, timeout_s)

    def _send(self, sysid: int, message) -> None:
        v = self.vehicles.get(sysid)
        if v is None:
            return
        with self._send_lock:
            data = pack(self._mav, message)
        with contextlib.suppress(OSError):  # the vehicle went away: its heartbeat will say so
            self._sock.sendto(data, v.address)

    def _run(self) -> None:
        next_heartbeat_s = 0.0
        heartbeat = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
        )
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_heartbeat_s:
                next_heartbeat_s = now + HEARTBEAT_PERIOD_S
                with self._send_lock:
                    self.signing.tick(self._mav)
                for sysid in list(self.vehicles):
                    self._send(sysid, heartbeat)
            try:
                data, addr = self._sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            parser = self._parsers.get(addr)
            if parser is None:
                parser = self._parsers[addr] = mavlink.MAVLink(None)
                parser.robust_parsing = True
                self.signing.attach(parser, link_id=0)
            with self._changed:
                for m in parse_datagram(parser, data):
                    self._on_message(m, addr, time.monotonic())
                self._changed.notify_all()

    def _on_message(self, m, addr, now_s: float) -> None:
        if m.get_srcComponent() != AUTOPILOT_COMPID:
            return
        sysid, kind = m.get_srcSystem(), m.get_type()
        v = self.vehicles.get(sysid)
        if kind == "HEARTBEAT":
            if m.type == mavlink.MAV_TYPE_GCS:
                return
            identity = next(
                (i for i in IDENTITIES.values() if i.autopilot == m.autopilot), IDENTITIES["ardusub"]
            )
            if v is None:
                v = self.vehicles[sysid] = VehicleLinkState(sysid, addr, identity, now_s)
            v.address, v.identity, v.heartbeat_s = addr, identity, now_s
            v.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            v.custom_mode = m.custom_mode
            return
        if v is None:
            return
        if kind == "COMMAND_ACK":
            self._acks[(sysid, m.command)] = m.result
        elif kind == "STATUSTEXT":
            v.texts.append((now_s, m.text))
        elif kind == "PARAM_VALUE":
            value = (
                m.param_value
                if m.param_type == mavlink.MAV_PARAM_TYPE_REAL32
                else v.identity.decode_int(m.param_value)
            )
            self._params[(sysid, m.param_id)] = float(value)
        elif kind == "LOCAL_POSITION_NED":
            v.position_ned_m = (m.x, m.y, m.z)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            v.target_ned_m = (m.x, m.y, m.z)
