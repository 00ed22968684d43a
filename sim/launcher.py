"""`tidehold-sitl`: the whole SITL with one command. Starts the sim, the autopilot and the web ground station
as child processes, says where to connect, forwards Ctrl-C and stops every child.

With no arguments it runs the paper's vehicle and scenario with COC (Tidehold's well-posed `coc`) at 11× real
time (the paper's 1999-step experiment in about three minutes), armed in GUIDED at the scenario's target, and
then keeps hovering and accepting setpoints. Exits 0 after --duration sim seconds or on Ctrl-C, and non-zero
with a message when a child dies. See docs/sitl.md.
"""

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from autopilot.gcs_link.options import REBOOT_EXIT_CODE, add_vehicle_arguments, vehicle_argv
from gcs.web.guard import TOKEN_ENV, new_token
from sim.__main__ import SENSOR_NOISE_CHOICES, choose_scenario, depth_failure_usec, positive, speedup
from sim.impair import ImpairedRelay, Impairment
from sim.wire.ports import (
    API,
    GCS,
    HIL,
    INSTANCE_HELP,
    WEB_HTTP,
    WEB_MAVLINK,
    ZENOH,
    instance_sysid,
    port_refusal,
    sysid_refusal,
)

PAPER_SPEEDUP = 11.0  # 1999 steps of 1 s in about three minutes
STOP_TIMEOUT_S = 10.0  # a child still running this long after SIGINT is killed


def speedup_text(text: str) -> str:
    """--speedup as the sim will read it, refused here rather than in the child."""
    speedup(text)
    return text


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="tidehold-sitl", description=__doc__.split("\n")[0])
    p.add_argument("--vehicle", default="paper-auv", help="vehicle preset (default paper-auv)")
    p.add_argument("--scenario", default=None, help="see tidehold-sim --help (default: the vehicle's)")
    p.add_argument("--controller", default="coc", help="lqr, smc, coc-paper or coc (default)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--speedup",
        type=speedup_text,
        default=None,
        help=f"multiple of real time or 'max' (default {PAPER_SPEEDUP:g} for paper-auv, else 1)",
    )
    p.add_argument("--duration", type=positive, default=None, help="sim seconds to run, then exit 0")
    p.add_argument(
        "--depth-sensor-fails-at",
        default=None,
        metavar="SECONDS",
        help="the sim's depth sensor fails at this sim time (see tidehold-sim --help)",
    )
    p.add_argument(
        "--sensor-noise",
        choices=SENSOR_NOISE_CHOICES,
        default="off",
        help="see tidehold-sim --help (default off: the autopilot gets the true state)",
    )
    p.add_argument("--instance", type=int, default=0, help=INSTANCE_HELP)
    p.add_argument("--headless", action="store_true", help="no web ground station")
    p.add_argument(
        "--log",
        type=Path,
        default=None,
        help="directory for plant.csv (sim), steps.csv and gcs.tlog (autopilot)",
    )
    p.add_argument("--sim-port", type=int, default=None, help=f"HIL port (default {HIL.default_text})")
    p.add_argument("--gcs-port", type=int, default=None, help=f"GCS UDP port (default {GCS.default_text})")
    p.add_argument("--api-port", type=int, default=None, help=f"API UDP port (default {API.default_text})")
    p.add_argument(
        "--web-port", type=int, default=None, help=f"web GCS port (default {WEB_HTTP.default_text})"
    )
    p.add_argument(
        "--web-mavlink-port",
        type=int,
        default=None,
        help=f"UDP port the autopilot streams to for the web GCS (default {WEB_MAVLINK.default_text})",
    )
    p.add_argument(
        "--zenoh-port",
        type=int,
        default=None,
        help=f"TCP port of the autopilot's Zenoh router (default {ZENOH.default_text})",
    )
    p.add_argument("--sysid", type=int, default=None, help="MAVLink system id (default N + 1)")
    p.add_argument(
        "--impair-hil",
        metavar="SPEC",
        default=None,
        help="relay the HIL link through an impaired one, e.g. loss=0.1,jitter_ms=5,dup=0.03 (sim/impair.py)",
    )
    add_vehicle_arguments(p.add_argument_group("ground stations (MAVLink)"))
    return p.parse_args(argv)


