"""`tidehold-gcs`: a command-line ground station for one Tidehold vehicle (or any MAVLink autopilot).

Subcommands: `status`, `arm`, `disarm`, `mode NAME`, `hover N E D`, `mission upload|download FILE`,
`param list|get|set`; `web` (the browser ground station); `echo`, `record`, `replay` (the Zenoh state bus).
`--connect` takes pymavlink's connection syntax; the default `udpin:127.0.0.1:14540`
listens where the autopilot streams for scripts (instance N's with `--instance N`). Exit codes: 0 done,
1 refused by the vehicle or invalid input, 2 bad command line, 3 no answer in time, 130
interrupted (Ctrl-C; it ends `status --watch` with 0).

A subcommand is a function `run(args) -> int` registered with `subcommand`, so adding one is one function.
"""

import os

os.environ.setdefault("MAVLINK20", "1")  # before mavutil is imported: MAVLink 2, the common dialect
os.environ.setdefault("MAVLINK_DIALECT", "common")

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

from pymavlink import mavutil

from gcs import bus_tools, wpl
from gcs.web.command import add_web_arguments, serve
from sim.wire.identity import IDENTITIES, Identity
from sim.wire.mission_items import Item
from sim.wire.names import Mode
from sim.wire.ports import API, INSTANCE_HELP, WEB_HTTP
from sim.wire.position_target import MASK_POSITION_YAW
from sim.wire.signing import key_from_args

mavlink = mavutil.mavlink

GCS_SYSID, GCS_COMPID = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER
EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_TIMEOUT, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
COMMAND_TRIES, COMMAND_WAIT_S = 3, 1.5
SETPOINT_PERIOD_S = 0.5
PROGRESS_PERIOD_S = 1.0
MASK_POSITION = MASK_POSITION_YAW | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE


class CliError(Exception):
    """A failure to report in one line, with the exit code it gives."""

    def __init__(self, message: str, code: int = EXIT_REFUSED):
        super().__init__(message)
        self.code = code


