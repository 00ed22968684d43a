"""Benchmark of the SITL: lockstep closed-loop steps per second across two processes, idle and beside busy
processes, and real-time jitter.

    python benchmarks/bench_sitl.py [--realtime-s 60] [--repeats 3] [--loads 0,1,2]   (project installed)

Baseline, measured in the same run: a plain pymavlink ping-pong of the same messages between two processes
(HIL_ACTUATOR_CONTROLS one way, ODOMETRY + HIL_SENSOR back, packed and parsed by pymavlink every time, both
sides blocking), what a straightforward lockstep over this link costs. Every measurement is taken right after
a ping-pong and its ratio to that one, so each ratio sees one load of this shared machine. The closed loops
are the real `tidehold-sim` and `tidehold-autopilot` processes (LQR, for which the targets are set, armed in
GUIDED; idle also with the default controller, coc, whose step costs several LQR steps), timed by the sim from
its first answered step, idle beside the same work done in one process without sockets (the sim's and the
autopilot's work in sequence: the two processes beat it by overlapping them). They can beat the ping-pong
because the per-step messages take `sim.wire.fastpath`'s direct path and both sides poll while polling pays
(`sim.wire.lockstep_wait`, docs/sitl.md, "Cost of a step"). Each row is measured idle and beside one and two
busy processes (`python -c 'while 1: pass'`, started and stopped here), and beside two also with polling off
(`--no-poll` on both sides: the blocking-only lockstep). Each closed-loop row says how many polls its runs
made, both sides together (none: it was the blocking-only loop). The real-time runs pace bluerov2-heavy at
50 Hz, idle and beside one busy process; the autopilot reports its control-period jitter (|period − mean
period|) and its CPU share; medians of the runs. Targets: closed loop ≥ 1.0× the ping-pong idle, ≥ 0.6×
beside one busy process, ≥ 0.4× and not below the blocking-only loop beside two; real-time jitter p99 < 2 ms
and autopilot CPU share ≤ 10 % beside one busy process.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
import contextlib
import functools
import platform
import re
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import AutopilotCore, Target
from autopilot.hil import x12_from_odometry
from sim.__main__ import choose_scenario
from sim.hil import StateFrameEncoder
from sim.plant import Plant
from sim.wire.datagram import parse_datagram
from sim.wire.fastpath import ACTUATOR_CONTROLS, HIL_ACTUATOR_CONTROLS, ODOMETRY
from sim.wire.names import Mode

ROOT = Path(__file__).resolve().parents[1]
PING_PONG_TRIPS = 5000
CLOSED_LOOPS = (("paper-auv", 1999.0), ("bluerov2-heavy", 60.0))  # vehicle, sim seconds (1999 and 3000 steps)
CONTROLLER = "lqr"  # of the targets' rows; the default controller gets an idle row for comparison
DEFAULT_CONTROLLER = "coc"
BUSY_PROGRAM = "while 1: pass"
TARGET_RATIO = {0: 1.0, 1: 0.6, 2: 0.4}  # closed loop / ping-pong, by busy processes in the background
TARGET_JITTER_P99_MS = 2.0
TARGET_CPU_SHARE_PERCENT = 10.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pong(port: int, peer_port: int) -> None:
    """The autopilot's half of the ping-pong: parse each state datagram, answer HIL_ACTUATOR_CONTROLS."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    mav = mavlink.MAVLink(None, 1, 1)
    mav.robust_parsing = True
    answer = mavlink.MAVLink_hil_actuator_controls_message(0, [0.0] * 16, 0, 1)
    sock.sendto(b"hello", ("127.0.0.1", peer_port))
    while True:
        data, addr = sock.recvfrom(2048)
        messages = parse_datagram(mav, data)
        if not messages:
            return
        answer.time_usec = messages[0].time_usec
        sock.sendto(answer.pack(mav), addr)


