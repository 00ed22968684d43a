"""The Zenoh state bus plumbing every Tidehold process shares: session configuration, key names, encoding.

It lives in `sim` because `sim` is the bottom of the dependency graph (`gcs` → `autopilot` → `sim`): the sim,
the autopilot and the ground station all open their sessions here, so they agree on endpoints and defaults.

Out of the box a bus works on loopback with no multicast and no separate router: the autopilot opens a
`router` session listening on `loopback_endpoint(instance)` (its Zenoh port, sim.wire.ports); the sim connects
to it as a `client`, ground tools as `peer`s (a peer may connect to several autopilots' routers at once).
`--zenoh-connect`, `--zenoh-listen` and `--zenoh-config FILE.json5` change that for several hosts
(docs/bus.md).

Keys are `tidehold/<sysid>/<topic>`; payloads are msgpack arrays of `msgspec.Struct`s whose first element is a
tag naming the schema and its version (e.g. ``"control/1"``), so a decoder refuses a sample it does not know.
"""

import argparse
import json
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import msgspec
import zenoh

from sim.wire.ports import ZENOH, is_loopback

__all__ = [
    "KEY_ROOT",
    "BusError",
    "Listened",
    "SessionLater",
    "ZenohEndpoints",
    "add_zenoh_arguments",
    "decoder_for",
    "encode",
    "endpoints_from_args",
    "exposure_warning",
    "key",
    "loopback_endpoint",
    "open_session",
    "sysid_of",
    "zenoh_config",
]

KEY_ROOT = "tidehold"
MODES = ("router", "peer", "client")

