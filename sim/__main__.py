"""`tidehold-sim`: the plant process. One vehicle, one scenario, in lockstep with the autopilot (HIL link).

Every step k the sim sends the state at t_k = k·dt (`sim.hil`), waits for the autopilot's actuator frame
stamped t_k, and integrates the plant over dt under those thruster commands (zero when the frame says
disarmed) and the scenario's environment of iteration n = k + 1, exactly as `sim.experiment.run` does in one
process. `--speedup` paces the steps to a multiple of real time; in every mode the sim waits for each answer,
so a slow or silent autopilot slows or pauses simulated time rather than skipping control steps. See
docs/sitl.md.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from autopilot.steplog import THRUST_COLUMNS, StepLog
from sim.hil import SimLink, StateFrameEncoder
from sim.model.sensor_noise import SensorNoise
from sim.model.x12 import ETA, NU
from sim.plant import INTEGRATORS, Plant, PlantState
from sim.scenario import HOVER_KINDS, PAPER_KINDS, Scenario, hover_scenario, paper_scenario
from sim.truth import TruthPublisher
from sim.wire.bus import BusError, add_zenoh_arguments, endpoints_from_args
from sim.wire.lockstep_wait import PollBudget
from sim.wire.ports import HIL, INSTANCE_HELP, instance_sysid, is_loopback, port_refusal
from sim.wire.process import main_loop, run_main

STATE_COLUMNS = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]  # the true x12
TRUTH_COLUMNS = ["step", "t", *STATE_COLUMNS, *THRUST_COLUMNS, "c_n", "c_e", "c_d", "armed"]


def choose_scenario(vehicle: str, name: str | None, seed: int) -> tuple[Scenario, str]:
    """The scenario and integrator `tidehold-sim` runs.

    A paper kind (`PAPER_KINDS`, the default on paper-auv: current) flies the paper's experiment; a hover kind
    (`HOVER_KINDS`, the default elsewhere: hover-current) the hover scenario. paper-auv integrates with the
    paper integrator, so the SITL reproduces `tidehold-experiment`; other vehicles with the nonlinear one at
    their control rate.
    """
    if name is not None and name not in PAPER_KINDS + HOVER_KINDS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(PAPER_KINDS + HOVER_KINDS)}")
    if name in PAPER_KINDS or (name is None and vehicle == "paper-auv"):
        scenario = paper_scenario(name or "current", seed, vehicle=vehicle)
    else:
        scenario = hover_scenario(vehicle, name or "hover-current", seed)
    return scenario, "paper" if scenario.vehicle.name == "paper-auv" else "nonlinear"


SENSOR_NOISE_CHOICES = ("off", "preset")


def non_negative_int(text: str) -> int:
    """An integer ≥ 0 (seeds)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer ≥ 0")
    return value


def positive(text: str) -> float:
    """A finite number > 0 (durations, timeouts)."""
    value = float(text)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number > 0")
    return value


def depth_failure_usec(text: str | None) -> int | None:
    """`--depth-sensor-fails-at` as sim time [µs] (None: never); ValueError naming the flag when it is not a
    finite number > 0 of seconds."""
    if text is None:
        return None
    try:
        return round(positive(text) * 1e6)
    except (ValueError, argparse.ArgumentTypeError):
        raise ValueError(f"--depth-sensor-fails-at {text!r}: not a finite number > 0 [s]") from None


def speedup(text: str) -> float | None:
    """`--speedup`: a positive factor, or "max" (None: no pacing)."""
    if text == "max":
        return None
    try:
        return positive(text)
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"speed-up must be a number > 0 or 'max', not {text!r}") from None


class Pacer:
    """Holds step k until k·period of wall time have passed since the first step (period None: no pacing).

    A step more than one period late (a slow or paused autopilot) restarts the schedule from now instead of
    rushing the missed steps through.
    """

    def __init__(self, period_wall_s: float | None):
        self.period_wall_s = period_wall_s
        self._anchor_s: float | None = None

    def wait(self, k: int) -> None:
        if self.period_wall_s is None:
            return
        now = time.monotonic()
        if self._anchor_s is None or now - (self._anchor_s + k * self.period_wall_s) > self.period_wall_s:
            self._anchor_s = now - k * self.period_wall_s
        delay = self._anchor_s + k * self.period_wall_s - now
        if delay > 0:
            time.sleep(delay)


