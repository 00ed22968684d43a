"""The ground-station options of `tidehold-autopilot` (and `tidehold-sitl`, which passes them on)."""

import argparse
import sys
import time
from pathlib import Path

from autopilot.control import ControlSettings
from autopilot.gcs_link.link import GcsLink, LinkConfig
from autopilot.params import Params, definitions, params_for_core
from sim.model.vehicle import VehicleModel
from sim.wire.identity import IDENTITIES
from sim.wire.names import CONTROLLERS
from sim.wire.ports import API, GCS, is_loopback, port_refusal
from sim.wire.signing import key_from_args

__all__ = [
    "REBOOT_EXIT_CODE",
    "add_arguments",
    "add_vehicle_arguments",
    "gcs_link",
    "vehicle_argv",
    "with_saved_thrust_limits",
]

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
        "--gcs-port", type=int, default=None, help=f"stream to this UDP port (default {GCS.default_text})"
    )
    g.add_argument("--api-port", type=int, default=None, help=f"and to this one (default {API.default_text})")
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
    g.add_argument(
        "--gcs-listen-host",
        default="127.0.0.1",
        help="address of our own UDP socket (default 127.0.0.1: this machine only; another address, e.g. "
        "0.0.0.0, lets the network command the vehicle: sign the link)",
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
        "--signing-key-file", type=Path, default=None, help="MAVLink 2 signing key: 32 bytes or 64 hex digits"
    )
    group.add_argument(
        "--signing-passphrase", default=None, help="MAVLink 2 signing key as sha256(passphrase)"
    )
    group.add_argument(
        "--signing-required",
        action="store_true",
        help="refuse to start without a signing key, and refuse SETUP_SIGNING turning signing off",
    )
    group.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help="keep the signing key and replay state and the mission here across restarts (default: not)",
    )


def vehicle_argv(args: argparse.Namespace) -> list[str]:
    """The options of `add_vehicle_arguments` given in `args`, as command-line words for the autopilot."""
    words = ["--identity", args.identity]
    for flag, value in (
        ("--param-file", args.param_file),
        ("--signing-key-file", args.signing_key_file),
        ("--signing-passphrase", args.signing_passphrase),
        ("--state-dir", args.state_dir),
    ):
        if value is not None:
            words += [flag, str(value)]
    if args.signing_required:
        words.append("--signing-required")
    return words


def gcs_link(core, args: argparse.Namespace, sysid: int, instance: int) -> tuple[GcsLink, list[str]]:
    """The link the options ask for, with the parameter file loaded into `core`; and the warnings of loading.

    Raises ValueError on an unreadable key file, a wider bind that was not asked for, or signing required
    without a key. A bind beyond loopback is warned about on stderr.
    """
    key = key_from_args(args)
    listen_host = args.gcs_listen_host
    if not is_loopback(args.gcs_host) and is_loopback(listen_host):
        raise ValueError(
            f"--gcs-host {args.gcs_host} is beyond this machine: give --gcs-listen-host too "
            "(e.g. 0.0.0.0), knowing that the network can then command the vehicle"
        )
    gcs_port = GCS.chosen(args.gcs_port, instance)
    api_port = API.chosen(args.api_port, instance)
    for flag, port, moved in (
        ("--gcs-port", gcs_port, args.gcs_port is None),
        ("--api-port", api_port, args.api_port is None),
        *(("--extra-port", p, False) for p in args.extra_port),
        ("--gcs-listen-port", args.gcs_listen_port, False),
    ):
        refusal = port_refusal(flag, port, instance if moved else 0, zero_ok=True)  # 0: none, or any free
        if refusal:
            raise ValueError(refusal)
    ports = dict.fromkeys((gcs_port, api_port, *args.extra_port))
    targets = tuple((args.gcs_host, port) for port in ports if port > 0)
    params, warnings = params_for_core(core, args.param_file)
    config = LinkConfig(
        sysid,
        (listen_host, args.gcs_listen_port),
        targets,
        args.identity,
        key,
        args.state_dir,
        args.signing_required,
    )
    try:
        if args.state_dir is not None:
            args.state_dir.mkdir(parents=True, exist_ok=True)
        link = GcsLink(core, params, config, time.monotonic())
    except OSError as error:
        where = f"udp {listen_host}:{args.gcs_listen_port}"
        raise ValueError(f"GCS link on {where}: {error.strerror or error}") from error
    if args.signing_required and not link.signing.on:
        link.close()
        raise ValueError("--signing-required: no signing key (--signing-key-file, --signing-passphrase)")
    if not is_loopback(listen_host):
        print(
            f"tidehold-autopilot: WARNING: the MAVLink GCS link (udp {listen_host}:{link.port}) is open "
            f"beyond this machine: anyone who can reach it can arm, steer and reconfigure the vehicle"
            f"{'' if link.signing.on else ' (signing is off)'}",
            file=sys.stderr,
        )
    return link, warnings + link.warnings


def with_saved_thrust_limits(vehicle: VehicleModel, param_file: Path | None) -> VehicleModel:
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