_encoder = msgspec.msgpack.Encoder()
# PROTOCOL/HOST:PORT (IPv6 hosts in brackets), optionally with Zenoh's #config or ?metadata suffix.
_IP_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws)/(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.-]+):\d{1,5}([#?].*)?$")


class BusError(Exception):
    """A bus configuration or payload that cannot be used, with a message for the user."""


def key(sysid: int | str, topic: str) -> str:
    """The key expression of `topic` (e.g. "autopilot/control") of vehicle `sysid` ("*" for every vehicle)."""
    return f"{KEY_ROOT}/{sysid}/{topic}"


def sysid_of(key_expr: str) -> int | None:
    """The system id in a key `tidehold/<sysid>/...`, or None when the key is not one of ours."""
    parts = str(key_expr).split("/")
    if len(parts) < 3 or parts[0] != KEY_ROOT or not parts[1].isdigit():
        return None
    return int(parts[1])


def encode(sample: msgspec.Struct) -> bytes:
    """The msgpack payload of a schema struct."""
    return _encoder.encode(sample)


def decoder_for(*types: type) -> msgspec.msgpack.Decoder:
    """A decoder of the tagged schema structs `types`; it raises `msgspec.ValidationError` on others."""
    return msgspec.msgpack.Decoder(Union[types])  # noqa: UP007 (a union of a tuple of types)


@dataclass(frozen=True)
class ZenohEndpoints:
    """Where a session listens and connects (Zenoh locators such as ``tcp/127.0.0.1:7447``), and its mode.

    config_file : a JSON5 Zenoh configuration to start from (None: the loopback defaults); the `mode`,
    `listen` and `connect` given here override it.
    """

    mode: str | None = None
    listen: tuple[str, ...] | None = None
    connect: tuple[str, ...] | None = None
    config_file: Path | None = None


def exposure_warning(endpoints: ZenohEndpoints) -> str | None:
    """What listening beyond loopback opens, to be told at start (None: nothing beyond loopback)."""
    hosts = {e: e.partition("/")[2].rpartition(":")[0].strip("[]") for e in endpoints.listen or ()}
    wide = [e for e, host in hosts.items() if not is_loopback(host)]
    if not wide:
        return None
    return (
        f"WARNING: the Zenoh state bus ({', '.join(wide)}) is open beyond this machine, unauthenticated: "
        "anyone who reaches it reads the telemetry and can publish samples (docs/bus.md)"
    )


def loopback_endpoint(instance: int = 0) -> str:
    """The autopilot's default Zenoh router endpoint for vehicle instance N."""
    return f"tcp/127.0.0.1:{ZENOH.of(instance)}"


def zenoh_config(endpoints: ZenohEndpoints) -> zenoh.Config:
    """The Zenoh configuration of `endpoints`: multicast scouting off unless a config file turns it on.

    Raises BusError on an unreadable file, an unknown mode or a malformed endpoint.
    """
    if endpoints.mode is not None and endpoints.mode not in MODES:
        raise BusError(f"zenoh mode must be one of {', '.join(MODES)}, not {endpoints.mode!r}")
    for endpoint in (*(endpoints.listen or ()), *(endpoints.connect or ())):
        if endpoint.split("/")[0] in ("tcp", "udp", "tls", "quic", "ws") and not _IP_ENDPOINT.match(endpoint):
            raise BusError(f"bad Zenoh endpoint {endpoint!r}: want PROTOCOL/HOST:PORT (tcp/10.0.0.2:7447)")
    try:
        if endpoints.config_file is not None:
            config = zenoh.Config.from_file(str(endpoints.config_file))
        else:
            config = zenoh.Config()
            config.insert_json5("scouting/multicast/enabled", "false")
            config.insert_json5("scouting/gossip/enabled", "false")
        if endpoints.mode is not None:
            config.insert_json5("mode", json.dumps(endpoints.mode))
        if endpoints.listen is not None:
            config.insert_json5("listen/endpoints", json.dumps(list(endpoints.listen)))
        if endpoints.connect is not None:
            config.insert_json5("connect/endpoints", json.dumps(list(endpoints.connect)))
    except (zenoh.ZError, OSError, ValueError) as error:
        raise BusError(f"bad Zenoh configuration: {_reason(error)}") from error
    return config


def _reason(error: Exception) -> str:
    """Zenoh's message without the source locations it appends."""
    return re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(error)).strip()


def open_session(endpoints: ZenohEndpoints) -> zenoh.Session:
    """Open a Zenoh session; BusError (with Zenoh's reason) when it cannot, e.g. a port already in use.

    A peer opens at once and connects to its endpoints when they appear; a client opens once its router
    answers (see `open_session_later` for processes that must not wait for it).
    """
    config = zenoh_config(endpoints)
    try:
        return zenoh.open(config)
    except zenoh.ZError as error:
        raise BusError(f"cannot open the Zenoh session: {_reason(error)}") from error


CLOSE_WAIT_S = 0.5  # how long `SessionLater.close` lets an open in progress finish


class Listened:
    """Whether anybody subscribes to `publisher`'s key, in `now`: kept by Zenoh's matching listener on its
    own thread, which is told at once when somebody already does. A publisher that asked `matching_status`
    every lockstep step paid 8-11 µs a step for it there (0.9 µs in a tight loop); this is an attribute."""

    def __init__(self, publisher: zenoh.Publisher):
        self.now = False
        self._listener = publisher.declare_matching_listener(self._heard)

    def _heard(self, status: zenoh.MatchingStatus) -> None:
        self.now = status.matching

    def undeclare(self) -> None:
        self._listener.undeclare()


class SessionLater:
    """A client session opened in a background thread, for a process that must run before its router is up:
    `session` is None until it is open (what is published before that is not sent).

    The configuration is checked at once (BusError); a client then waits for its router without a time limit.
    """

    def __init__(self, endpoints: ZenohEndpoints, on_open):
        config = zenoh_config(endpoints)
        if endpoints.mode == "client":
            config.insert_json5("connect/timeout_ms", "-1")
        self.session: zenoh.Session | None = None
        self.error: str | None = None
        self._closed = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(
            target=self._open, args=(config, on_open), daemon=True, name="zenoh-open"
        )
        self._thread.start()

    def _open(self, config: zenoh.Config, on_open) -> None:
        try:
            session = zenoh.open(config)
        except zenoh.ZError as error:
            self.error = f"cannot open the Zenoh session: {_reason(error)}"
            return
        with self._lock:
            if self._closed.is_set():
                session.close()
                return
            on_open(session)
            self.session = session

    def close(self) -> None:
        with self._lock:
            self._closed.set()
            if self.session is not None:
                self.session.close()
        # An open that completes while the interpreter shuts down runs Python on a dying thread (glibc aborts
        # the process): let one that is about to complete finish here; one still waiting for its router stays
        # blocked in native code, harmless at exit.
        self._thread.join(CLOSE_WAIT_S)


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The --zenoh-connect / --zenoh-listen / --zenoh-config options of every Tidehold process."""
    group = parser.add_argument_group("Zenoh state bus (docs/bus.md)")
    group.add_argument(
        "--zenoh-connect",
        action="append",
        metavar="ENDPOINT",
        default=None,
        help="connect to this Zenoh endpoint, e.g. tcp/10.0.0.2:7447 (repeatable)",
    )
    group.add_argument(
        "--zenoh-listen",
        action="append",
        metavar="ENDPOINT",
        default=None,
        help="listen on this Zenoh endpoint, e.g. tcp/0.0.0.0:7447 (repeatable)",
    )
    group.add_argument(
        "--zenoh-config",
        type=Path,
        metavar="FILE",
        default=None,
        help="a JSON5 Zenoh configuration file (mode, endpoints, scouting); the flags above override it",
    )


def endpoints_from_args(args: argparse.Namespace, role: str, instance: int = 0) -> ZenohEndpoints:
    """The session of a process in `role` ("autopilot", "sim" or "gcs") from its command line.

    Defaults: the autopilot is a router listening on `loopback_endpoint(instance)`; the sim a client and the
    ground tools peers, connecting to it. With --zenoh-config, only the flags given override the file.
    """
    if role not in ("autopilot", "sim", "gcs"):
        raise ValueError(f"unknown bus role {role!r}")
    listen = tuple(args.zenoh_listen) if args.zenoh_listen else None
    connect = tuple(args.zenoh_connect) if args.zenoh_connect else None
    if args.zenoh_config is not None:
        return ZenohEndpoints(None, listen, connect, args.zenoh_config)
    if role == "autopilot":
        return ZenohEndpoints("router", listen or (loopback_endpoint(instance),), connect or ())
    mode = "client" if role == "sim" else "peer"
    return ZenohEndpoints(mode, listen or (), connect or (loopback_endpoint(instance),))
