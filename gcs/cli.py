"""`tidehold-gcs`: a command-line ground station for one Tidehold vehicle (or any MAVLink autopilot).

Subcommands: `status`, `arm`, `disarm`, `mode NAME`, `hover N E D`, `mission upload|download FILE`,
`param list|get|set`; `web` (the browser ground station); `echo`, `record`, `replay` (the Zenoh state bus).
`--connect` takes `udpin:HOST:PORT` or `udpout:HOST:PORT`; the default `udpin:127.0.0.1:14540` listens where
the autopilot streams for scripts (instance N's with `--instance N`). The MAVLink side is `gcs.client`,
shared with the web ground station. Exit codes: 0 done, 1 refused by the vehicle or invalid input, 2 bad
command line, 3 no answer in time, 130 interrupted (Ctrl-C; it ends `status --watch` with 0).

A subcommand is a function `run(args) -> int` registered with `subcommand`, so adding one is one function.
"""

import argparse
import contextlib
import math
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs import bus_tools, wpl
from gcs.client import Ack, RefusedError, VehicleLink, VehicleState
from gcs.web.command import add_web_arguments, serve
from sim.wire.names import Mode
from sim.wire.ports import API, INSTANCE_HELP, WEB_HTTP
from sim.wire.signing import key_from_args

EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_TIMEOUT, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
SETPOINT_PERIOD_S = 0.5
PROGRESS_PERIOD_S = 1.0
STATE_WAIT_S = 3.0  # an accepted arm or mode change shows in the heartbeat within this


class CliError(Exception):
    """A failure to report in one line, with the exit code it gives."""

    def __init__(self, message: str, code: int = EXIT_REFUSED):
        super().__init__(message)
        self.code = code


def refusal(what: str, reason: str | None) -> str:
    """`what`, with the vehicle's reason when it gave one."""
    return f"{what}: {reason}" if reason else what


@contextlib.contextmanager
def mission_errors(what: str) -> Iterator[None]:
    """The mission protocol's failures, named by `what`."""
    try:
        yield
    except TimeoutError as error:
        raise CliError(f"{what}: {error}", EXIT_TIMEOUT) from error
    except RefusedError as error:
        raise CliError(f"{what}: {error}") from error


def require(ack: Ack, what: str) -> None:
    if not ack.ok:
        raise CliError(refusal(f"{what} refused ({ack.name})", ack.reason))


def set_mode(link: VehicleLink, v: VehicleState, mode: Mode) -> None:
    name = v.identity.mode_name(mode)
    require(link.set_mode(v.sysid, mode), f"mode {name}")
    if not link.wait_state(v.sysid, lambda s: s.mode is mode, STATE_WAIT_S):
        raise CliError(f"mode {name} accepted but not reported", EXIT_TIMEOUT)


def arm_or_disarm(link: VehicleLink, v: VehicleState, arm: bool) -> None:
    what = "arm" if arm else "disarm"
    require(link.arm(v.sysid, arm), what)
    if not link.wait_state(v.sysid, lambda s: s.armed == arm, STATE_WAIT_S):
        raise CliError(f"{what} accepted but not reported", EXIT_TIMEOUT)


# ---- subcommands ----------------------------------------------------------------------------------------

SUBCOMMANDS: dict[str, tuple[str, Callable, Callable]] = {}


def subcommand(name: str, help: str, arguments: Callable[[argparse.ArgumentParser], None] = lambda p: None):
    """Register `run(args) -> exit code` as subcommand `name`; `arguments` adds its options to its parser."""

    def register(run: Callable[[argparse.Namespace], int]):
        SUBCOMMANDS[name] = (help, arguments, run)
        return run

    return register


@contextlib.contextmanager
def connect(args: argparse.Namespace) -> Iterator[tuple[VehicleLink, VehicleState]]:
    """The link and the vehicle it heard first (or `--sysid`) within `--wait`. No heartbeat of ours: a
    command line's would stop when it exits, and the vehicle's GCS failsafe would take that for a lost GCS."""
    try:
        key = key_from_args(args)
    except ValueError as error:
        raise CliError(str(error), EXIT_USAGE) from error
    url = args.connect or f"udpin:127.0.0.1:{API.of(args.instance)}"
    try:
        link = VehicleLink(url, key, heartbeat=False)
    except (ValueError, OSError) as error:
        raise CliError(f"cannot open {url}: {error}", EXIT_USAGE) from error
    with link:
        v = link.wait_vehicle(args.wait, args.sysid)
        if v is None:
            raise CliError(f"no autopilot heard on {url} within {args.wait:g} s", EXIT_TIMEOUT)
        yield link, v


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


