"""Benchmark of the ground-station link's share of the autopilot loop.

    python benchmarks/bench_gcs_link.py      (with the project installed, e.g. .venv/bin/python)

`after_control_step` runs after every control step of a lockstep run, so it is the cost that limits the
speed-up; `on_timer` runs every 10 ms of wall time (heartbeat, battery, the failsafes, due streams to two
ground stations, here unreachable UDP ports so nothing waits). A velocity setpoint moves the target in the
core's control step (sim time), not here. Medians and p99 over many
calls on an armed bluerov2-heavy in GUIDED. Targets: after_control_step ≤ 5 µs (a lockstep step is a few
hundred µs), on_timer ≤ 200 µs (2 % of its period).
"""

import statistics
import time

import numpy as np

from autopilot.core import AutopilotCore
from autopilot.gcs_link.link import GcsLink, LinkConfig
from autopilot.params import params_for_core
from sim.model.vehicle import load_vehicle
from sim.wire.names import Mode

CALLS = 20000
TARGET_US = {"after_control_step": 5.0, "on_timer": 200.0}


def timed(call, n: int) -> list[float]:
    samples = []
    for i in range(n):
        t = time.perf_counter()
        call(i)
        samples.append((time.perf_counter() - t) * 1e6)
    return samples


def main() -> None:
    core = AutopilotCore(load_vehicle("bluerov2-heavy"), "lqr")
    params, _ = params_for_core(core)
    link = GcsLink(core, params, LinkConfig(targets=(("127.0.0.1", 9), ("127.0.0.1", 10))), time.monotonic())
    x12 = np.zeros(12)
    x12[2] = 5.0
    core.control_step(0, x12)
    core.set_mode(Mode.GUIDED)
    core.arm()

    def step(i: int) -> None:
        core.time_usec = i * 20000
        link.after_control_step(1.0)

    def tick(i: int) -> None:
        core.time_usec = i * 20000
        link.on_timer(time.monotonic())

    results = {"after_control_step": timed(step, CALLS), "on_timer": timed(tick, CALLS // 10)}
    link.close()
    print(f"{'call':40s} {'median µs':>10s} {'p99 µs':>8s} {'target':>7s}")
    for name, samples in results.items():
        p99 = statistics.quantiles(samples, n=100)[98]
        verdict = "ok" if statistics.median(samples) <= TARGET_US[name] else "SLOW"
        print(f"{name:40s} {statistics.median(samples):10.1f} {p99:8.1f} {TARGET_US[name]:7.0f} {verdict}")


if __name__ == "__main__":
    main()