class TruthLog:
    """plant.csv: per step, the true state at its start, the thruster commands held over it [N], the current
    [m/s NED] and whether the autopilot said armed. A step observer (see `simulate`)."""

    def __init__(self, path: Path):
        self._log = StepLog(path, TRUTH_COLUMNS)
        self._step = 0

    def __call__(
        self, plant: Plant, env, start: PlantState, thrust_command_n: np.ndarray, armed: bool
    ) -> None:
        self._step += 1
        self._log.write([self._step, start.t_s, *start.x12, *thrust_command_n, *env.current_ned_m_s, armed])

    def close(self) -> None:
        self._log.close()


def simulate(
    scenario: Scenario,
    plant: Plant,
    link: SimLink,
    encoder: StateFrameEncoder,
    pacer: Pacer,
    steps: int | None,
    observers: tuple = (),
    sensors: SensorNoise | None = None,
) -> None:
    """Run `steps` lockstep steps (None: until interrupted); the autopilot gets the true state, or the state
    as `sensors` measure it.

    After each step every observer is called as `observer(plant, env, start, thrust_command_n, armed)`: the
    plant after the step, the environment held over it, the state at its start, the commands applied [N]. They
    run once the next state is on its way, while the autopilot computes, as do HIL_SENSOR and the part of the
    plant step that needs no commands (`Plant.prepare`), so they cost the lockstep little.
    """
    dt_usec = round(scenario.dt_s * 1e6)
    rating_n = scenario.vehicle.thrusters.rating_n
    no_thrust = np.zeros(scenario.vehicle.thrusters.count)
    last_step = None  # (env, start, thrust_n, armed) of the step the observers have not seen yet
    k = 0
    while steps is None or k < steps:
        pacer.wait(k)
        time_usec = k * dt_usec
        start = plant.state
        measured = start if sensors is None else measured_state(start, sensors)
        link.start_frame(encoder.odometry(time_usec, measured))
        if last_step is not None:
            for observer in observers:
                observer(plant, *last_step)
        link.add_to_frame(encoder.sensor(time_usec, measured, plant.specific_force_body()))
        env = scenario.environment(k + 1, start.t_s)
        plant.prepare(scenario.dt_s, env)  # all the step can do without the commands
        frame = link.await_answer(time_usec)
        thrust_n = frame.controls * rating_n if frame.armed else no_thrust
        plant.finish(thrust_n)
        last_step = (env, start, thrust_n, frame.armed)
        k += 1
    if last_step is not None:
        for observer in observers:
            observer(plant, *last_step)


def measured_state(state: PlantState, sensors: SensorNoise) -> PlantState:
    """`state` as the sensors measure it (the accelerometer's specific force stays the plant's)."""
    x12 = sensors.measure(state.x12)
    return PlantState.from_eta(x12[ETA], x12[NU], state.t_s)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="tidehold-sim", description=__doc__.split("\n")[0])
    p.add_argument("--vehicle", default="paper-auv", help="vehicle preset (default paper-auv)")
    p.add_argument(
        "--scenario",
        default=None,
        help=f"one of {', '.join(PAPER_KINDS + HOVER_KINDS)} (default: current on paper-auv, "
        "hover-current on other vehicles)",
    )
    p.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the disturbances and sensor noise"
    )
    p.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        default=None,
        help="default: paper for paper scenarios, nonlinear otherwise",
    )
    p.add_argument("--speedup", type=speedup, default=1.0, help="multiple of real time, or 'max' (default 1)")
    p.add_argument(
        "--duration", type=positive, default=None, help="sim seconds to run, then exit 0 (default: forever)"
    )
    p.add_argument("--instance", type=int, default=0, help=INSTANCE_HELP)
    p.add_argument("--host", default="127.0.0.1", help="address to listen on for the autopilot")
    p.add_argument(
        "--port", type=int, default=None, help=f"HIL UDP port (default {HIL.default_text}; 0: any)"
    )
    p.add_argument(
        "--resend-ms", type=positive, default=20.0, help="resend an unanswered state after this [ms]"
    )
    p.add_argument(
        "--no-poll",
        action="store_true",
        help="always block while waiting for the autopilot, never poll (see docs/sitl.md, Cost of a step)",
    )
    p.add_argument(
        "--sensor-noise",
        choices=SENSOR_NOISE_CHOICES,
        default="off",
        help="off: the autopilot gets the true state; preset: as measured with the vehicle preset's "
        "[sensor_noise] (default off)",
    )
    p.add_argument(
        "--depth-sensor-fails-at",
        default=None,
        metavar="SECONDS",
        help="the depth sensor fails at this sim time: no pressure in HIL_SENSOR, ODOMETRY z NaN "
        "(default: never)",
    )
    p.add_argument(
        "--log", type=Path, default=None, help="directory for plant.csv, the ground truth per step"
    )
    add_zenoh_arguments(p)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    return run_main("tidehold-sim", run, parse_args(argv))


