"""`tidehold-autopilot`: the autopilot process: one `AutopilotCore`, its HIL link, its ground links.

Control time is the sim's: one control step per state frame, whatever the wall clock does, so a lockstep run
is deterministic at any speed. See docs/sitl.md.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
import sys
from pathlib import Path

import numpy as np

from autopilot.app import App, Component
from autopilot.bus import open_bus
from autopilot.core import AutopilotCore, Target
from autopilot.gcs_link import options as gcs_options
from autopilot.hil import HilLink
from autopilot.steplog import COLUMNS, StepLog, step_row
from sim.model.vehicle import load_vehicle
from sim.wire.bus import BusError, add_zenoh_arguments
from sim.wire.lockstep_wait import PollBudget
from sim.wire.names import CONTROLLERS, Mode
from sim.wire.ports import HIL, INSTANCE_HELP, instance_sysid, port_refusal, sysid_refusal
from sim.wire.process import main_loop, run_main
from sim.wire.tlog import RecordingSocket, Tlog


class StepRecorder(Component):
    """Writes each control step as a row of `autopilot.steplog.COLUMNS` (the autopilot's view: its measured
    state, its error, its command and the controller's internals), so a SITL run compares line by line with
    `tidehold-experiment`. Steps without a controller step (disarmed, failsafe, MANUAL) are not written.

    J_step is weighted with the controller's own Q and R (a scenario's cost_q_factor is the sim's business).
    """

    def __init__(self, core: AutopilotCore, path: Path):
        self.core = core
        self._log = StepLog(path, COLUMNS)
        self._dt_usec = round(core.settings.dt_s * 1e6)
        self._q_diag = np.array(core.settings.q_diag)

    def after_control_step(self, now_s: float) -> None:
        out = self.core.last_step
        if out is None:
            return
        t_usec = self.core.time_usec
        step = t_usec // self._dt_usec + 1
        r_weight = self.core.settings.r_weight
        self._log.write(step_row(step, t_usec * 1e-6, out, self.core.thrust_n, self._q_diag, r_weight))

    def close(self) -> None:
        self._log.close()


def startup_requests(core: AutopilotCore, mode: Mode | None, arm: bool, target: Target | None):
    """The requests of --mode, --arm-on-start and --target, made on the first state frame (in that order:
    arming in GUIDED holds where the vehicle is, then the target moves the hold). Refusals are printed."""

    def make() -> None:
        results = []
        if mode is not None:
            results.append(core.set_mode(mode))
        if arm:
            results.append(core.arm())
        if target is not None:
            results.append(core.set_target(target))
        for result in results:
            if not result.ok:
                print(f"tidehold-autopilot: {result.reason}", file=sys.stderr, flush=True)

    return make


def target_arg(values: list[str]) -> Target:
    """--target N E D [YAW_DEG]: a hover target in world NED [m], heading in degrees."""
    numbers = [float(v) for v in values]
    if len(numbers) not in (3, 4) or not np.all(np.isfinite(numbers)):
        raise ValueError("--target takes N E D [YAW_DEG], finite numbers")
    yaw_deg = numbers[3] if len(numbers) == 4 else 0.0
    return Target(np.array(numbers[:3]), float(np.radians(yaw_deg)))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="tidehold-autopilot", description=__doc__.split("\n")[0])
    p.add_argument("--vehicle", default="paper-auv", help="vehicle preset (default paper-auv)")
    p.add_argument("--controller", choices=CONTROLLERS, default="coc", help="default coc")
    p.add_argument("--instance", type=int, default=0, help=INSTANCE_HELP)
    p.add_argument("--sysid", type=int, default=None, help="MAVLink system id (default instance + 1)")
    p.add_argument("--sim-host", default="127.0.0.1", help="where the sim listens")
    p.add_argument(
        "--sim-port", type=int, default=None, help=f"the sim's HIL port (default {HIL.default_text})"
    )
    p.add_argument("--hil-port", type=int, default=0, help="our HIL port (default 0: any free port)")
    p.add_argument(
        "--link-timeout",
        type=float,
        default=None,
        help="sim silence that raises the failsafe [s of wall time] (at least 3 frame periods; "
        "default: parameter FS_SIM_TMO_S)",
    )
    p.add_argument("--mode", choices=[m.name for m in Mode], default=None, help="mode to enter on start")
    p.add_argument("--arm-on-start", action="store_true", help="arm on the first state frame")
    p.add_argument(
        "--target",
        nargs="+",
        metavar="N E D [YAW_DEG]",
        default=None,
        help="GUIDED hover target in world NED [m] and heading [deg]",
    )
    p.add_argument(
        "--log",
        type=Path,
        default=None,
        help="directory for steps.csv (one row per control step) and gcs.tlog (the GCS link's traffic)",
    )
    p.add_argument(
        "--no-poll",
        action="store_true",
        help="always block while waiting for the sim, never poll (see docs/sitl.md, Cost of a step)",
    )
    gcs_options.add_arguments(p)
    add_zenoh_arguments(p)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    return run_main("tidehold-autopilot", run, parse_args(argv))


def run(args: argparse.Namespace) -> int:
    sysid = instance_sysid(args.instance) if args.sysid is None else args.sysid
    sim_port = HIL.chosen(args.sim_port, args.instance)
    refusal = (
        sysid_refusal(sysid, args.instance if args.sysid is None else 0)
        or port_refusal("--sim-port", sim_port, args.instance if args.sim_port is None else 0)
        or port_refusal("--hil-port", args.hil_port, zero_ok=True)
    )
    try:
        if refusal:
            raise ValueError(refusal)
        vehicle = gcs_options.with_saved_thrust_limits(load_vehicle(args.vehicle), args.param_file)
        target = None if args.target is None else target_arg(args.target)
        if args.log is not None:
            args.log.mkdir(parents=True, exist_ok=True)
    except FileExistsError as error:
        print(f"tidehold-autopilot: --log {error.filename}: not a directory", file=sys.stderr)
        return 2
    except (ValueError, OSError) as error:
        print(f"tidehold-autopilot: {error}", file=sys.stderr)
        return 2
    core = AutopilotCore(vehicle, args.controller)
    app = App(poll=PollBudget(enabled=not args.no_poll))
    mode = None if args.mode is None else Mode[args.mode]
    try:
        gcs, warnings = gcs_options.gcs_link(core, args, sysid, args.instance)
    except ValueError as error:
        print(f"tidehold-autopilot: {error}", file=sys.stderr)
        return 2
    for warning in warnings:
        print(f"tidehold-autopilot: {warning}", file=sys.stderr)
    link_timeout_s = gcs.params.value("FS_SIM_TMO_S") if args.link_timeout is None else args.link_timeout
    hil = HilLink(
        core,
        (args.sim_host, sim_port),
        app.after_control_step,
        ("127.0.0.1", args.hil_port),
        sysid,
        link_timeout_s,
        startup_requests(core, mode, args.arm_on_start, target),
    )
    gcs.param_hooks["FS_SIM_TMO_S"] = lambda timeout_s: setattr(hil, "link_timeout_s", timeout_s)
    if args.log is not None:
        gcs.sock = RecordingSocket(gcs.sock, Tlog(args.log / "gcs.tlog"))  # before the loop watches it
    app.add(hil)
    app.add(gcs)
    try:
        bus = open_bus(args, core, sysid)
    except BusError as error:
        app.close()
        print(f"tidehold-autopilot: {error}", file=sys.stderr)
        return 2
    if bus is not None:
        bus.refused = lambda: gcs.refused
        app.add(bus)
    if args.log is not None:
        app.add(StepRecorder(core, args.log / "steps.csv"))
    print(
        f"tidehold-autopilot: {vehicle.name}, {args.controller}, sysid {sysid}; "
        f"HIL udp port {hil.address[1]} → sim {args.sim_host}:{sim_port}; GCS link on udp port {gcs.port}",
        file=sys.stderr,
        flush=True,
    )
    try:
        with main_loop():
            app.run(until=lambda: gcs.reboot_requested)
    finally:
        app.close()
        print(
            f"tidehold-autopilot: stopped; {hil.plant_resets} plant resets, "
            f"{hil.resent_answers} answers resent, {hil.stale_frames} stale frames dropped; "
            f"{app.poll.catches} of {app.poll.polls} polls caught the state, "
            f"{app.poll.preempted} lost the core; {hil.timing.summary()}",
            file=sys.stderr,
            flush=True,
        )
    return gcs_options.REBOOT_EXIT_CODE if gcs.reboot_requested else 0


if __name__ == "__main__":
    sys.exit(main())
