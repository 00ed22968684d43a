"""The ground-station link: one UDP socket, every ground station that talks to it, MAVLink 2 both ways.

A `GcsLink` is a component of the autopilot process loop (docs/internals.md): it streams to the configured
targets (UDP 14550 for QGroundControl and MAVProxy, 14540 for MAVSDK and scripts, by default) and to
every address that sends it MAVLink, each peer with its own parser, sequence numbers, signing state and stream
rates (at first the SR0_ parameters'). Each message goes to the handler of its protocol, one module each (as
ArduPilot's GCS_MAVLink splits them): `commands` (COMMAND_LONG/INT, SET_MODE), `data_streams`
(REQUEST_DATA_STREAM), `params_protocol`, `mission_messages`, `setpoints` (position and attitude targets,
MANUAL_CONTROL, whose joystick buttons `buttons` runs), `nav_commands` (SET_GPS_GLOBAL_ORIGIN), `ftp`,
`signing_setup`, `failsafe` (GCS heartbeats);
a handler takes (link, peer, msg, now_s), reads the AutopilotCore, calls its requests and tells what happened
(COMMAND_ACK, PARAM_VALUE, MISSION_ACK, STATUSTEXT) with the link's `send`, `broadcast`, `statustext` and
`refuse`. The link itself answers TIMESYNC and PING; HEARTBEAT runs at 1 Hz on the wall clock, plus one right
after an arm, mode or failsafe change.
"""

import functools
import logging
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.app import Component
from autopilot.gcs_link import (
    buttons,
    commands,
    data_streams,
    failsafe,
    ftp,
    mission_messages,
    nav_commands,
    params_protocol,
    setpoints,
    signing_setup,
    streams,
)
from autopilot.gcs_link.battery import Battery
from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission import MissionProtocol
from autopilot.gcs_link.mission_store import MissionStore
from autopilot.params import Params
from sim.wire import signing
from sim.wire.datagram import parse_datagram
from sim.wire.identity import IDENTITIES
from sim.wire.names import Mode
from sim.wire.ports import API, GCS

__all__ = ["COMPONENT_ID", "GcsLink", "LinkConfig"]

log = logging.getLogger(__name__)

COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
HEARTBEAT_PERIOD_S = 1.0
MIN_INTERVAL_S = 0.01  # the loop's timer granularity
PEER_TIMEOUT_S = 30.0  # a learned peer silent this long is forgotten
MAX_PEERS = 16  # learned peers kept (the least recently heard is dropped)
NOTICE_PERIOD_S = 1.0  # repeated refusals of streamed input (setpoints, joystick) are told at most this often
STATUSTEXT_BYTES = 50
WARNING, CRITICAL = mavlink.MAV_SEVERITY_WARNING, mavlink.MAV_SEVERITY_CRITICAL


@dataclass(frozen=True)
class LinkConfig:
    """How the link presents itself and where it talks.

    sysid : MAVLink system id; listen : local (host, port) of the socket (port 0: any free one; loopback by
    default: nobody else on the network can talk to it); targets : where to stream before anyone writes;
    identity : "ardusub" or "px4"; signing_key : 32-byte MAVLink 2 signing key (None: unsigned, unless
    state_dir holds one); state_dir : where the signing state and the mission are kept across restarts and
    reboots (None: not kept); signing_required : signing cannot be turned off (SETUP_SIGNING with a zero key
    is refused)
    """

    sysid: int = 1
    listen: tuple[str, int] = ("127.0.0.1", 0)
    targets: tuple[tuple[str, int], ...] = (("127.0.0.1", GCS.base), ("127.0.0.1", API.base))
    identity: str = "ardusub"
    signing_key: bytes | None = None
    state_dir: Path | None = None
    signing_required: bool = False


def statustext_chunks(text: str) -> list[bytes]:
    """`text` as UTF-8 in STATUSTEXT chunks: one when it fits in 50 bytes; else full 50-byte chunks and a
    shorter last one (empty when the text fills the last exactly), since a receiver knows the end by a chunk
    shorter than 50 bytes. A character may then be split between two chunks: it is whole once they are
    joined, as MAVLink 2 reassembles them."""
    data = text.encode()
    if len(data) <= STATUSTEXT_BYTES:
        return [data]
    return [data[i : i + STATUSTEXT_BYTES] for i in range(0, len(data) + 1, STATUSTEXT_BYTES)]


class Peer:
    """One ground station: its address, parser/packer and the stream schedule it asked for (from the
    link's rates [Hz] at first: the SR0_ parameters')."""

    def __init__(self, addr, mav: mavlink.MAVLink, now_s: float, static: bool, rates_hz: dict[int, float]):
        self.addr, self.mav, self.static = addr, mav, static
        self.last_rx_s = now_s
        self.intervals_s = {msg_id: 1.0 / hz for msg_id, hz in rates_hz.items() if hz > 0}
        self.next_s = dict.fromkeys(self.intervals_s, now_s)