def run(args: argparse.Namespace) -> int:
    try:
        scenario, integrator = choose_scenario(args.vehicle, args.scenario, args.seed)
        fails_usec = depth_failure_usec(args.depth_sensor_fails_at)
    except ValueError as error:
        print(f"tidehold-sim: {error}", file=sys.stderr)
        return 2
    integrator = args.integrator or integrator
    port = HIL.chosen(args.port, args.instance)
    refusal = port_refusal("--port", port, args.instance if args.port is None else 0, zero_ok=True)
    if refusal:
        print(f"tidehold-sim: {refusal}", file=sys.stderr)
        return 2
    if args.log is not None:
        try:
            args.log.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            print(f"tidehold-sim: --log {args.log}: not a directory ({error.strerror})", file=sys.stderr)
            return 2
    spec = scenario.vehicle.sensor_noise
    sensors = None  # the truth, bit for bit (a preset without noise too)
    if args.sensor_noise == "preset" and not spec.is_zero:
        sensors = SensorNoise(spec, scenario.dt_s, args.seed)
    try:
        truth = TruthPublisher(
            endpoints_from_args(args, "sim", args.instance), instance_sysid(args.instance), scenario.vehicle
        )
    except BusError as error:
        print(f"tidehold-sim: {error}", file=sys.stderr)
        return 2
    pacer = Pacer(None if args.speedup is None else scenario.dt_s / args.speedup)
    link = SimLink(
        args.host,
        port,
        scenario.vehicle.thrusters.count,
        args.resend_ms / 1000,
        PollBudget(enabled=not args.no_poll),
    )
    encoder = StateFrameEncoder(instance_sysid(args.instance), scenario.vehicle.gravity_m_s2, fails_usec)
    plant = Plant(scenario.vehicle, scenario.initial, integrator)
    steps = None if args.duration is None else round(args.duration / scenario.dt_s)
    observers = [truth]
    if args.log is not None:
        observers.append(TruthLog(args.log / "plant.csv"))
    host, bound_port = link.address
    if not is_loopback(host):
        print(
            f"tidehold-sim: WARNING: the HIL link (udp {host}:{bound_port}) is open beyond this machine: "
            "anyone who reaches it can say hello as the autopilot once it falls silent",
            file=sys.stderr,
        )
    pace = "max" if args.speedup is None else f"{args.speedup:g}×"
    print(
        f"tidehold-sim: {scenario.vehicle.name}, {scenario.name} ({integrator}), "
        f"HIL on udp {host}:{bound_port}, speed-up {pace}",
        file=sys.stderr,
        flush=True,
    )
    try:
        with main_loop():
            simulate(scenario, plant, link, encoder, pacer, steps, tuple(observers), sensors)
    finally:
        link.close()
        for observer in observers:
            observer.close()
        c = link.counters
        rate = ""
        if c.answered > 1:
            rate = f" ({(c.answered - 1) / (time.monotonic() - c.first_answer_s):.0f} steps/s)"
        print(
            f"tidehold-sim: stopped at t = {plant.state.t_s:g} s after {c.answered} steps{rate}; "
            f"{c.resent} states resent, {c.duplicate} duplicate, {c.stale} stale and {c.invalid} invalid "
            f"answers dropped; {link.poll.catches} of {link.poll.polls} polls caught the answer, "
            f"{link.poll.preempted} lost the core",
            file=sys.stderr,
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