class Vehicle:
    """A MAVLink connection to one autopilot (component 1): messages, commands, and the heartbeat's state."""

    def __init__(self, url: str, timeout_s: float, sysid: int | None = None, key: bytes | None = None):
        try:
            self.conn = mavutil.mavlink_connection(
                url, source_system=GCS_SYSID, source_component=GCS_COMPID, autoreconnect=True
            )
        except Exception as error:  # mavutil raises whatever the transport raises
            raise CliError(f"cannot open {url}: {error}", EXIT_USAGE) from error
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.statustexts: list[str] = []
        self.heartbeat = self.wait(
            "HEARTBEAT",
            timeout_s,
            lambda m: (
                m.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
                and m.type != mavlink.MAV_TYPE_GCS
                and (sysid is None or m.get_srcSystem() == sysid)
            ),
        )
        if self.heartbeat is None:
            raise CliError(f"no autopilot heard on {url} within {timeout_s:g} s", EXIT_TIMEOUT)
        self.sysid = self.heartbeat.get_srcSystem()
        self.identity = next(
            (i for i in IDENTITIES.values() if i.autopilot == self.heartbeat.autopilot), IDENTITIES["ardusub"]
        )

    # ---- receiving --------------------------------------------------------------------------------------

    def wait(self, kind: str | list[str], timeout_s: float, condition: Callable = lambda m: True):
        """The next message of `kind` from the vehicle satisfying `condition`, or None after timeout_s."""
        kinds = {kind} if isinstance(kind, str) else set(kind)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if m is None or (hasattr(self, "sysid") and m.get_srcSystem() != self.sysid):
                continue
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1:
                self.heartbeat = m
            elif m.get_type() == "STATUSTEXT":
                self.statustexts.append(m.text)
            if m.get_type() in kinds and condition(m):
                return m
        return None

    def refusal(self, what: str) -> str:
        """`what`, with the vehicle's latest STATUSTEXT as the reason when it sent one."""
        return f"{what}: {self.statustexts[-1]}" if self.statustexts else what

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> Mode | None:
        return self.identity.mode_from_custom(self.heartbeat.custom_mode)

    def mode_name(self) -> str:
        mode = self.mode
        return self.identity.mode_name(mode) if mode is not None else f"mode {self.heartbeat.custom_mode}"

    # ---- sending ----------------------------------------------------------------------------------------

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG, resent until its COMMAND_ACK arrives; returns the MAV_RESULT."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.statustexts.clear()
        for attempt in range(COMMAND_TRIES):
            self.conn.mav.command_long_send(self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, command, attempt, *p)
            ack = self.wait("COMMAND_ACK", COMMAND_WAIT_S, lambda m: m.command == command)
            if ack is not None:
                self.wait("STATUSTEXT", 0.2)  # the reason of a refusal follows the ACK closely
                return ack.result
        raise CliError(f"no answer to command {command}", EXIT_TIMEOUT)

    def require(self, command: int, what: str, *params: float) -> None:
        result = self.command(command, *params)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            name = (
                mavlink.enums["MAV_RESULT"][result].name if result in mavlink.enums["MAV_RESULT"] else result
            )
            raise CliError(self.refusal(f"{what} refused ({name})"))

    def wait_state(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        """Whether the heartbeat shows `condition` within timeout_s."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.wait("HEARTBEAT", 0.3)
        return True

    def set_mode(self, mode: Mode) -> None:
        number = self.identity.custom_mode(mode)
        main, sub = (
            ((number >> 16) & 0xFF, (number >> 24) & 0xFF) if self.identity.bytewise_ints else (number, 0)
        )
        name = self.identity.mode_name(mode)
        self.require(
            mavlink.MAV_CMD_DO_SET_MODE, f"mode {name}", mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub
        )
        if not self.wait_state(lambda: self.mode is mode, 3.0):
            raise CliError(f"mode {name} accepted but not reported", EXIT_TIMEOUT)

    def arm(self, arm: bool) -> None:
        self.require(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, "arm" if arm else "disarm", 1 if arm else 0)
        if not self.wait_state(lambda: self.armed == arm, 3.0):
            raise CliError(f"{'arm' if arm else 'disarm'} accepted but not reported", EXIT_TIMEOUT)

    # ---- parameters -------------------------------------------------------------------------------------

    def _param(self, m) -> tuple[str, float]:
        value = m.param_value
        if m.param_type != mavlink.MAV_PARAM_TYPE_REAL32:
            value = self.identity.decode_int(value)
        return m.param_id, value

    def param_read(self, name: str) -> tuple[float, int]:
        """(value, MAV_PARAM_TYPE) of parameter `name`."""
        self.statustexts.clear()
        for _ in range(COMMAND_TRIES):
            self.conn.mav.param_request_read_send(
                self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, name.encode(), -1
            )
            m = self.wait(
                ["PARAM_VALUE", "STATUSTEXT"],
                COMMAND_WAIT_S,
                lambda m: getattr(m, "param_id", None) == name or name in getattr(m, "text", ""),
            )
            if m is not None and m.get_type() == "PARAM_VALUE":
                return self._param(m)[1], m.param_type
            if m is not None:  # the vehicle says why (an unknown name)
                raise CliError(m.text)
        raise CliError(f"no answer reading {name}", EXIT_TIMEOUT)

    def param_list(self) -> list[tuple[str, float]]:
        """Every parameter in index order (missing ones re-requested by index)."""
        values: dict[int, tuple[str, float]] = {}
        count = None
        self.conn.mav.param_request_list_send(self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1)
        for _ in range(COMMAND_TRIES + 1):
            while (m := self.wait("PARAM_VALUE", 1.0)) is not None:
                values[m.param_index] = self._param(m)
                count = m.param_count
                if len(values) == count:
                    return [values[i] for i in range(count)]
            if count is None:
                self.conn.mav.param_request_list_send(self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1)
                continue
            for index in sorted(set(range(count)) - set(values)):
                self.conn.mav.param_request_read_send(self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, b"", index)
        raise CliError("parameter list incomplete", EXIT_TIMEOUT)

    def param_set(self, name: str, value: float) -> float:
        """Set `name` and return the value the vehicle echoes (its refusal raises, with its reason)."""
        _, kind = self.param_read(name)
        wire = value if kind == mavlink.MAV_PARAM_TYPE_REAL32 else self.identity.encode_int(round(value))
        if kind != mavlink.MAV_PARAM_TYPE_REAL32 and value != round(value):
            raise CliError(f"{name} takes whole numbers, not {value:g}")
        self.statustexts.clear()
        for _ in range(COMMAND_TRIES):
            self.conn.mav.param_set_send(
                self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, name.encode(), wire, kind
            )
            m = self.wait("PARAM_VALUE", COMMAND_WAIT_S, lambda m: m.param_id == name)
            if m is None:
                continue
            echoed = self._param(m)[1]
            if not math.isclose(echoed, value, rel_tol=1e-6, abs_tol=1e-30):
                self.wait("STATUSTEXT", 0.2)
                raise CliError(self.refusal(f"{name} kept at {echoed:g}"))
            return echoed
        raise CliError(f"no answer setting {name}", EXIT_TIMEOUT)

    # ---- missions ---------------------------------------------------------------------------------------

    def mission_upload(self, items: list[Item]) -> None:
        mission = mavlink.MAV_MISSION_TYPE_MISSION
        self.conn.mav.mission_count_send(self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, len(items), mission)
        while True:
            m = self.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 5.0)
            if m is None:
                raise CliError("mission upload: no answer", EXIT_TIMEOUT)
            if m.get_type() == "MISSION_ACK":
                if m.type != mavlink.MAV_MISSION_ACCEPTED:
                    raise CliError(
                        self.refusal(f"mission refused ({mavlink.enums['MAV_MISSION_RESULT'][m.type].name})")
                    )
                return
            if not 0 <= m.seq < len(items):
                raise CliError(f"mission upload: vehicle asked for item {m.seq} of {len(items)}")
            self.conn.mav.send(
                items[m.seq].message((self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1), m.seq, m.seq == 0)
            )

    def mission_download(self) -> tuple[list[Item], int]:
        """The vehicle's mission items and the current one's seq."""
        mission = mavlink.MAV_MISSION_TYPE_MISSION
        self.conn.mav.mission_request_list_send(self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, mission)
        m = self.wait("MISSION_COUNT", 5.0)
        if m is None:
            raise CliError("mission download: no answer", EXIT_TIMEOUT)
        items, current = [], 0
        for seq in range(m.count):
            for _ in range(COMMAND_TRIES):
                self.conn.mav.mission_request_int_send(
                    self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, seq, mission
                )
                item = self.wait("MISSION_ITEM_INT", COMMAND_WAIT_S, lambda i, seq=seq: i.seq == seq)
                if item is not None:
                    items.append(Item.from_message(item))
                    current = seq if item.current else current
                    break
            else:
                raise CliError(f"mission download: no item {seq}", EXIT_TIMEOUT)
        self.conn.mav.mission_ack_send(
            self.sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_MISSION_ACCEPTED, mission
        )
        return items, current


# ---- subcommands ----------------------------------------------------------------------------------------

SUBCOMMANDS: dict[str, tuple[str, Callable, Callable]] = {}


def subcommand(name: str, help: str, arguments: Callable[[argparse.ArgumentParser], None] = lambda p: None):
    """Register `run(args) -> exit code` as subcommand `name`; `arguments` adds its options to its parser."""

    def register(run: Callable[[argparse.Namespace], int]):
        SUBCOMMANDS[name] = (help, arguments, run)
        return run

    return register


def connect(args: argparse.Namespace) -> Vehicle:
    try:
        key = key_from_args(args)
    except ValueError as error:
        raise CliError(str(error), EXIT_USAGE) from error
    url = args.connect or f"udpin:127.0.0.1:{API.of(args.instance)}"
    return Vehicle(url, args.wait, args.sysid, key)


STATUS_LINES = (  # (message, its line in `status`)
    (
        "LOCAL_POSITION_NED",
        lambda p: (
            f"position NED  {p.x:9.2f} {p.y:9.2f} {p.z:9.2f} m   "
            f"velocity {p.vx:6.2f} {p.vy:6.2f} {p.vz:6.2f} m/s"
        ),
    ),
    (
        "ATTITUDE",
        lambda a: (
            f"attitude      roll {math.degrees(a.roll):7.2f}  pitch {math.degrees(a.pitch):7.2f}  "
            f"yaw {math.degrees(a.yaw):7.2f} deg"
        ),
    ),
    (
        "POSITION_TARGET_LOCAL_NED",
        lambda t: f"target NED    {t.x:9.2f} {t.y:9.2f} {t.z:9.2f} m   yaw {math.degrees(t.yaw):7.2f} deg",
    ),
    (
        "GLOBAL_POSITION_INT",
        lambda g: (
            f"global        {g.lat * 1e-7:.7f} {g.lon * 1e-7:.7f}  depth {-g.relative_alt / 1000:.2f} m"
        ),
    ),
    (
        "SYS_STATUS",
        lambda s: (
            f"battery       {s.voltage_battery / 1000:.2f} V  {s.current_battery / 100:.1f} A  "
            f"{s.battery_remaining} %"
        ),
    ),
)


def _status_lines(v: Vehicle) -> list[str]:
    state = mavlink.enums["MAV_STATE"][v.heartbeat.system_status].name.removeprefix("MAV_STATE_")
    armed = "ARMED" if v.armed else "disarmed"
    lines = [f"vehicle {v.sysid} ({v.identity.name})  {v.mode_name()}  {armed}  {state}"]
    lines += [line(v.conn.messages[name]) for name, line in STATUS_LINES if name in v.conn.messages]
    if v.statustexts:
        lines.append(f"last message  {v.statustexts[-1]}")
    return lines


def _add_status(p):
    p.add_argument("--watch", action="store_true", help="refresh every second until Ctrl-C")


@subcommand("status", "one-screen summary of the vehicle", _add_status)
def cmd_status(args) -> int:
    v = connect(args)
    try:
        while True:
            v.wait("SYS_STATUS", 1.5)
            v.wait("LOCAL_POSITION_NED", 0.5)
            lines = _status_lines(v)
            if args.watch and sys.stdout.isatty():
                print("\033[H\033[J", end="")
            print("\n".join(lines), flush=True)
            if not args.watch:
                return EXIT_OK
    except KeyboardInterrupt:  # how --watch ends
        return EXIT_OK


def arming(arm: bool) -> Callable[[argparse.Namespace], int]:
    def run(args) -> int:
        connect(args).arm(arm)
        print("armed" if arm else "disarmed")
        return EXIT_OK

    return run


subcommand("arm", "arm the vehicle (its pre-arm checks apply)")(arming(True))
subcommand("disarm", "disarm the vehicle")(arming(False))


def parse_mode(identity: Identity, name: str) -> Mode:
    """A mode by the identity's name (GUIDED, POSHOLD, OFFBOARD, ...) or Tidehold's (POSITION_HOLD, ...)."""
    wanted = name.upper()
    for mode in identity.modes:
        if wanted in (identity.mode_name(mode), mode.name):
            return mode
    names = ", ".join(identity.mode_name(m) for m in identity.modes)
    raise CliError(f"unknown mode {name!r}; modes: {names}", EXIT_USAGE)


def _add_mode(p):
    p.add_argument(
        "name", help="mode name, e.g. GUIDED, POSHOLD, ALT_HOLD, MANUAL (ardusub) or OFFBOARD (px4)"
    )


@subcommand("mode", "switch mode", _add_mode)
def cmd_mode(args) -> int:
    v = connect(args)
    v.set_mode(parse_mode(v.identity, args.name))
    print(f"mode {v.mode_name()}")
    return EXIT_OK


def _add_hover(p):
    p.add_argument("north", type=float, help="target north [m], world NED")
    p.add_argument("east", type=float, help="target east [m]")
    p.add_argument("down", type=float, help="target depth [m] (down positive)")
    p.add_argument("--yaw", type=float, default=None, help="heading [deg] (default: keep the current one)")
    p.add_argument(
        "--radius", type=float, default=None, help="done within this distance [m] (default WP_RADIUS_M)"
    )
    p.add_argument(
        "--timeout", type=float, default=120.0, help="give up after this [s of wall time] (default 120)"
    )


@subcommand(
    "hover", "hover at a point: GUIDED, armed, the setpoint, until within the acceptance radius", _add_hover
)
def cmd_hover(args) -> int:
    """Switches to GUIDED (OFFBOARD on px4) and arms when needed, then streams the setpoint until there."""
    target = [args.north, args.east, args.down] + ([args.yaw] if args.yaw is not None else [])
    if not all(math.isfinite(x) for x in target) or (args.radius is not None and not args.radius > 0):
        raise CliError("hover takes finite coordinates and a positive radius", EXIT_USAGE)
    v = connect(args)
    radius = args.radius if args.radius is not None else v.param_read("WP_RADIUS_M")[0]
    if v.mode is not Mode.GUIDED:
        v.set_mode(Mode.GUIDED)
    if not v.armed:
        print("arming")
        v.arm(True)
    yaw = math.radians(args.yaw) if args.yaw is not None else 0.0
    mask = MASK_POSITION_YAW if args.yaw is not None else MASK_POSITION
    deadline = time.monotonic() + args.timeout
    next_setpoint_s = next_progress_s = 0.0
    while True:
        now = time.monotonic()
        if now >= next_setpoint_s:
            v.conn.mav.set_position_target_local_ned_send(
                0,
                v.sysid,
                mavlink.MAV_COMP_ID_AUTOPILOT1,
                mavlink.MAV_FRAME_LOCAL_NED,
                mask,
                args.north,
                args.east,
                args.down,
                0,
                0,
                0,
                0,
                0,
                0,
                yaw,
                0,
            )
            next_setpoint_s = now + SETPOINT_PERIOD_S
        p = v.wait("LOCAL_POSITION_NED", 0.5)
        if v.mode is not Mode.GUIDED or not v.armed:
            raise CliError(
                v.refusal(f"hover interrupted: {v.mode_name()}, {'armed' if v.armed else 'disarmed'}")
            )
        if p is None:
            if now > deadline:
                raise CliError("hover: no position from the vehicle", EXIT_TIMEOUT)
            continue
        distance = math.dist((p.x, p.y, p.z), (args.north, args.east, args.down))
        if distance <= radius:
            print(f"reached ({distance:.2f} m from the target)")
            return EXIT_OK
        if now > deadline:
            raise CliError(
                f"hover: not within {radius:g} m after {args.timeout:g} s ({distance:.2f} m away)",
                EXIT_TIMEOUT,
            )
        if now >= next_progress_s:
            print(f"{distance:8.2f} m to go   at {p.x:.2f} {p.y:.2f} {p.z:.2f}", flush=True)
            next_progress_s = now + PROGRESS_PERIOD_S


def _add_mission(p):
    p.add_argument("action", choices=["upload", "download"])
    p.add_argument("file", type=Path, help="QGroundControl WPL 110 text file")


@subcommand("mission", "upload or download the mission (QGroundControl WPL 110 files)", _add_mission)
def cmd_mission(args) -> int:
    if args.action == "upload":
        try:
            items = wpl.read(args.file)
        except (OSError, ValueError) as error:
            raise CliError(f"{args.file}: {error}") from error
        v = connect(args)
        v.mission_upload(items)
        print(f"uploaded {len(items)} items")
    else:
        v = connect(args)
        items, current = v.mission_download()
        try:
            wpl.write(args.file, items, current)
        except OSError as error:
            raise CliError(f"{args.file}: {error}") from error
        print(f"downloaded {len(items)} items to {args.file}")
    return EXIT_OK


def _add_param(p):
    p.add_argument("action", choices=["list", "get", "set"])
    p.add_argument("name", nargs="?", help="parameter name (get, set)")
    p.add_argument("value", nargs="?", type=float, help="new value (set)")


@subcommand("param", "list, read or change parameters", _add_param)
def cmd_param(args) -> int:
    if (args.action != "list" and args.name is None) or (args.action == "set" and args.value is None):
        raise CliError(
            f"param {args.action} takes {'NAME VALUE' if args.action == 'set' else 'NAME'}", EXIT_USAGE
        )
    v = connect(args)
    if args.action == "list":
        for name, value in v.param_list():
            print(f"{name:16s} {value:g}")
    elif args.action == "get":
        print(f"{args.name} {v.param_read(args.name)[0]:g}")
    else:
        print(f"{args.name} {v.param_set(args.name, args.value):g}")
    return EXIT_OK


subcommand("web", f"the browser ground station, http://127.0.0.1:{WEB_HTTP.default_text}", add_web_arguments)(
    serve
)
subcommand("echo", "print the samples on Zenoh keys as JSON lines", bus_tools.add_echo_arguments)(
    bus_tools.echo
)
subcommand("record", "record Zenoh keys to a file", bus_tools.add_record_arguments)(bus_tools.record)
subcommand("replay", "put a recording back on the Zenoh bus", bus_tools.add_replay_arguments)(
    bus_tools.replay
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tidehold-gcs", description=__doc__.split("\n")[0])
    parser.add_argument(
        "--connect",
        default=None,
        metavar="URL",
        help="pymavlink connection, e.g. udpin:127.0.0.1:14540 (the default), udpout:HOST:PORT, tcp:H:P",
    )
    parser.add_argument("--instance", type=int, default=0, help=INSTANCE_HELP)
    parser.add_argument(
        "--sysid", type=int, default=None, help="talk to this system id (default: the first heard)"
    )
    parser.add_argument("--wait", type=float, default=10.0, help="how long to wait for the vehicle [s]")
    parser.add_argument("--signing-key-file", type=Path, default=None, help="MAVLink 2 signing key file")
    parser.add_argument(
        "--signing-passphrase", default=None, help="MAVLink 2 signing passphrase (MAVProxy's)"
    )
    sub = parser.add_subparsers(dest="subcommand", required=True, metavar="SUBCOMMAND")
    for name, (help_text, arguments, run) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        arguments(p)
        p.set_defaults(run=run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except CliError as error:
        print(f"tidehold-gcs: {error}", file=sys.stderr)
        return error.code
    except KeyboardInterrupt:
        print("tidehold-gcs: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
