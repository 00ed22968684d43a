"""The one ground-side MAVLink client: what `tidehold-gcs`, the web ground station and the tests speak.

A `VehicleLink` is one UDP socket as a ground station (sysid 255, MAV_COMP_ID_MISSIONPLANNER):
`udpin:HOST:PORT` listens where autopilots stream and answers each vehicle at the address it heard it on;
`udpout:HOST:PORT` sends to one autopilot's port. A background thread receives; it tracks every vehicle's
heartbeat (system id, identity ArduSub or PX4 by HEARTBEAT.autopilot, armed, mode), its latest message of
each kind and its STATUSTEXTs, and sends the ground station's own heartbeat at 1 Hz (unless asked not to: a
one-shot command line must not start the vehicle's GCS failsafe with a heartbeat that then stops). Without
its heartbeat a `udpout` link says hello with a TIMESYNC request at the same rate instead: an autopilot
answers whoever writes to its port, and a time request starts no failsafe.

Requests block their caller until the answer arrives or the tries run out: COMMAND_LONG / COMMAND_INT
answered by COMMAND_ACK, PARAM_SET answered by its PARAM_VALUE echo, the mission protocol (MISSION_ITEM_INT)
ending in MISSION_ACK. A refusal's reason is the vehicle's latest STATUSTEXT since the request began
(`reason`). No answer after every try raises TimeoutError; the vehicle saying no without an ACK (an unknown
parameter, a request for a mission item that does not exist), or a request the vehicle cannot take as asked,
raises `RefusedError`.

With a signing key it signs what it sends and hears only correctly signed messages (`sim.wire.signing`).
"""

import contextlib
import math
import queue
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from sim.wire.datagram import pack, parse_datagram
from sim.wire.identity import IDENTITIES, Identity
from sim.wire.mission_items import MISSION, Item
from sim.wire.names import Mode
from sim.wire.ports import is_loopback
from sim.wire.position_target import MASK_POSITION_YAW, YAW_IGNORE
from sim.wire.signing import Signing

__all__ = [
    "Ack",
    "Inbox",
    "ParamEcho",
    "ParamValue",
    "RefusedError",
    "VehicleLink",
    "VehicleState",
    "identity_of",
]

GCS_SYSID, GCS_COMPID = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
HEARTBEAT_PERIOD_S = 1.0
LINK_TIMEOUT_S = 3.0  # a vehicle whose heartbeat is older is lost (MAVSDK's 3 s)
TRIES, ANSWER_WAIT_S = 3, 1.5  # an answer may take a while on a loaded machine
REASON_WAIT_S = 0.3  # a refusal's STATUSTEXT follows its ACK closely
MISSION_WAIT_S = 5.0  # the next request of a mission upload, the count of a download
TEXTS_KEPT = 20
POSITION_TOLERANCE_M = 1e-3


class RefusedError(Exception):
    """A request the vehicle refused without an ACK to carry it, or cannot take as asked; why in the text."""


def identity_of(heartbeat) -> Identity:
    """The identity a HEARTBEAT shows (ArduSub when its autopilot is neither)."""
    return next((i for i in IDENTITIES.values() if i.autopilot == heartbeat.autopilot), IDENTITIES["ardusub"])


@dataclass(frozen=True)
class Ack:
    """A COMMAND_ACK or MISSION_ACK: its result code, the code's MAVLink name, the vehicle's reason."""

    code: int  # MAV_RESULT or MAV_MISSION_RESULT (ACCEPTED is 0 in both)
    name: str  # e.g. MAV_RESULT_DENIED, MAV_MISSION_INVALID_PARAM5_X (the number when unknown)
    reason: str | None  # the vehicle's STATUSTEXT after the request

    @property
    def ok(self) -> bool:
        return self.code == 0

    @property
    def short_name(self) -> str:
        """The name without its enum's prefix: DENIED, INVALID_PARAM5_X."""
        return self.name.removeprefix("MAV_RESULT_").removeprefix("MAV_MISSION_")

    @staticmethod
    def of(enum: str, code: int, reason: str | None) -> "Ack":
        entry = mavlink.enums[enum].get(code)
        return Ack(code, entry.name if entry is not None else str(code), reason)


@dataclass(frozen=True)
class ParamValue:
    """A PARAM_VALUE decoded by the vehicle's identity (integers are carried cast or bytewise)."""

    name: str
    value: float
    kind: int  # MAV_PARAM_TYPE
    index: int
    count: int


