"""Benchmark of the SITL: lockstep closed-loop steps per second across two processes, real-time jitter.

    python benchmarks/bench_sitl.py [--realtime-s 60] [--repeats 3]   (with the project installed)

Baseline, measured in the same run: a plain pymavlink ping-pong of the same messages between two processes
(HIL_ACTUATOR_CONTROLS one way, ODOMETRY + HIL_SENSOR back, packed and parsed by pymavlink every time, both
sides blocking), what a straightforward lockstep over this link costs. Every measurement is taken right
after a ping-pong and its ratio to that one, so each ratio sees one load of this shared machine. The closed
loops are the real `tidehold-sim` and `tidehold-autopilot` processes (COC, armed in GUIDED), timed by the sim
from its first answered step, each beside the same work done in one process without sockets (the sim's and
the autopilot's work in sequence: the two processes beat it by overlapping them). They go past the
ping-pong because the per-step messages take `sim.wire`'s direct path and both sides poll instead of
sleeping (docs/sitl.md, "Cost of a step"). The real-time runs pace bluerov2-heavy at 50 Hz; the autopilot
reports its control-period jitter (|period − mean period|) and its CPU share; medians of the runs. Targets:
closed loop ≥ half the ping-pong rate and ≥ 3,000 steps/s; real-time jitter p99 < 2 ms.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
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

from autopilot.core import AutopilotCore, Mode, Target
from autopilot.hil import x12_from_odometry
from sim.__main__ import choose_scenario
from sim.hil import StateFrameEncoder, parse_datagram
from sim.plant import Plant
from sim.wire import ACTUATOR_CONTROLS, HIL_ACTUATOR_CONTROLS, ODOMETRY

ROOT = Path(__file__).resolve().parents[1]
PING_PONG_TRIPS = 5000
CLOSED_LOOPS = (("paper-auv", 1999.0), ("bluerov2-heavy", 60.0))  # vehicle, sim seconds (1999 and 3000 steps)
TARGET_STEPS_PER_S = 3000.0
TARGET_JITTER_P99_MS = 2.0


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


def one_process(vehicle: str, steps: int) -> float:
    """Steps per second of the same work in one process without sockets: the sim's encode and plant step, the
    autopilot's parse, core step and answer, one after the other (the two processes overlap part of it)."""
    scenario, integrator = choose_scenario(vehicle, None, 0)
    plant = Plant(scenario.vehicle, scenario.initial, integrator)
    core = AutopilotCore(scenario.vehicle, "coc-paper")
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


def run_sitl(vehicle: str, duration_s: float, speedup: str) -> tuple[str, str]:
    """Sim and autopilot (COC, armed in GUIDED at the scenario's target) until the sim ends; their stderr."""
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
            "--arm-on-start",
            "--mode",
            "GUIDED",
            "--target",
            *target,
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, sim_err = sim.communicate(timeout=duration_s * 10 + 300)
    autopilot.send_signal(subprocess.signal.SIGINT)
    _, autopilot_err = autopilot.communicate(timeout=30)
    return sim_err, autopilot_err


def closed_loop(vehicle: str, duration_s: float) -> float:
    """Lockstep steps per second of the two processes, as the sim counts them from its first answer."""
    return number(r"\((\d+) steps/s\)", run_sitl(vehicle, duration_s, "max")[0])


def paired(measure, repeats: int, floors: list[float]) -> tuple[float, float]:
    """Median rate of `measure()` and median of its ratios to a ping-pong run just before each, whose rates
    are added to `floors`. Pairs see the same load: on this shared machine it changes minute by minute."""
    pairs = [(ping_pong(PING_PONG_TRIPS), measure()) for _ in range(repeats)]
    floors += [floor for floor, _ in pairs]
    return statistics.median(r for _, r in pairs), statistics.median(r / floor for floor, r in pairs)


def number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    if match is None:
        raise RuntimeError(f"{pattern!r} not in the process output:\n{text}")
    return float(match.group(1))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--realtime-s", type=float, default=60.0, help="sim seconds of the real-time run (default 60)"
    )
    p.add_argument("--repeats", type=int, default=3, help="repetitions of each throughput measurement")
    p.add_argument("--pong", nargs=2, type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.pong:
        pong(*args.pong)
        return
    print(
        f"# SITL benchmark ({platform.python_implementation()} {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, medians of {args.repeats})\n"
    )
    rows, floors = [], []
    for vehicle, duration_s in CLOSED_LOOPS:
        rate, ratio = paired(functools.partial(closed_loop, vehicle, duration_s), args.repeats, floors)
        ok = ratio >= 0.5 and rate >= TARGET_STEPS_PER_S
        rows.append(
            f"| closed loop {vehicle}, coc-paper | {rate:,.0f} | {ratio:.2f} | "
            f"≥ 0.5 and ≥ {TARGET_STEPS_PER_S:,.0f}: {'met' if ok else 'missed'} |"
        )
        steps = round(duration_s * choose_scenario(vehicle, None, 0)[0].vehicle.control_rate_hz)
        rate, ratio = paired(functools.partial(one_process, vehicle, steps), args.repeats, floors)
        rows.append(
            f"| same work in one process, no link ({vehicle}) | {rate:,.0f} | {ratio:.2f} | for comparison |"
        )
    print("| lockstep, two processes | steps/s | ratio to ping-pong | target |")
    print("|---|---:|---:|---|")
    print(f"| pymavlink ping-pong (baseline) | {statistics.median(floors):,.0f} | 1.00 | |")
    print("\n".join(rows))
    runs = [run_sitl("bluerov2-heavy", args.realtime_s, "1")[1] for _ in range(args.repeats)]
    period, p50, p99, cpu = (
        statistics.median(number(pattern, err) for err in runs)
        for pattern in (
            r"control period mean ([\d.]+) ms",
            r"jitter p50 ([\d.]+) ms",
            r"p99 ([\d.]+) ms",
            r"\(([\d.]+) %\)",
        )
    )
    print(f"\n| real time, bluerov2-heavy 50 Hz, {args.realtime_s:g} s | value | target |")
    print("|---|---:|---|")
    print(f"| control period mean | {period:.3f} ms | 20 ms |")
    print(f"| jitter p50 | {p50:.3f} ms | |")
    print(
        f"| jitter p99 | {p99:.3f} ms | < {TARGET_JITTER_P99_MS:g} ms: "
        f"{'met' if p99 < TARGET_JITTER_P99_MS else 'missed'} |"
    )
    print(f"| autopilot CPU share | {cpu:.1f} % | |")


if __name__ == "__main__":
    main()
