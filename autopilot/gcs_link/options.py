"""The ground-station options of `tidehold-autopilot` (and `tidehold-sitl`, which passes them on)."""

import argparse
import time
from pathlib import Path

from autopilot.control import CONTROLLERS, ControlSettings
from autopilot.gcs_link.identity import IDENTITIES
from autopilot.gcs_link.link import GcsLink, LinkConfig
from autopilot.gcs_link.signing import key_from_file, key_from_passphrase
from autopilot.params import Params, definitions, params_for_core
from sim.vehicle import Vehicle

__all__ = [
    "API_PORT",
    "GCS_PORT",
    "REBOOT_EXIT_CODE",
    "add_arguments",
    "add_vehicle_arguments",
    "gcs_link",
    "vehicle_argv",
    "with_saved_thrust_limits",
]

GCS_PORT = 14550  # QGroundControl, MAVProxy (+ 10 · instance)
API_PORT = 14540  # MAVSDK, scripts (+ 10 · instance)
REBOOT_EXIT_CODE = (
    75  # the autopilot stopped to be started again (PREFLIGHT_REBOOT_SHUTDOWN); tidehold-sitl does
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """tidehold-autopilot's ground-station options."""
    g = parser.add_argument_group("ground stations (MAVLink)")
    g.add_argument(
        "--gcs-host", default="127.0.0.1", help="where the ground stations run (default 127.0.0.1)"
    )
    g.add_argument(
        "--gcs-port", type=int, default=None, help="stream to this UDP port (default 14550 + 10·instance)"
    )
    g.add_argument("--api-port", type=int, default=None, help="and to this one (default 14540 + 10·instance)")
    g.add_argument(
        "--extra-port",
        type=int,
        action="append",
        default=[],
        help="and to this one too (repeatable; tidehold-sitl's web ground station)",
    )
    g.add_argument(
        "--gcs-listen-port",
        type=int,
        default=0,
        help="our own UDP port (default 0: any free one; replies go to whoever writes)",
    )
    add_vehicle_arguments(g)


def add_vehicle_arguments(group) -> None:
    """The options tidehold-sitl passes on to the autopilot as they are (see `vehicle_argv`)."""
    group.add_argument(
        "--identity",
        choices=sorted(IDENTITIES),
        default="ardusub",
        help="how the vehicle presents itself: ardusub (default) or px4 (for MAVSDK offboard)",
    )
    group.add_argument(
        "--param-file",
        type=Path,
        default=None,
        help="parameters are loaded from and saved to this file (default: not kept)",
    )
    group.add_argument(
        "--mission-file",
        type=Path,
        default=None,
        help="the uploaded mission is kept in this file across restarts (default: not kept)",
    )
    group.add_argument(
        "--signing-key-file", type=Path, default=None, help="MAVLink 2 signing key: 32 bytes or 64 hex digits"
    )
    group.add_argument(
        "--signing-passphrase", default=None, help="MAVLink 2 signing key as sha256(passphrase)"
    )


def vehicle_argv(args: argparse.Namespace) -> list[str]:
    """The options of `add_vehicle_arguments` given in `args`, as command-line words for the autopilot."""
    words = ["--identity", args.identity]
    for flag, value in (
        ("--param-file", args.param_file),
        ("--mission-file", args.mission_file),
        ("--signing-key-file", args.signing_key_file),
        ("--signing-passphrase", args.signing_passphrase),
    ):
        if value is not None:
            words += [flag, str(value)]
    return words


def gcs_link(core, args: argparse.Namespace, sysid: int, instance: int) -> tuple[GcsLink, list[str]]:
    """The link the options ask for, with the parameter file loaded into `core`; and the warnings of loading.

    Raises ValueError on an unreadable key file.
    """
    key = None
    if args.signing_key_file is not None:
        try:
            key = key_from_file(args.signing_key_file)
        except OSError as error:
            raise ValueError(f"signing key: {error}") from error
    elif args.signing_passphrase is not None:
        key = key_from_passphrase(args.signing_passphrase)
    gcs_port = GCS_PORT + 10 * instance if args.gcs_port is None else args.gcs_port
    api_port = API_PORT + 10 * instance if args.api_port is None else args.api_port
    ports = dict.fromkeys((gcs_port, api_port, *args.extra_port))
    targets = tuple((args.gcs_host, port) for port in ports if port > 0)
    params, warnings = params_for_core(core, args.param_file)
    config = LinkConfig(
        sysid, ("0.0.0.0", args.gcs_listen_port), targets, args.identity, key, args.mission_file
    )
    link = GcsLink(core, params, config, time.monotonic())
    reason = link.mission.restore(link.origin, link.home_ned_m)
    if reason:
        warnings.append(f"kept mission not loaded: {reason}")
    return link, warnings


def with_saved_thrust_limits(vehicle: Vehicle, param_file: Path | None) -> Vehicle:
    """`vehicle` with the thruster limits THR_MIN_N / THR_MAX_N saved in `param_file` (those the autopilot
    allocates within; read before the core is built, hence "at the next start"). One limit for every thruster.
    """
    params = Params(definitions(ControlSettings.for_vehicle(vehicle), CONTROLLERS[0]))
    if param_file is not None:
        params.load(param_file)  # its warnings are told when the full registry loads it
    lo, hi = params.thrust_limits_n()
    if lo is None and hi is None:
        return vehicle
    t = vehicle.thrusters
    return vehicle.with_thrust_limits(
        t.min_thrust_n.max() if lo is None else lo, t.max_thrust_n.min() if hi is None else hi
    )