def ping_pong(trips: int) -> float:
    """Round trips per second of the sim's half: pack ODOMETRY + HIL_SENSOR, send, wait, parse the answer."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = free_udp_port()
    child = subprocess.Popen(
        [sys.executable, __file__, "--pong", str(port), str(sock.getsockname()[1])], cwd=ROOT
    )
    sock.recvfrom(64)  # the pong side is up
    mav = mavlink.MAVLink(None, 1, 200)
    mav.robust_parsing = True
    odometry = mavlink.MAVLink_odometry_message(
        0,
        1,
        12,
        1.0,
        2.0,
        3.0,
        [1.0, 0, 0, 0],
        0.1,
        0.2,
        0.3,
        0.01,
        0.02,
        0.03,
        [float("nan")] + [0.0] * 20,
        [float("nan")] + [0.0] * 20,
    )
    sensor = mavlink.MAVLink_hil_sensor_message(
        0, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 1100.0, 0, -10.0, 15.0, 0x1A3F
    )
    start = time.perf_counter()
    for k in range(trips):
        odometry.time_usec = sensor.time_usec = k
        sock.sendto(odometry.pack(mav) + sensor.pack(mav), ("127.0.0.1", port))
        parse_datagram(mav, sock.recvfrom(2048)[0])
    rate = trips / (time.perf_counter() - start)
    sock.sendto(b"stop", ("127.0.0.1", port))
    child.wait(10)
    sock.close()
    return rate


def one_process(vehicle: str, steps: int, controller: str = CONTROLLER) -> float:
    """Steps per second of the same work in one process without sockets: the sim's encode and plant step, the
    autopilot's parse, core step and answer, one after the other (the two processes overlap part of it)."""
    scenario, integrator = choose_scenario(vehicle, None, 0)
    plant = Plant(scenario.vehicle, scenario.initial, integrator)
    core = AutopilotCore(scenario.vehicle, controller)
    encoder = StateFrameEncoder(1, scenario.vehicle.gravity_m_s2)
    autopilot_mav = mavlink.MAVLink(None, 1, 1)
    answer = HIL_ACTUATOR_CONTROLS.values_of(
        mavlink.MAVLink_hil_actuator_controls_message(0, [0.0] * 16, 0, 1)
    )
    dt_usec = round(scenario.dt_s * 1e6)
    rating_n = scenario.vehicle.thrusters.rating_n
    thrusters = slice(ACTUATOR_CONTROLS.start, ACTUATOR_CONTROLS.start + len(rating_n))
    start = time.perf_counter()
    for k in range(steps):
        state = plant.state
        x12 = x12_from_odometry(ODOMETRY.unpack(encoder.odometry(k * dt_usec, state)))
        encoder.sensor(k * dt_usec, state, plant.specific_force_body())
        thrust_n = core.control_step(k * dt_usec, x12)
        if k == 0:
            core.set_mode(Mode.GUIDED)
            core.arm()
            core.set_target(Target(scenario.target_pose[:3], 0.0))
            thrust_n = core.control_step(0, x12)
        answer[thrusters] = (thrust_n / rating_n).tolist()
        frame = HIL_ACTUATOR_CONTROLS.unpack(HIL_ACTUATOR_CONTROLS.pack(autopilot_mav, answer))
        plant.step(rating_n * frame[thrusters], scenario.dt_s, scenario.environment(k + 1, state.t_s))
    return steps / (time.perf_counter() - start)


@contextlib.contextmanager
def busy_processes(count: int):
    """`count` processes spinning a core each for as long as the block runs."""
    busy = [subprocess.Popen([sys.executable, "-c", BUSY_PROGRAM]) for _ in range(count)]
    try:
        yield
    finally:
        for process in busy:
            process.kill()
            process.wait()