def _status_lines(v: VehicleState) -> list[str]:
    state = mavlink.enums["MAV_STATE"][v.heartbeat.system_status].name.removeprefix("MAV_STATE_")
    armed = "ARMED" if v.armed else "disarmed"
    lines = [f"vehicle {v.sysid} ({v.identity.name})  {v.mode_name()}  {armed}  {state}"]
    lines += [line(v.messages[name]) for name, line in STATUS_LINES if name in v.messages]
    if v.texts:
        lines.append(f"last message  {v.texts[-1][1]}")
    return lines


def _add_status(p):
    p.add_argument("--watch", action="store_true", help="refresh every second until Ctrl-C")


@subcommand("status", "one-screen summary of the vehicle", _add_status)
def cmd_status(args) -> int:
    with connect(args) as (link, v):
        try:
            while True:
                link.wait(v.sysid, "SYS_STATUS", 1.5)
                link.wait(v.sysid, "LOCAL_POSITION_NED", 0.5)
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
        with connect(args) as (link, v):
            arm_or_disarm(link, v, arm)
        print("armed" if arm else "disarmed")
        return EXIT_OK

    return run


subcommand("arm", "arm the vehicle (its pre-arm checks apply)")(arming(True))
subcommand("disarm", "disarm the vehicle")(arming(False))


def parse_mode(v: VehicleState, name: str) -> Mode:
    mode = v.mode_named(name)
    if mode is None:
        names = ", ".join(v.identity.mode_name(m) for m in v.identity.modes)
        raise CliError(f"unknown mode {name!r}; modes: {names}", EXIT_USAGE)
    return mode


def _add_mode(p):
    p.add_argument(
        "name", help="mode name, e.g. GUIDED, POSHOLD, ALT_HOLD, MANUAL (ardusub) or OFFBOARD (px4)"
    )


@subcommand("mode", "switch mode", _add_mode)
def cmd_mode(args) -> int:
    with connect(args) as (link, v):
        set_mode(link, v, parse_mode(v, args.name))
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
    with connect(args) as (link, v):
        return hover(link, v, args)


def hover(link: VehicleLink, v: VehicleState, args) -> int:
    target = (args.north, args.east, args.down)
    radius = args.radius if args.radius is not None else link.param_read(v.sysid, "WP_RADIUS_M").value
    if v.mode is not Mode.GUIDED:
        set_mode(link, v, Mode.GUIDED)
    if not v.armed:
        print("arming")
        arm_or_disarm(link, v, True)
    yaw = math.radians(args.yaw) if args.yaw is not None else None
    started_s = time.monotonic()
    deadline = started_s + args.timeout
    next_setpoint_s = next_progress_s = 0.0
    with link.inbox(v.sysid, "LOCAL_POSITION_NED") as positions:
        while True:
            now = time.monotonic()
            if now >= next_setpoint_s:
                link.send_position_target(v.sysid, target, yaw)
                next_setpoint_s = now + SETPOINT_PERIOD_S
            p = positions.next(0.5)
            if v.mode is not Mode.GUIDED or not v.armed:
                state = f"{v.mode_name()}, {'armed' if v.armed else 'disarmed'}"
                raise CliError(refusal(f"hover interrupted: {state}", link.reason(v.sysid, started_s)))
            if p is None:
                if now > deadline:
                    raise CliError("hover: no position from the vehicle", EXIT_TIMEOUT)
                continue
            distance = math.dist((p.x, p.y, p.z), target)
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
        with connect(args) as (link, v), mission_errors("mission upload"):
            ack = link.mission_upload(v.sysid, items)
        if not ack.ok:
            raise CliError(refusal(f"mission refused ({ack.name})", ack.reason))
        print(f"uploaded {len(items)} items")
    else:
        with connect(args) as (link, v), mission_errors("mission download"):
            items, current = link.mission_download(v.sysid)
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
    with connect(args) as (link, v):
        if args.action == "list":
            for p in link.param_list(v.sysid):
                print(f"{p.name:16s} {p.value:g}")
        elif args.action == "get":
            print(f"{args.name} {link.param_read(v.sysid, args.name).value:g}")
        else:
            echo = link.param_set(v.sysid, args.name, args.value)
            if not echo.accepted:
                raise CliError(refusal(f"{args.name} kept at {echo.value:g}", echo.reason))
            print(f"{args.name} {echo.value:g}")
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
        help="udpin:HOST:PORT (listen; default udpin:127.0.0.1:14540) or udpout:HOST:PORT",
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
    except TimeoutError as error:  # the vehicle's link: no answer after every try
        print(f"tidehold-gcs: {error}", file=sys.stderr)
        return EXIT_TIMEOUT
    except RefusedError as error:  # the vehicle's link: refused without an ACK
        print(f"tidehold-gcs: {error}", file=sys.stderr)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        print("tidehold-gcs: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