@dataclass(frozen=True)
class ParamEcho:
    """What a PARAM_SET came to: the value echoed, whether it is the one asked, the reason if not."""

    value: float
    accepted: bool
    reason: str | None


@dataclass
class VehicleState:
    """One vehicle as its MAVLink stream shows it (component 1 of a system id)."""

    sysid: int
    address: tuple[str, int]
    heartbeat: object  # its latest HEARTBEAT
    heartbeat_s: float  # time.monotonic() of it
    messages: dict = field(default_factory=dict)  # the latest message of each kind
    texts: deque = field(default_factory=lambda: deque(maxlen=TEXTS_KEPT))  # (time.monotonic(), text)

    @property
    def identity(self) -> Identity:
        return identity_of(self.heartbeat)

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def custom_mode(self) -> int:
        return self.heartbeat.custom_mode

    @property
    def mode(self) -> Mode | None:
        return self.identity.mode_from_custom(self.custom_mode)

    def mode_name(self) -> str:
        mode = self.mode
        return self.identity.mode_name(mode) if mode is not None else f"mode {self.custom_mode}"

    def mode_named(self, name: str) -> Mode | None:
        """The mode of the identity's name (GUIDED, POSHOLD, OFFBOARD, ...) or ours (POSITION_HOLD, ...)."""
        wanted = name.upper()
        return next((m for m in self.identity.modes if wanted in (self.identity.mode_name(m), m.name)), None)

    def param(self, m) -> ParamValue:
        value = m.param_value
        if m.param_type != mavlink.MAV_PARAM_TYPE_REAL32:
            value = self.identity.decode_int(value)
        return ParamValue(m.param_id, float(value), m.param_type, m.param_index, m.param_count)