def child_commands(args: argparse.Namespace, relay_port: int | None = None) -> dict[str, list[str]]:
    """The command line of each child process, by name (the autopilot sends to relay_port, an impaired relay
    to the sim, when given); ValueError for an id or port out of range."""
    scenario, _ = choose_scenario(args.vehicle, args.scenario, args.seed)
    n = args.instance
    refusal = sysid_refusal(n + 1 if args.sysid is None else args.sysid, n if args.sysid is None else 0)
    for flag, value, port in (
        ("--sim-port", args.sim_port, HIL),
        ("--gcs-port", args.gcs_port, GCS),
        ("--api-port", args.api_port, API),
        ("--web-port", args.web_port, WEB_HTTP),
        ("--web-mavlink-port", args.web_mavlink_port, WEB_MAVLINK),
        ("--zenoh-port", args.zenoh_port, ZENOH),
    ):
        refusal = refusal or port_refusal(flag, port.chosen(value, n), n if value is None else 0)
    if args.log is not None and args.log.exists() and not args.log.is_dir():
        refusal = refusal or f"--log {args.log}: not a directory"
    if refusal:
        raise ValueError(refusal)
    default_pace = PAPER_SPEEDUP if args.vehicle == "paper-auv" else 1.0
    pace = repr(default_pace) if args.speedup is None else args.speedup
    sim_port = HIL.chosen(args.sim_port, args.instance)
    zenoh = f"tcp/127.0.0.1:{ZENOH.chosen(args.zenoh_port, args.instance)}"
    python = [sys.executable, "-m"]
    common = ["--vehicle", args.vehicle, "--instance", str(args.instance)]
    logs = [] if args.log is None else ["--log", str(args.log)]
    sim = [
        *python,
        "sim",
        *common,
        "--seed",
        str(args.seed),
        "--port",
        str(sim_port),
        "--speedup",
        pace,
        "--sensor-noise",
        args.sensor_noise,
        "--zenoh-connect",
        zenoh,
        *logs,
    ]
    if args.scenario is not None:
        sim += ["--scenario", args.scenario]
    if args.duration is not None:
        sim += ["--duration", repr(args.duration)]
    if depth_failure_usec(args.depth_sensor_fails_at) is not None:
        sim += ["--depth-sensor-fails-at", args.depth_sensor_fails_at]
    n, e, d, _, _, yaw = scenario.target_pose
    autopilot = [
        *python,
        "autopilot",
        *common,
        "--controller",
        args.controller,
        "--sim-port",
        str(relay_port or sim_port),
        "--gcs-port",
        str(GCS.chosen(args.gcs_port, args.instance)),
        "--api-port",
        str(API.chosen(args.api_port, args.instance)),
        "--arm-on-start",
        "--mode",
        "GUIDED",
        "--target",
        *(repr(float(v)) for v in (n, e, d, math.degrees(yaw))),
        "--zenoh-listen",
        zenoh,
        *logs,
        *vehicle_argv(args),
    ]
    if args.sysid is not None:
        autopilot += ["--sysid", str(args.sysid)]
    commands = {"sim": sim, "autopilot": autopilot}
    if not args.headless:
        commands["web GCS"] = web_gcs_command(args, zenoh)
        autopilot += ["--extra-port", str(WEB_MAVLINK.chosen(args.web_mavlink_port, args.instance))]
    return commands


def web_gcs_command(args: argparse.Namespace, zenoh: str) -> list[str]:
    """The web ground station's command line (`python -m gcs web`)."""
    signing = []
    if args.signing_key_file is not None:
        signing = ["--signing-key-file", str(args.signing_key_file)]
    elif args.signing_passphrase is not None:
        signing = ["--signing-passphrase", args.signing_passphrase]
    return [
        sys.executable,
        "-m",
        "gcs",
        "--instance",
        str(args.instance),
        *signing,
        "web",
        "--port",
        str(WEB_HTTP.chosen(args.web_port, args.instance)),
        "--mavlink-port",
        str(WEB_MAVLINK.chosen(args.web_mavlink_port, args.instance)),
        "--zenoh-connect",
        zenoh,
    ]