class GcsLink(Component):
    """The MAVLink ground-station side of one autopilot (a process-loop component).

    Parameters
    ----------
    core : AutopilotCore
    params : Params, already applied to the core (see `autopilot.params.params_for_core`)
    config : LinkConfig
    now_s : the wall clock now (`time.monotonic()`)
    """

    def __init__(self, core, params: Params, config: LinkConfig, now_s: float):
        self.core, self.params, self.config = core, params, config
        self.identity = IDENTITIES[config.identity]
        core.surface_done_mode = self.identity.surface_done_mode  # a mode change the identity makes
        self.sysid = config.sysid
        self.battery = None if core.vehicle.battery is None else Battery(core.vehicle.battery)
        self.mission = MissionProtocol(core, self.identity.home_item)
        self.reboot_requested = False  # PREFLIGHT_REBOOT_SHUTDOWN accepted: the process stops to restart
        self.signing = signing.Signing(config.signing_key, config.state_dir)
        warning = self.signing.load()
        self.warnings = [] if warning is None else [warning]  # for the process to print
        self.mission_store = MissionStore(config.state_dir)
        self.resume_at: int | None = None  # waypoint to resume AUTO at on the first state frame
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sock.bind(config.listen)
        self._next_save_s = now_s + signing.SAVE_PERIOD_S
        self._peers: dict = {}
        self._link_ids = 0
        for addr in config.targets:
            self._add_peer(addr, now_s, static=True)
        self._next_heartbeat_s = now_s
        self._shown = None  # (armed, mode, failsafe) as the last heartbeat told
        self._shown_mission_current = self.mission.seq_of(core.mission_current)
        self._reached_seq: int | None = None  # of the last MISSION_ITEM_REACHED
        self.gcs_failsafe = failsafe.GcsFailsafe()
        self.pilot_failsafe = failsafe.PilotFailsafe()
        self.buttons = buttons.Buttons()  # the joystick's, from MANUAL_CONTROL (ArduSub identity)
        self._notice_s: dict = {}
        self._statustext_id = 0  # of the last chunked STATUSTEXT
        self.home_ned_m = np.zeros(3)  # HOME_POSITION, where RTL goes: at the surface (DO_SET_HOME moves it)
        self.param_hooks: dict[str, Callable[[float], None]] = {  # parameters other components apply
            f"SR0_{group}": functools.partial(self.set_group_rate, group) for group in streams.STREAM_GROUPS
        }
        self._handlers: dict[str, Callable] = {  # message type → handler(link, peer, msg, now_s)
            **commands.MESSAGE_HANDLERS,
            **data_streams.MESSAGE_HANDLERS,
            **params_protocol.MESSAGE_HANDLERS,
            **mission_messages.MESSAGE_HANDLERS,
            **setpoints.MESSAGE_HANDLERS,
            **nav_commands.MESSAGE_HANDLERS,
            **ftp.MESSAGE_HANDLERS,
            **signing_setup.MESSAGE_HANDLERS,
            **failsafe.MESSAGE_HANDLERS,
            "TIMESYNC": GcsLink._on_timesync,
            "PING": GcsLink._on_ping,
        }
        mission_messages.restore(self)

    # ---- the component interface ------------------------------------------------------------------------

    def sockets(self) -> list[socket.socket]:
        return [self.sock]

    def close(self) -> None:
        self.sock.close()
        problem = self.signing.save(clean=True)
        if problem:
            log.warning(problem)

    @property
    def dropped(self) -> int:
        """Messages refused by signing (SYS_STATUS errors_comm)."""
        return sum(self.signing.refused.values())

    @property
    def refused(self) -> dict[str, int]:
        """Refused packets by reason, for telemetry."""
        return {f"signing: {reason}": n for reason, n in self.signing.refused.items()}

    @property
    def port(self) -> int:
        """The local UDP port ground stations can send to."""
        return self.sock.getsockname()[1]

    def on_datagram(self, sock, data: bytes, addr, now_s: float) -> None:
        """Parse a datagram from `addr` with that peer's parser and act on each message."""
        known = addr in self._peers
        peer = self._peers[addr] if known else self._add_peer(addr, now_s, static=False)
        try:
            valid = parse_datagram(peer.mav, data)
        except Exception:  # the parser must never take the process down, whatever arrives
            log.debug("unparsable datagram from %s", addr, exc_info=True)
            valid = []
        if not valid:
            if not known:  # garbage does not make a peer
                del self._peers[addr]
            return
        peer.last_rx_s = now_s
        for msg in valid:
            handler = self._handlers.get(msg.get_type())
            if handler is None:
                continue
            try:
                handler(self, peer, msg, now_s)
            except Exception:  # a bug in one handler must not stop the autopilot: tell it, keep flying
                log.exception("handling %s", msg.get_type())
                self.refuse(f"Internal error on {msg.get_type()}")
        self._tell_changes(now_s)

    def on_timer(self, now_s: float) -> None:
        """Heartbeat, battery, due streams, mission-upload retries, the failsafes (pilot input, GCS),
        forgotten peers."""
        if now_s >= self._next_heartbeat_s:
            self.broadcast(streams.heartbeat(self))
            self._next_heartbeat_s += HEARTBEAT_PERIOD_S
            if self._next_heartbeat_s <= now_s:  # after a stall: one heartbeat now, the next a period on
                self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
            self._refresh_peers(now_s)
        if now_s >= self._next_save_s:
            self._next_save_s = now_s + signing.SAVE_PERIOD_S
            self.save_signing(now_s)
        if self.battery is not None:
            self.battery.update(self.core.time_usec, self.core.thrust_n, self.core.vehicle.thrusters.rating_n)
        self._send_streams(now_s)
        for addr, msg in self.mission.on_timer(now_s):
            if addr in self._peers:
                self.send(self._peers[addr], msg)
        v = self.params.value
        pilot = self.pilot_failsafe.check(self.core, int(v("FS_PILOT_INPUT")), v("FS_PILOT_TMO_S"), now_s)
        if pilot:
            self.statustext(CRITICAL, pilot)
        mission_messages.resume_auto(self)
        lost = self.gcs_failsafe.check(self.core, int(v("FS_GCS_ENABLE")), v("FS_GCS_TIMEOUT"), now_s)
        if lost:
            self.statustext(CRITICAL, lost)
        self._tell_changes(now_s)

    def after_control_step(self, now_s: float) -> None:
        """Tell what the step changed (events, waypoints reached, arm/mode/failsafe). Kept lean: it runs at
        the control rate; what follows sim time more loosely happens on the timer."""
        self._tell_changes(now_s)

    # ---- what the protocol handlers and the streams use -------------------------------------------------

    @property
    def origin(self) -> Origin:
        v = self.params.value
        return Origin(v("ORIGIN_LAT"), v("ORIGIN_LON"), v("ORIGIN_ALT_M"))

    def rates_hz(self) -> dict[int, float]:
        """Each streamed message's rate [Hz] as the SR0_ parameters set them (0: not streamed)."""
        return streams.rates_hz(lambda group: self.params.value(f"SR0_{group}"))

    def set_interval(self, peer: Peer, msg_id: int, interval_us: float) -> None:
        """SET_MESSAGE_INTERVAL for one peer: -1 stops the stream, 0 restores its default (its group's
        rate)."""
        default_hz = self.rates_hz().get(msg_id, 0.0)
        if interval_us == -1 or (interval_us == 0 and default_hz == 0):
            peer.intervals_s.pop(msg_id, None)
            peer.next_s.pop(msg_id, None)
            return
        interval_s = 1.0 / default_hz if interval_us == 0 else interval_us * 1e-6
        peer.intervals_s[msg_id] = max(interval_s, MIN_INTERVAL_S)
        peer.next_s[msg_id] = 0.0

    def set_group_rate(self, group: str, hz: float) -> None:
        """Every peer streams `group` at the rate SR0_<group> now holds (`hz`, as the parameter hooks pass
        it): it overrides the group's SET_MESSAGE_INTERVALs, as ArduPilot's stream rates do."""
        rates = self.rates_hz()
        for peer in self._peers.values():
            for msg_id in streams.STREAM_GROUPS[group]:
                interval_us = 1e6 / rates[msg_id] if rates[msg_id] > 0 else -1
                self.set_interval(peer, msg_id, interval_us)

    def refuse(self, text: str, now_s: float | None = None) -> None:
        """Tell every ground station why something was refused (with now_s: once per NOTICE_PERIOD_S)."""
        if now_s is not None:
            if now_s < self._notice_s.get(text, -math.inf) + NOTICE_PERIOD_S:
                return
            self._notice_s[text] = now_s
        self.statustext(WARNING, text)

    def attach_signing(self) -> None:
        """Every peer's parser signs and checks with the link's (new) signing key."""
        for peer in self._peers.values():
            self.signing.attach(peer.mav, peer.mav.signing.link_id or 1)

    def save_signing(self, now_s: float | None = None) -> None:
        """Keep the signing state; a problem is told by its end (the file and the error)."""
        problem = self.signing.save()
        if problem:
            self.refuse(problem[-STATUSTEXT_BYTES:], now_s)

    # ---- peers and sending --------------------------------------------------------------------------------

    def _add_peer(self, addr, now_s: float, static: bool) -> Peer:
        learned = [p for p in self._peers.values() if not p.static]
        if not static and len(learned) >= MAX_PEERS:
            del self._peers[min(learned, key=lambda p: p.last_rx_s).addr]
        mav = mavlink.MAVLink(None, self.sysid, COMPONENT_ID)
        mav.robust_parsing = True
        self._link_ids += 1
        self.signing.attach(mav, self._link_ids)
        peer = Peer(addr, mav, now_s, static, self.rates_hz())
        self._peers[addr] = peer
        return peer

    def _refresh_peers(self, now_s: float) -> None:
        """Forget silent learned peers; keep the signing clock up with the wall clock."""
        for addr, peer in list(self._peers.items()):
            if not peer.static and now_s - peer.last_rx_s > PEER_TIMEOUT_S:
                del self._peers[addr]
            else:
                self.signing.tick(peer.mav)

    def send(self, peer: Peer, msg) -> None:
        try:
            self.sock.sendto(msg.pack(peer.mav), peer.addr)
        except OSError as error:  # a full buffer or an unreachable peer loses this message only
            log.debug("send to %s: %s", peer.addr, error)

    def broadcast(self, msg) -> None:
        for peer in list(self._peers.values()):
            self.send(peer, msg)

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT to everyone: a text longer than 50 bytes of UTF-8 goes in chunks as MAVLink 2 allows
        (one `id`, `chunk_seq` 0, 1, …; a chunk shorter than 50 bytes ends it)."""
        chunks = statustext_chunks(text)
        chunk_id = 0
        if len(chunks) > 1:
            self._statustext_id = self._statustext_id % 0xFFFF + 1  # 0 means "the only chunk"
            chunk_id = self._statustext_id
        for seq, data in enumerate(chunks):
            self.broadcast(mavlink.MAVLink_statustext_message(severity, data, chunk_id, seq))

    def _send_streams(self, now_s: float) -> None:
        built: dict = {}  # one message per stream and tick, packed for every peer due
        for peer in list(self._peers.values()):
            for msg_id, due_s in peer.next_s.items():
                if now_s < due_s:
                    continue
                interval_s = peer.intervals_s[msg_id]
                peer.next_s[msg_id] = due_s + interval_s if due_s + interval_s > now_s else now_s + interval_s
                if msg_id not in built:
                    built[msg_id] = streams.BUILDERS[msg_id](self)
                if built[msg_id] is not None:
                    self.send(peer, built[msg_id])

    def _tell_changes(self, now_s: float) -> None:
        """STATUSTEXT of the core's events, MISSION_ITEM_REACHED, and a heartbeat at once on a change."""
        core = self.core
        while core.events:
            self.statustext(*core.events.popleft())
        while core.mission_reached:  # once per item (a loiter's turns are several waypoints of one item)
            seq = self.mission.seq_of(core.mission_reached.popleft())
            if seq != self._reached_seq:
                self._reached_seq = seq
                self.broadcast(mavlink.MAVLink_mission_item_reached_message(seq))
        current = self.mission.seq_of(core.mission_current)
        if current != self._shown_mission_current:
            self._shown_mission_current = current
            self._reached_seq = None
            self.broadcast(streams.mission_current(self))
        problem = self.mission_store.save_progress(core.mode is Mode.AUTO, core.mission_current)
        if problem:
            self.refuse(problem, now_s)
        shown = (core.armed, core.mode, core.failsafe)
        if shown != self._shown:
            self._shown = shown
            self.broadcast(streams.heartbeat(self))
            self.broadcast(streams.current_mode(self))

    def for_us(self, msg) -> bool:
        """Whether a targeted message is addressed to this autopilot (or broadcast)."""
        return msg.target_system in (0, self.sysid) and msg.target_component in (0, COMPONENT_ID)

    @staticmethod
    def source(msg) -> tuple[int, int]:
        """The sender's (system, component), to address the answer."""
        return msg.get_srcSystem(), msg.get_srcComponent()

    # ---- what the link itself answers: time and ping ----------------------------------------------------

    def _on_timesync(self, peer, msg, now_s):
        if msg.tc1 == 0:  # a request: answer with our clock, the sim's (never 0: that would be a request)
            self.send(peer, mavlink.MAVLink_timesync_message(max(self.core.time_usec * 1000, 1), msg.ts1))

    def _on_ping(self, peer, msg, now_s):
        if msg.target_system == 0 and msg.target_component == 0:  # a request, not an answer to someone
            self.send(peer, mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, *self.source(msg)))
