"""The ground-station link: one UDP socket, every ground station that talks to it, MAVLink 2 both ways.

A `GcsLink` is a component of the autopilot process loop (docs/internals.md): it streams to the configured
targets (UDP 14550 for QGroundControl and MAVProxy, 14540 for MAVSDK and scripts, by default) and to
every address that sends it MAVLink, each peer with its own parser, sequence numbers, signing state and stream
rates. It reads the AutopilotCore, calls its requests, and tells what happened (COMMAND_ACK, PARAM_VALUE,
MISSION_ACK, STATUSTEXT). HEARTBEAT runs at 1 Hz on the wall clock, plus one right after an arm, mode or
failsafe change.
"""

import logging
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.app import Component
from autopilot.core import Target
from autopilot.gcs_link import commands, guided, nav_commands, setpoints, streams
from autopilot.gcs_link.battery import Battery
from autopilot.gcs_link.failsafe import GcsFailsafe
from autopilot.gcs_link.geodetic import Origin
from autopilot.gcs_link.mission import MissionProtocol
from autopilot.gcs_link.mission_store import MissionStore
from autopilot.params import Params, apply_params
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
VELOCITY_TIMEOUT_S = 3.0  # a velocity setpoint moves the target this long (wall clock), as ArduPilot's GUIDED
NOTICE_PERIOD_S = 1.0  # repeated refusals of streamed input (setpoints, joystick) are told at most this often
INT_PARAM_TYPES = frozenset(range(mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_INT64 + 1)) - {
    mavlink.MAV_PARAM_TYPE_REAL32
}
FTP_NAK, FTP_FILE_NOT_FOUND = 129, 10
STATUSTEXT_BYTES = 50
FTP_PAYLOAD_BYTES = 251
WARNING, NOTICE = mavlink.MAV_SEVERITY_WARNING, mavlink.MAV_SEVERITY_NOTICE
CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
PILOT_LOSS_DISARM = 2  # FS_PILOT_INPUT: 0 disabled, 1 warn only, 2 disarm (ArduSub's values)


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
    """One ground station: its address, parser/packer and the stream schedule it asked for."""

    def __init__(self, addr, mav: mavlink.MAVLink, now_s: float, static: bool):
        self.addr, self.mav, self.static = addr, mav, static
        self.last_rx_s = now_s
        self.intervals_s = {msg_id: 1.0 / hz for msg_id, hz in streams.DEFAULT_RATES_HZ.items()}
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
        self.sysid = config.sysid
        self.battery = Battery()
        self.mission = MissionProtocol(core, self.identity.home_item)
        self.reboot_requested = False  # PREFLIGHT_REBOOT_SHUTDOWN accepted: the process stops to restart
        self.signing = signing.Signing(config.signing_key, config.state_dir)
        warning = self.signing.load()
        self.warnings = [] if warning is None else [warning]  # for the process to print
        self.mission_store = MissionStore(config.state_dir)
        self._resume_at: int | None = None  # waypoint to resume AUTO at on the first state frame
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
        self._last_usec: int | None = None  # sim time of the last velocity-target move
        self._velocity: tuple[np.ndarray, float] | None = None  # (vel_ned_m_s, until wall s)
        self._pilot_heard_s: float | None = None
        self.gcs_failsafe = GcsFailsafe()
        self._notice_s: dict = {}
        self._statustext_id = 0  # of the last chunked STATUSTEXT
        self.home_ned_m = np.zeros(3)  # HOME_POSITION, where RTL goes: at the surface (DO_SET_HOME moves it)
        self.param_hooks: dict[str, Callable[[float], None]] = {}  # parameters other components apply
        self._handlers: dict[str, Callable] = {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "MISSION_COUNT": self._on_mission_count,
            "MISSION_ITEM_INT": self._on_mission_item,
            "MISSION_ITEM": self._on_mission_item,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
            "MISSION_REQUEST_INT": self._on_mission_request_int,
            "MISSION_CLEAR_ALL": self._on_mission_clear_all,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_position_target,
            "SET_ATTITUDE_TARGET": self._on_attitude_target,
            "MANUAL_CONTROL": self._on_manual_control,
            "TIMESYNC": self._on_timesync,
            "PING": self._on_ping,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "SETUP_SIGNING": self._on_setup_signing,
            "HEARTBEAT": self._on_heartbeat,
            "SET_GPS_GLOBAL_ORIGIN": self._on_set_gps_global_origin,
        }
        self._restore_mission()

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
                handler(peer, msg, now_s)
            except Exception:  # a bug in one handler must not stop the autopilot: tell it, keep flying
                log.exception("handling %s", msg.get_type())
                self.refuse(f"Internal error on {msg.get_type()}")
        self._tell_changes(now_s)

    def on_timer(self, now_s: float) -> None:
        """Heartbeat, battery, due streams, mission-upload retries, the pilot timeout, velocity targets,
        forgotten peers."""
        if now_s >= self._next_heartbeat_s:
            self._broadcast(streams.heartbeat(self))
            self._next_heartbeat_s = max(self._next_heartbeat_s + HEARTBEAT_PERIOD_S, now_s)
            self._refresh_peers(now_s)
        if now_s >= self._next_save_s:
            self._next_save_s = now_s + signing.SAVE_PERIOD_S
            problem = self.signing.save()
            if problem:
                self.refuse(problem[-STATUSTEXT_BYTES:], now_s)
        self.battery.update(self.core.time_usec, self.core.thrust_n, self.core.vehicle.thrusters.rating_n)
        self._send_streams(now_s)
        for addr, msg in self.mission.on_timer(now_s):
            if addr in self._peers:
                self._send(self._peers[addr], msg)
        self._check_pilot(now_s)
        self._resume_auto()
        v = self.params.value
        lost = self.gcs_failsafe.check(self.core, int(v("FS_GCS_ENABLE")), v("FS_GCS_TIMEOUT"), now_s)
        if lost:
            self._statustext(CRITICAL, lost)
        self._move_velocity_target(now_s)
        self._tell_changes(now_s)

    def after_control_step(self, now_s: float) -> None:
        """Tell what the step changed (events, waypoints reached, arm/mode/failsafe). Kept lean: it runs at
        the control rate; what follows sim time more loosely happens on the timer."""
        self._tell_changes(now_s)

    # ---- what the streams read ----------------------------------------------------------------------------

    @property
    def origin(self) -> Origin:
        v = self.params.value
        return Origin(v("ORIGIN_LAT"), v("ORIGIN_LON"), v("ORIGIN_ALT_M"))

    def set_interval(self, peer: Peer, msg_id: int, interval_us: float) -> None:
        """SET_MESSAGE_INTERVAL for one peer: -1 stops the stream, 0 restores its default."""
        if interval_us == -1 or (interval_us == 0 and msg_id not in streams.DEFAULT_RATES_HZ):
            peer.intervals_s.pop(msg_id, None)
            peer.next_s.pop(msg_id, None)
            return
        interval_s = 1.0 / streams.DEFAULT_RATES_HZ[msg_id] if interval_us == 0 else interval_us * 1e-6
        peer.intervals_s[msg_id] = max(interval_s, MIN_INTERVAL_S)
        peer.next_s[msg_id] = 0.0

    def refuse(self, text: str, now_s: float | None = None) -> None:
        """Tell every ground station why something was refused (with now_s: once per NOTICE_PERIOD_S)."""
        if now_s is not None:
            if now_s < self._notice_s.get(text, -math.inf) + NOTICE_PERIOD_S:
                return
            self._notice_s[text] = now_s
        self._statustext(WARNING, text)

    # ---- peers and sending --------------------------------------------------------------------------------

    def _add_peer(self, addr, now_s: float, static: bool) -> Peer:
        learned = [p for p in self._peers.values() if not p.static]
        if not static and len(learned) >= MAX_PEERS:
            del self._peers[min(learned, key=lambda p: p.last_rx_s).addr]
        mav = mavlink.MAVLink(None, self.sysid, COMPONENT_ID)
        mav.robust_parsing = True
        self._link_ids += 1
        self.signing.attach(mav, self._link_ids)
        peer = Peer(addr, mav, now_s, static)
        self._peers[addr] = peer
        return peer

    def _refresh_peers(self, now_s: float) -> None:
        """Forget silent learned peers; keep the signing clock up with the wall clock."""
        for addr, peer in list(self._peers.items()):
            if not peer.static and now_s - peer.last_rx_s > PEER_TIMEOUT_S:
                del self._peers[addr]
            else:
                self.signing.tick(peer.mav)

    def _send(self, peer: Peer, msg) -> None:
        try:
            self.sock.sendto(msg.pack(peer.mav), peer.addr)
        except OSError as error:  # a full buffer or an unreachable peer loses this message only
            log.debug("send to %s: %s", peer.addr, error)

    def _broadcast(self, msg) -> None:
        for peer in list(self._peers.values()):
            self._send(peer, msg)

    def _statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT to everyone: a text longer than 50 bytes of UTF-8 goes in chunks as MAVLink 2 allows
        (one `id`, `chunk_seq` 0, 1, …; a chunk shorter than 50 bytes ends it)."""
        chunks = statustext_chunks(text)
        chunk_id = 0
        if len(chunks) > 1:
            self._statustext_id = self._statustext_id % 0xFFFF + 1  # 0 means "the only chunk"
            chunk_id = self._statustext_id
        for seq, data in enumerate(chunks):
            self._broadcast(mavlink.MAVLink_statustext_message(severity, data, chunk_id, seq))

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
                    self._send(peer, built[msg_id])

    def _tell_changes(self, now_s: float) -> None:
        """STATUSTEXT of the core's events, MISSION_ITEM_REACHED, and a heartbeat at once on a change."""
        core = self.core
        while core.events:
            self._statustext(*core.events.popleft())
        while core.mission_reached:  # once per item (a loiter's turns are several waypoints of one item)
            seq = self.mission.seq_of(core.mission_reached.popleft())
            if seq != self._reached_seq:
                self._reached_seq = seq
                self._broadcast(mavlink.MAVLink_mission_item_reached_message(seq))
        current = self.mission.seq_of(core.mission_current)
        if current != self._shown_mission_current:
            self._shown_mission_current = current
            self._reached_seq = None
            self._broadcast(streams.mission_current(self))
        problem = self.mission_store.save_progress(core.mode is Mode.AUTO, core.mission_current)
        if problem:
            self.refuse(problem, now_s)
        shown = (core.armed, core.mode, core.failsafe)
        if shown != self._shown:
            self._shown = shown
            self._broadcast(streams.heartbeat(self))
            self._broadcast(streams.current_mode(self))

    def _for_us(self, msg) -> bool:
        """Whether a targeted message is addressed to this autopilot (or broadcast)."""
        return msg.target_system in (0, self.sysid) and msg.target_component in (0, COMPONENT_ID)

    @staticmethod
    def _source(msg) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    # ---- commands and modes -------------------------------------------------------------------------------

    def _answer_command(self, peer: Peer, msg, params: tuple, frame: int | None = None) -> None:
        if not self._for_us(msg):
            return
        result, replies = commands.handle_command(self, peer, msg.command, params, frame)
        self._send(peer, mavlink.MAVLink_command_ack_message(msg.command, result, 0, 0, *self._source(msg)))
        for reply in replies:
            self._send(peer, reply)

    def _on_command_long(self, peer, msg, now_s):
        self._answer_command(
            peer, msg, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        )

    def _on_command_int(self, peer, msg, now_s):
        self._answer_command(
            peer, msg, (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z), msg.frame
        )

    def _on_set_mode(self, peer, msg, now_s):
        if msg.target_system != self.sysid:
            return
        mode = None
        if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = self.identity.mode_from_custom(msg.custom_mode)
        if mode is None:
            self.refuse(f"SET_MODE: unknown mode {msg.custom_mode}")
        else:
            self.core.set_mode(mode)

    # ---- parameters ---------------------------------------------------------------------------------------

    def _param_value(self, index: int):
        d, value = self.params.by_index(index)
        if d.integer:
            wire, kind = self.identity.encode_int(int(value)), mavlink.MAV_PARAM_TYPE_INT32
        else:
            wire, kind = value, mavlink.MAV_PARAM_TYPE_REAL32
        return mavlink.MAVLink_param_value_message(d.name.encode(), wire, kind, len(self.params), index)

    def _on_param_request_list(self, peer, msg, now_s):
        if self._for_us(msg):
            for index in range(len(self.params)):
                self._send(peer, self._param_value(index))

    def _on_param_request_read(self, peer, msg, now_s):
        if not self._for_us(msg):
            return
        if msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(self.params) else None
        else:
            index = self.params.index(msg.param_id) if msg.param_id in self.params else None
        if index is None:
            self.refuse(f"Param {msg.param_id or msg.param_index}: unknown", now_s)
        else:
            self._send(peer, self._param_value(index))

    def _on_param_set(self, peer, msg, now_s):
        if not self._for_us(msg):
            return
        name = msg.param_id
        if name not in self.params:
            self.refuse(f"Param {name}: unknown")
            return
        index = self.params.index(name)
        value = (
            self.identity.decode_int(msg.param_value)
            if msg.param_type in INT_PARAM_TYPES
            else msg.param_value
        )
        old = self.params.value(name)
        reason = self.params.set(name, value)
        if not reason:
            reason = apply_params(self.params, self.core, [name])
            if reason:
                self.params.set(name, old)
        if reason:
            self.refuse(reason)
            self._send(peer, self._param_value(index))
            return
        self._broadcast(self._param_value(index))
        if name in self.param_hooks:
            self.param_hooks[name](self.params.value(name))
        if self.params.defs[index].restart and value != old:
            self._statustext(NOTICE, f"{name}: takes effect after a restart")

    # ---- missions -----------------------------------------------------------------------------------------

    def _reply(self, peer, replies) -> None:
        for reply in replies:
            self._send(peer, reply)

    def _restore_mission(self) -> None:
        items, warning = self.mission_store.load()
        if warning:
            self.warnings.append(warning)
        if items and not self.mission.install(items, self.origin, self.home_ned_m):
            auto, current = self.mission_store.load_progress()
            if auto and self.params.value("AUTO_RESUME") and 0 <= current < len(self.core.mission):
                self._resume_at = current
                item = self.mission.seq_of(current)
                self.warnings.append(f"mission of {len(items)} items restored; resuming AUTO at item {item}")
            else:
                self.warnings.append(f"mission of {len(items)} items restored; holding, AUTO not resumed")
        elif items:
            self.warnings.append(f"saved mission refused now ({self.core.events[-1][1]}): not loaded")

    def _resume_auto(self) -> None:
        """AUTO_RESUME after a restart: back to AUTO at the saved waypoint once state frames arrive."""
        if self._resume_at is None or not np.all(np.isfinite(self.core.x12)):
            return
        seq, self._resume_at = self._resume_at, None
        if self.core.set_mission_current(seq).ok and self.core.set_mode(Mode.AUTO).ok:
            self._statustext(NOTICE, f"Restarted: AUTO resumed at item {self.mission.seq_of(seq)}")

    def _kept(self, before: list) -> None:
        """Save the mission when a request changed it: before the MISSION_ACK, so that accepted is kept."""
        if self.mission.items is not before:
            problem = self.mission_store.save(self.mission.items)
            if problem:
                self.refuse(problem)

    def _on_mission_count(self, peer, msg, now_s):
        if self._for_us(msg):
            before = self.mission.items
            replies = self.mission.on_count(peer.addr, self._source(msg), msg.count, msg.mission_type, now_s)
            self._kept(before)
            self._reply(peer, replies)

    def _on_mission_item(self, peer, msg, now_s):
        if not self._for_us(msg):
            return
        if guided.is_guided_item(msg):  # a guided request (QGroundControl's "Go to location"), not an upload
            result = guided.guided_item(self, msg)
            self._send(
                peer, mavlink.MAVLink_mission_ack_message(*self._source(msg), result, msg.mission_type)
            )
            return
        before = self.mission.items
        replies = self.mission.on_item(peer.addr, msg, self.origin, self.home_ned_m, now_s)
        self._kept(before)
        self._reply(peer, replies)

    def _on_mission_request_list(self, peer, msg, now_s):
        if self._for_us(msg):
            self._reply(peer, self.mission.on_request_list(self._source(msg), msg.mission_type))

    def _on_mission_request_int(self, peer, msg, now_s):
        if self._for_us(msg):
            self._reply(
                peer,
                self.mission.on_request(
                    self._source(msg), msg.seq, msg.mission_type, self.origin, self.home_ned_m
                ),
            )

    def _on_mission_clear_all(self, peer, msg, now_s):
        if self._for_us(msg):
            before = self.mission.items
            reply = self.mission.clear(self._source(msg), msg.mission_type)
            self._kept(before)
            self._reply(peer, [reply])

    def _on_mission_set_current(self, peer, msg, now_s):
        if self._for_us(msg):
            index = self.mission.waypoint_of(msg.seq)
            self.core.set_mission_current(-1 if index is None else index)
            self._send(peer, streams.mission_current(self))

    # ---- setpoints and the pilot --------------------------------------------------------------------------

    def _on_position_target(self, peer, msg, now_s):
        if not self._for_us(msg):
            return
        core = self.core
        if core.mode is not Mode.GUIDED:
            self.refuse(f"Setpoint ignored: not in {self.identity.mode_name(Mode.GUIDED)}", now_s)
            return
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            command = setpoints.from_local_ned(msg, core.x12)
        else:
            command = setpoints.from_global_int(msg, self.origin)
        if isinstance(command, str):
            self.refuse(f"Setpoint refused: {command}", now_s)
            return
        yaw = core.target.yaw_rad if command.yaw_rad is None else command.yaw_rad
        if command.pos_ned_m is not None:
            self._velocity = None
            core.set_target(Target(command.pos_ned_m, yaw))
        else:  # clamped to WPNAV_SPEED
            self._velocity = (core.limits.clamp_velocity(command.vel_ned_m_s), now_s + VELOCITY_TIMEOUT_S)
            core.set_target(Target(core.target.pos_ned_m, yaw))

    def _on_attitude_target(self, peer, msg, now_s):
        """SET_ATTITUDE_TARGET in GUIDED: the heading, and a climb rate (thrust above 0.5, up to
        PILOT_DEPTH_RATE) that moves the target like a velocity setpoint."""
        if not self._for_us(msg):
            return
        core = self.core
        if core.mode is not Mode.GUIDED:
            self.refuse(f"Attitude target ignored: not in {self.identity.mode_name(Mode.GUIDED)}", now_s)
            return
        decoded = setpoints.attitude_target(msg)
        if isinstance(decoded, str):
            self.refuse(f"Attitude target refused: {decoded}", now_s)
            return
        yaw, climb = decoded
        core.set_target(Target(core.target.pos_ned_m, yaw))
        up_m_s = climb * self.params.value("PILOT_DEPTH_RATE")
        self._velocity = (np.array([0.0, 0.0, -up_m_s]), now_s + VELOCITY_TIMEOUT_S) if climb else None

    def _on_manual_control(self, peer, msg, now_s):
        if msg.target != self.sysid or not self.core.mode.pilot:
            return
        sticks = setpoints.pilot_sticks(msg)
        if isinstance(sticks, str):
            self.refuse(f"Pilot input refused: {sticks}", now_s)
            return
        self.core.set_manual_input(*sticks)
        self._pilot_heard_s = now_s

    def _move_velocity_target(self, now_s: float) -> None:
        """A velocity setpoint moves the GUIDED target by the sim time since the last tick, until expiry."""
        core = self.core
        if self._velocity is not None and (core.mode is not Mode.GUIDED or now_s > self._velocity[1]):
            self._velocity = None
        if self._velocity is not None and self._last_usec is not None:
            dt_s = max(core.time_usec - self._last_usec, 0) * 1e-6
            moved = core.limits.inside(core.target.pos_ned_m + self._velocity[0] * dt_s)  # stops at a limit
            core.set_target(Target(moved, core.target.yaw_rad))
        self._last_usec = core.time_usec

    def _check_pilot(self, now_s: float) -> None:
        """Pilot input failsafe: sticks neutral when the joystick falls silent for FS_PILOT_TMO_S."""
        if self._pilot_heard_s is None or now_s - self._pilot_heard_s <= self.params.value("FS_PILOT_TMO_S"):
            return
        self._pilot_heard_s = None
        action = int(self.params.value("FS_PILOT_INPUT"))
        if action == PILOT_LOSS_DISARM and self.core.armed:
            self.core.disarm()
            self._statustext(CRITICAL, "Pilot input lost: disarmed")
        if np.any(self.core.manual_input):
            self.core.set_manual_input(0.0, 0.0, 0.0, 0.0)
            if action:
                self._statustext(WARNING, "Pilot input lost: sticks neutral")

    def _on_set_gps_global_origin(self, peer, msg, now_s):
        if msg.target_system != self.sysid:
            return
        reason = nav_commands.set_gps_global_origin(self, msg)
        if reason:
            self.refuse(reason)
        else:
            self._broadcast(streams.gps_global_origin(self))

    # ---- time, ping, file transfer, signing ---------------------------------------------------------------

    def _on_heartbeat(self, peer, msg, now_s):
        if msg.type == mavlink.MAV_TYPE_GCS and msg.get_srcSystem() == self.params.value("SYSID_MYGCS"):
            back = self.gcs_failsafe.heard(now_s)
            if back:
                self._statustext(NOTICE, back)

    def _on_timesync(self, peer, msg, now_s):
        if msg.tc1 == 0:  # a request: answer with our clock, the sim's (never 0: that would be a request)
            self._send(peer, mavlink.MAVLink_timesync_message(max(self.core.time_usec * 1000, 1), msg.ts1))

    def _on_ping(self, peer, msg, now_s):
        if msg.target_system == 0 and msg.target_component == 0:  # a request, not an answer to someone
            self._send(peer, mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, *self._source(msg)))

    def _on_ftp(self, peer, msg, now_s):
        """No file system: NAK every request (FileNotFound), so ground stations fall back to the parameter
        protocol at once instead of timing out."""
        if msg.target_system not in (0, self.sysid) or len(msg.payload) < 4:
            return
        seq = (msg.payload[0] | msg.payload[1] << 8) + 1
        reply = [
            seq & 0xFF,
            (seq >> 8) & 0xFF,
            msg.payload[2],
            FTP_NAK,
            1,
            msg.payload[3],
            0,
            0,
            0,
            0,
            0,
            0,
            FTP_FILE_NOT_FOUND,
        ]
        self._send(
            peer,
            mavlink.MAVLink_file_transfer_protocol_message(
                0, *self._source(msg), reply + [0] * (FTP_PAYLOAD_BYTES - len(reply))
            ),
        )

    def _on_setup_signing(self, peer, msg, now_s):
        """SETUP_SIGNING: a new key for every peer (all zero: signing off, refused when signing is required).
        With a key already set, only a correctly signed message gets this far; without one, anyone on the link
        can set one (as on ArduPilot): start with a key, or --signing-required, to close that."""
        if msg.target_system != self.sysid:
            return
        key = bytes(msg.secret_key)
        if not any(key) and self.config.signing_required:
            self.refuse("Signing off refused: signing required")
            return
        self.signing.key = key if any(key) else None
        self.signing.timestamp = max(self.signing.timestamp, msg.initial_timestamp)
        for p in self._peers.values():
            self.signing.attach(p.mav, p.mav.signing.link_id or 1)
        problem = self.signing.save()
        if problem:
            self.refuse(problem[-STATUSTEXT_BYTES:])
        self._statustext(NOTICE, "Signing on" if self.signing.on else "Signing off")