def where_to_connect(args: argparse.Namespace, web_token: str) -> str:
    gcs, api = GCS.chosen(args.gcs_port, args.instance), API.chosen(args.api_port, args.instance)
    lines = [
        f"tidehold-sitl: vehicle sysid {instance_sysid(args.instance) if args.sysid is None else args.sysid}",
        f"  QGroundControl, MAVProxy: udp 127.0.0.1:{gcs}   (mavproxy.py --master udpin:127.0.0.1:{gcs})",
        f"  MAVSDK, scripts:          udp 127.0.0.1:{api}   (MAVSDK: add_any_connection('udpin://127.0.0.1:{api}'))",
    ]
    if not args.headless:
        lines.append(
            f"  web ground station:       http://127.0.0.1:{WEB_HTTP.chosen(args.web_port, args.instance)}"
            f"/?token={web_token}"
        )
    return "\n".join(lines)


STARTUP_REQUESTS = {"--arm-on-start": 0, "--mode": 1, "--target": 4}  # flag: how many values follow it


def without_startup_requests(command: list[str]) -> list[str]:
    """The autopilot's command line for a reboot: it starts disarmed and holding, as a rebooted ArduSub."""
    out, skip = [], 0
    for word in command:
        if skip:
            skip -= 1
        elif word in STARTUP_REQUESTS:
            skip = STARTUP_REQUESTS[word]
        else:
            out.append(word)
    return out


def stop(children: dict[str, subprocess.Popen]) -> None:
    """SIGINT to every running child, then wait; kill what does not stop within STOP_TIMEOUT_S."""
    for child in children.values():
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    for name, child in children.items():
        try:
            child.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            print(f"tidehold-sitl: {name} did not stop; killing it", file=sys.stderr)
            child.kill()
            child.wait()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="tidehold-sitl-") as kept:
        # What an autopilot reboot keeps (PREFLIGHT_REBOOT_SHUTDOWN): the user's files, or this session's.
        args.param_file = args.param_file or Path(kept) / "params.parm"
        args.state_dir = args.state_dir or Path(kept) / "state"
        return run(args)


def run(args: argparse.Namespace) -> int:
    relay = None
    try:
        commands = child_commands(args)  # checks the flags before anything starts
        if args.impair_hil is not None:
            impairment = Impairment.parse(args.impair_hil)
            relay = ImpairedRelay(("127.0.0.1", HIL.chosen(args.sim_port, args.instance)), impairment)
            commands = child_commands(args, relay.port)
    except ValueError as error:
        print(f"tidehold-sitl: {error}", file=sys.stderr)
        return 2
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.default_int_handler)
    children: dict[str, subprocess.Popen] = {}
    web_token = new_token()  # handed over in the environment: a command line is world-readable
    env = {**os.environ, TOKEN_ENV: web_token}
    try:
        for name, command in commands.items():
            children[name] = subprocess.Popen(command, env=env)
        print(where_to_connect(args, web_token), file=sys.stderr, flush=True)
        while True:
            pid, status = os.wait()  # until a child ends (or Ctrl-C)
            name = next(n for n, c in children.items() if c.pid == pid)
            code = os.waitstatus_to_exitcode(status)
            children[name].returncode = code
            if name == "autopilot" and code == REBOOT_EXIT_CODE:
                print("tidehold-sitl: autopilot rebooting", file=sys.stderr, flush=True)
                children[name] = subprocess.Popen(without_startup_requests(commands[name]), env=env)
                continue
            if name == "sim" and code == 0 and args.duration is not None:
                return 0
            print(f"tidehold-sitl: {name} exited with code {code}; stopping", file=sys.stderr, flush=True)
            return 1
    except KeyboardInterrupt:
        return 0
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean stop short
        stop(children)
        if relay is not None:
            relay.close()
            print(
                f"tidehold-sitl: impaired HIL relay: {relay.forwarded} forwarded, {relay.dropped} dropped, "
                f"{relay.duplicated} duplicated",
                file=sys.stderr,
            )


if __name__ == "__main__":
    sys.exit(main())