def run_sitl(
    vehicle: str, duration_s: float, speedup: str, poll: bool = True, controller: str = CONTROLLER
) -> tuple[str, str]:
    """Sim and autopilot (`controller`, armed in GUIDED at the scenario's target) until the sim ends; their
    stderr. poll False: both with `--no-poll`."""
    no_poll = [] if poll else ["--no-poll"]
    sim_port = free_udp_port()
    target = ["50", "50", "100"] if vehicle == "paper-auv" else ["0", "0", "10"]
    sim = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim",
            "--vehicle",
            vehicle,
            "--port",
            str(sim_port),
            "--speedup",
            speedup,
            "--duration",
            str(duration_s),
            *no_poll,
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    autopilot = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "autopilot",
            "--vehicle",
            vehicle,
            "--sim-port",
            str(sim_port),
            "--gcs-port",
            str(free_udp_port()),
            "--api-port",
            str(free_udp_port()),
            "--controller",
            controller,
            "--arm-on-start",
            "--mode",
            "GUIDED",
            "--target",
            *target,
            *no_poll,
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, sim_err = sim.communicate(timeout=duration_s * 10 + 300)
    autopilot.send_signal(subprocess.signal.SIGINT)
    _, autopilot_err = autopilot.communicate(timeout=30)
    return sim_err, autopilot_err


def closed_loop(
    vehicle: str,
    duration_s: float,
    poll: bool = True,
    controller: str = CONTROLLER,
    polls: list[int] | None = None,
) -> float:
    """Lockstep steps per second of the two processes, as the sim counts them from its first answer; the
    polls both sides made (their exit lines) are appended to `polls`."""
    sim_err, autopilot_err = run_sitl(vehicle, duration_s, "max", poll, controller)
    if polls is not None:
        made = r"of (\d+) polls caught"
        polls.append(int(number(made, sim_err) + number(made, autopilot_err)))
    return number(r"\((\d+) steps/s\)", sim_err)


def paired(measures: list, repeats: int, floors: list[float]) -> list[tuple[float, float]]:
    """For each of `measures`: the median rate of `measure()` and the median of its ratios to a ping-pong run
    just before each, whose rates are added to `floors`. Pairs see the same load: on this shared machine it
    changes minute by minute. Several measures take turns, in alternating order, so that a drift of the load
    over the runs reaches them alike."""
    pairs = [[] for _ in measures]
    for i in range(repeats):
        turns = list(enumerate(measures))
        for k, measure in turns if i % 2 == 0 else reversed(turns):
            pairs[k].append((ping_pong(PING_PONG_TRIPS), measure()))
    floors += [floor for runs in pairs for floor, _ in runs]
    return [
        (statistics.median(r for _, r in runs), statistics.median(r / floor for floor, r in runs))
        for runs in pairs
    ]


def number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    if match is None:
        raise RuntimeError(f"{pattern!r} not in the process output:\n{text}")
    return float(match.group(1))


def throughput_rows(busy: int, repeats: int) -> list[str]:
    """The closed-loop rows beside `busy` busy processes (idle: and the one-process comparison)."""
    condition = "idle" if busy == 0 else f"{busy} busy"
    rows, floors = [], []
    for vehicle, duration_s in CLOSED_LOOPS:
        polls = []
        measures = [functools.partial(closed_loop, vehicle, duration_s, polls=polls)]
        if busy == 2:  # the blocking-only loop in turns with it, under the same load
            measures.append(functools.partial(closed_loop, vehicle, duration_s, False))
        (rate, ratio), *blocking = paired(measures, repeats, floors)
        target = TARGET_RATIO[busy]
        ok = ratio >= target
        verdict = f"≥ {target:g}"
        if blocking:
            ((blocking_rate, blocking_ratio),) = blocking
            ok = ok and ratio >= blocking_ratio
            verdict += f" and ≥ blocking-only ({blocking_ratio:.2f})"
        rows.append(
            f"| {condition} | closed loop {vehicle}, {CONTROLLER} (polls a run, both sides: "
            f"{statistics.median(polls):,.0f}) | {rate:,.0f} | {ratio:.2f} | {verdict}: "
            f"{'met' if ok else 'missed'} |"
        )
        if blocking:
            rows.append(
                f"| {condition} | closed loop {vehicle}, blocking only (--no-poll) | {blocking_rate:,.0f} | "
                f"{blocking_ratio:.2f} | for comparison |"
            )
        if busy == 0:
            steps = round(duration_s * choose_scenario(vehicle, None, 0)[0].vehicle.control_rate_hz)
            ((rate, ratio),) = paired([functools.partial(one_process, vehicle, steps)], repeats, floors)
            rows.append(
                f"| {condition} | same work in one process, no link ({vehicle}, {CONTROLLER}) | "
                f"{rate:,.0f} | {ratio:.2f} | for comparison |"
            )
            default = functools.partial(closed_loop, vehicle, duration_s, controller=DEFAULT_CONTROLLER)
            ((rate, ratio),) = paired([default], repeats, floors)
            rows.append(
                f"| {condition} | closed loop {vehicle}, {DEFAULT_CONTROLLER} (the default) | {rate:,.0f} | "
                f"{ratio:.2f} | for comparison |"
            )
    return [
        f"| {condition} | pymavlink ping-pong (baseline) | {statistics.median(floors):,.0f} | 1.00 | |",
        *rows,
    ]