class Inbox:
    """The messages of some kinds from one vehicle, in order of arrival, from when it was opened."""

    def __init__(self, sysid: int, kinds: frozenset[str]):
        self.sysid, self.kinds = sysid, kinds
        self._queue: queue.SimpleQueue = queue.SimpleQueue()

    def put(self, m) -> None:
        self._queue.put(m)

    def next(self, timeout_s: float, condition: Callable = lambda m: True):
        """The next message satisfying `condition`, or None after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                m = self._queue.get(timeout=left)
            except queue.Empty:
                return None
            if condition(m):
                return m
        return None


def parse_url(url: str) -> tuple[bool, tuple[str, int]]:
    """(listen, (host, port)) of udpin:HOST:PORT (udp: too) or udpout:HOST:PORT; ValueError otherwise."""
    scheme, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if scheme not in ("udpin", "udp", "udpout") or not host or not port.isdigit() or int(port) > 65535:
        raise ValueError("a connection is udpin:HOST:PORT or udpout:HOST:PORT")
    return scheme != "udpout", (host, int(port))


class VehicleLink:
    """A ground station's MAVLink link to the vehicles it hears.

    Parameters
    ----------
    url : udpin:HOST:PORT (listen; port 0: any free one) or udpout:HOST:PORT (ValueError otherwise; OSError
          when the socket cannot open)
    key : MAVLink 2 signing key (None: unsigned)
    heartbeat : send the ground station's heartbeat at 1 Hz
    """

    def __init__(self, url: str, key: bytes | None = None, heartbeat: bool = True):
        listen, address = parse_url(url)
        self._remote = None if listen else address
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # udpout: any free port, on loopback when the vehicle is there
            self._sock.bind(address if listen else ("127.0.0.1" if is_loopback(address[0]) else "0.0.0.0", 0))
        except OSError:
            self._sock.close()
            raise
        self._sock.settimeout(0.1)
        self._heartbeat = heartbeat
        self.signing = Signing(key)
        self._mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.signing.attach(self._mav, link_id=0)
        self._parsers: dict = {}
        self._changed = threading.Condition()  # guards vehicles and inboxes; notified on every datagram
        self.vehicles: dict[int, VehicleState] = {}
        self._inboxes: list[Inbox] = []
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mavlink-rx", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._sock.close()

    def __enter__(self) -> "VehicleLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- the vehicles' state ------------------------------------------------------------------------------

    def alive(self, sysid: int) -> bool:
        v = self.vehicles.get(sysid)
        return v is not None and time.monotonic() - v.heartbeat_s < LINK_TIMEOUT_S

    def wait_vehicle(self, timeout_s: float, sysid: int | None = None) -> VehicleState | None:
        """The first vehicle heard (or vehicle `sysid`) within timeout_s, else None."""

        def heard():
            return next((v for s, v in self.vehicles.items() if sysid in (None, s)), None)

        with self._changed:
            return self._changed.wait_for(heard, timeout_s)

    def wait_state(self, sysid: int, condition: Callable[[VehicleState], bool], timeout_s: float) -> bool:
        """Whether vehicle `sysid`'s state satisfies `condition` within timeout_s."""
        with self._changed:
            return self._changed.wait_for(lambda: condition(self.vehicles[sysid]), timeout_s)

    @contextlib.contextmanager
    def inbox(self, sysid: int, *kinds: str) -> Iterator[Inbox]:
        """The messages of `kinds` from vehicle `sysid` arriving while the block runs."""
        box = Inbox(sysid, frozenset(kinds))
        with self._changed:
            self._inboxes.append(box)
        try:
            yield box
        finally:
            with self._changed:
                self._inboxes.remove(box)

    def wait(self, sysid: int, kinds: str | tuple, timeout_s: float, condition: Callable = lambda m: True):
        """The next message of `kinds` from vehicle `sysid` satisfying `condition` (None after timeout_s)."""
        with self.inbox(sysid, *((kinds,) if isinstance(kinds, str) else kinds)) as box:
            return box.next(timeout_s, condition)

    def reason(self, sysid: int, since_s: float, wait_s: float = 0.0) -> str | None:
        """The vehicle's latest STATUSTEXT since since_s (time.monotonic()), waiting up to wait_s for one."""

        def latest():
            texts = [text for t, text in self.vehicles[sysid].texts if t >= since_s]
            return texts[-1] if texts else None

        with self._changed:
            return self._changed.wait_for(latest, wait_s)

    # ---- sending ------------------------------------------------------------------------------------------

    def send(self, sysid: int, message) -> None:
        """Send `message` to vehicle `sysid` (nothing when it was never heard)."""
        v = self.vehicles.get(sysid)
        if v is not None:
            self._send_to(v.address, message)

    def _send_to(self, address: tuple[str, int], message) -> None:
        with self._send_lock:
            data = pack(self._mav, message)
        with contextlib.suppress(OSError):  # the vehicle went away: its heartbeat will say so
            self._sock.sendto(data, address)

    # ---- commands -----------------------------------------------------------------------------------------

    def command_long(self, sysid: int, command: int, *params: float) -> Ack:
        """COMMAND_LONG, resent (confirmation counting up) until its COMMAND_ACK; TimeoutError without one."""
        p = [*params, *[0.0] * (7 - len(params))]
        return self._command(
            sysid,
            command,
            lambda attempt: mavlink.MAVLink_command_long_message(
                sysid, AUTOPILOT_COMPID, command, attempt, *p
            ),
        )

    def command_int(
        self, sysid: int, command: int, frame: int, params: tuple = (), x: int = 0, y: int = 0, z: float = 0.0
    ) -> Ack:
        """COMMAND_INT (params 1-4, x, y scaled integers, z), resent until its COMMAND_ACK."""
        p = [*params, *[0.0] * (4 - len(params))]
        return self._command(
            sysid,
            command,
            lambda _: mavlink.MAVLink_command_int_message(
                sysid, AUTOPILOT_COMPID, frame, command, 0, 0, *p, x, y, z
            ),
        )

    def _command(self, sysid: int, command: int, message: Callable[[int], object]) -> Ack:
        since = time.monotonic()
        with self.inbox(sysid, "COMMAND_ACK") as acks:
            for attempt in range(TRIES):
                self.send(sysid, message(attempt))
                ack = acks.next(ANSWER_WAIT_S, lambda m: m.command == command)
                if ack is not None:
                    wait = 0.0 if ack.result == mavlink.MAV_RESULT_ACCEPTED else REASON_WAIT_S
                    return Ack.of("MAV_RESULT", ack.result, self.reason(sysid, since, wait))
        raise TimeoutError(f"no answer to command {command}")

    def arm(self, sysid: int, arm: bool) -> Ack:
        return self.command_long(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def set_mode(self, sysid: int, mode: Mode) -> Ack:
        """DO_SET_MODE with the vehicle identity's custom mode (PX4: main and sub mode bytes)."""
        identity = self.vehicles[sysid].identity
        number = identity.custom_mode(mode)
        main, sub = ((number >> 16) & 0xFF, (number >> 24) & 0xFF) if identity.bytewise_ints else (number, 0)
        return self.command_long(
            sysid, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub
        )

    # ---- setpoints ----------------------------------------------------------------------------------------

    def send_position_target(self, sysid: int, pos_ned_m, yaw_rad: float | None = None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: a position (and a heading; None: the vehicle keeps its own)."""
        n, e, d = (float(x) for x in pos_ned_m)
        mask = MASK_POSITION_YAW | YAW_IGNORE if yaw_rad is None else MASK_POSITION_YAW
        yaw = 0.0 if yaw_rad is None else float(yaw_rad)
        self.send(
            sysid,
            mavlink.MAVLink_set_position_target_local_ned_message(
                0,
                sysid,
                AUTOPILOT_COMPID,
                mavlink.MAV_FRAME_LOCAL_NED,
                mask,
                n,
                e,
                d,
                0,
                0,
                0,
                0,
                0,
                0,
                yaw,
                0,
            ),
        )

    def set_position_target(
        self, sysid: int, pos_ned_m, yaw_rad: float | None = None
    ) -> tuple[bool, str | None]:
        """A position target resent until POSITION_TARGET_LOCAL_NED reports it: (taken, the vehicle's reason
        when it was not); the tries stop early when the vehicle says why."""
        since = time.monotonic()
        with self.inbox(sysid, "POSITION_TARGET_LOCAL_NED") as reports:
            for _ in range(TRIES):
                self.send_position_target(sysid, pos_ned_m, yaw_rad)
                if reports.next(
                    ANSWER_WAIT_S, lambda t: math.dist((t.x, t.y, t.z), pos_ned_m) < POSITION_TOLERANCE_M
                ):
                    return True, None
                if self.reason(sysid, since):
                    break
        return False, self.reason(sysid, since)

    # ---- parameters ---------------------------------------------------------------------------------------

    def param_read(self, sysid: int, name: str) -> ParamValue:
        """PARAM_REQUEST_READ by name; RefusedError with the STATUSTEXT naming it (an unknown name)."""
        with self.inbox(sysid, "PARAM_VALUE", "STATUSTEXT") as answers:
            for _ in range(TRIES):
                self.send(
                    sysid,
                    mavlink.MAVLink_param_request_read_message(sysid, AUTOPILOT_COMPID, name.encode(), -1),
                )
                m = answers.next(
                    ANSWER_WAIT_S,
                    lambda m: getattr(m, "param_id", None) == name or name in getattr(m, "text", ""),
                )
                if m is not None and m.get_type() == "PARAM_VALUE":
                    return self.vehicles[sysid].param(m)
                if m is not None:
                    raise RefusedError(m.text)
        raise TimeoutError(f"no answer reading {name}")

    def param_list(self, sysid: int) -> list[ParamValue]:
        """Every parameter in index order (the missing ones re-requested by index)."""
        values: dict[int, ParamValue] = {}
        count = None
        with self.inbox(sysid, "PARAM_VALUE") as answers:
            self.send(sysid, mavlink.MAVLink_param_request_list_message(sysid, AUTOPILOT_COMPID))
            for _ in range(TRIES + 1):
                while (m := answers.next(1.0)) is not None:
                    p = values[m.param_index] = self.vehicles[sysid].param(m)
                    count = p.count
                    if len(values) == count:
                        return [values[i] for i in range(count)]
                if count is None:
                    self.send(sysid, mavlink.MAVLink_param_request_list_message(sysid, AUTOPILOT_COMPID))
                    continue
                for index in sorted(set(range(count)) - set(values)):
                    self.send(
                        sysid, mavlink.MAVLink_param_request_read_message(sysid, AUTOPILOT_COMPID, b"", index)
                    )
        raise TimeoutError("parameter list incomplete")

    def param_set(self, sysid: int, name: str, value: float, kind: int | None = None) -> ParamEcho:
        """PARAM_SET, checked by the PARAM_VALUE echo. `kind` (MAV_PARAM_TYPE) is read from the vehicle when
        not given; a fraction for an integer parameter is refused before anything is sent."""
        if kind is None:
            kind = self.param_read(sysid, name).kind
        real = kind == mavlink.MAV_PARAM_TYPE_REAL32
        if not real and value != round(value):
            raise RefusedError(f"{name} takes whole numbers, not {value:g}")
        wire = value if real else self.vehicles[sysid].identity.encode_int(round(value))
        since = time.monotonic()
        with self.inbox(sysid, "PARAM_VALUE") as echoes:
            for _ in range(TRIES):
                self.send(
                    sysid,
                    mavlink.MAVLink_param_set_message(sysid, AUTOPILOT_COMPID, name.encode(), wire, kind),
                )
                m = echoes.next(ANSWER_WAIT_S, lambda m: m.param_id == name)
                if m is None:
                    continue
                echoed = self.vehicles[sysid].param(m).value
                if math.isclose(echoed, value, rel_tol=1e-6, abs_tol=1e-30):
                    return ParamEcho(echoed, True, None)
                return ParamEcho(echoed, False, self.reason(sysid, since, REASON_WAIT_S))
        raise TimeoutError(f"no answer setting {name}")

    # ---- missions -----------------------------------------------------------------------------------------

    def mission_upload(self, sysid: int, items: list[Item]) -> Ack:
        """MISSION_COUNT, then each item the vehicle asks for as MISSION_ITEM_INT, until its MISSION_ACK."""
        since = time.monotonic()
        kinds = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
        with self.inbox(sysid, *kinds) as answers:
            self.send(
                sysid, mavlink.MAVLink_mission_count_message(sysid, AUTOPILOT_COMPID, len(items), MISSION)
            )
            while True:
                m = answers.next(MISSION_WAIT_S)
                if m is None:
                    raise TimeoutError("no answer")
                if m.get_type() == "MISSION_ACK":
                    wait = 0.0 if m.type == mavlink.MAV_MISSION_ACCEPTED else REASON_WAIT_S
                    return Ack.of("MAV_MISSION_RESULT", m.type, self.reason(sysid, since, wait))
                if not 0 <= m.seq < len(items):
                    raise RefusedError(f"vehicle asked for item {m.seq} of {len(items)}")
                self.send(sysid, items[m.seq].message((sysid, AUTOPILOT_COMPID), m.seq, m.seq == 0))

    def mission_download(self, sysid: int) -> tuple[list[Item], int]:
        """The vehicle's mission items and the current one's seq (each item asked for up to TRIES times)."""
        with self.inbox(sysid, "MISSION_COUNT", "MISSION_ITEM_INT") as answers:
            self.send(sysid, mavlink.MAVLink_mission_request_list_message(sysid, AUTOPILOT_COMPID, MISSION))
            m = answers.next(MISSION_WAIT_S, lambda m: m.get_type() == "MISSION_COUNT")
            if m is None:
                raise TimeoutError("no answer")
            items, current = [], 0
            for seq in range(m.count):
                for _ in range(TRIES):
                    self.send(
                        sysid,
                        mavlink.MAVLink_mission_request_int_message(sysid, AUTOPILOT_COMPID, seq, MISSION),
                    )
                    item = answers.next(
                        ANSWER_WAIT_S, lambda i, seq=seq: i.get_type() == "MISSION_ITEM_INT" and i.seq == seq
                    )
                    if item is not None:
                        items.append(Item.from_message(item))
                        current = seq if item.current else current
                        break
                else:
                    raise TimeoutError(f"no item {seq}")
        self.send(
            sysid,
            mavlink.MAVLink_mission_ack_message(
                sysid, AUTOPILOT_COMPID, mavlink.MAV_MISSION_ACCEPTED, MISSION
            ),
        )
        return items, current

    # ---- receiving ----------------------------------------------------------------------------------------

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
                if self._heartbeat:
                    peers = {v.address for v in list(self.vehicles.values())} | (
                        {self._remote} if self._remote else set()
                    )
                    for address in peers:
                        self._send_to(address, heartbeat)
                elif self._remote:
                    self._send_to(self._remote, mavlink.MAVLink_timesync_message(0, time.monotonic_ns()))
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
            if v is None:
                v = self.vehicles[sysid] = VehicleState(sysid, addr, m, now_s)
            v.address, v.heartbeat, v.heartbeat_s = addr, m, now_s
        if v is None:
            return
        v.messages[kind] = m
        if kind == "STATUSTEXT":
            v.texts.append((now_s, m.text))
        for box in self._inboxes:
            if box.sysid == sysid and kind in box.kinds:
                box.put(m)