def realtime_rows(busy: int, duration_s: float, repeats: int) -> list[str]:
    """The real-time rows (bluerov2-heavy at 50 Hz) beside `busy` busy processes."""
    runs = [run_sitl("bluerov2-heavy", duration_s, "1")[1] for _ in range(repeats)]
    period, p50, p99, cpu = (
        statistics.median(number(pattern, err) for err in runs)
        for pattern in (
            r"control period mean ([\d.]+) ms",
            r"jitter p50 ([\d.]+) ms",
            r"p99 ([\d.]+) ms",
            r"\(([\d.]+) %\)",
        )
    )
    condition = "idle" if busy == 0 else f"{busy} busy"
    jitter_ok = "met" if p99 < TARGET_JITTER_P99_MS else "missed"
    cpu_ok = "met" if cpu <= TARGET_CPU_SHARE_PERCENT else "missed"
    return [
        f"| {condition} | control period mean | {period:.3f} ms | 20 ms |",
        f"| {condition} | jitter p50 | {p50:.3f} ms | |",
        f"| {condition} | jitter p99 | {p99:.3f} ms | < {TARGET_JITTER_P99_MS:g} ms: {jitter_ok} |",
        f"| {condition} | autopilot CPU share | {cpu:.1f} % | ≤ {TARGET_CPU_SHARE_PERCENT:g} %: {cpu_ok} |",
    ]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--realtime-s", type=float, default=60.0, help="sim seconds of each real-time run (default 60)"
    )
    p.add_argument("--repeats", type=int, default=3, help="repetitions of each measurement")
    p.add_argument(
        "--loads",
        default="0,1,2",
        help="numbers of busy background processes to measure beside (default 0,1,2)",
    )
    p.add_argument("--pong", nargs=2, type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.pong:
        pong(*args.pong)
        return
    loads = [int(n) for n in args.loads.split(",")]
    if not set(loads) <= set(TARGET_RATIO):
        p.error(f"--loads: each of {sorted(TARGET_RATIO)}")
    print(
        f"# SITL benchmark ({platform.python_implementation()} {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, medians of {args.repeats})\n"
    )
    rows = []
    for busy in loads:
        with busy_processes(busy):
            rows += throughput_rows(busy, args.repeats)
    print("| background | lockstep, two processes | steps/s | ratio to ping-pong | target |")
    print("|---|---|---:|---:|---|")
    print("\n".join(rows))
    rows = []
    for busy in [n for n in loads if n < 2]:
        with busy_processes(busy):
            rows += realtime_rows(busy, args.realtime_s, args.repeats)
    print(f"\n| background | real time, bluerov2-heavy 50 Hz, {args.realtime_s:g} s | value | target |")
    print("|---|---|---:|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
