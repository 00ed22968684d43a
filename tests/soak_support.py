"""A soak run for tests/test_soak.py (10 minutes of sim time) and benchmarks/bench_soak.py (up to 24 h): the
bluerov2-heavy holding its hover in a steady current at 50 Hz in lockstep at full speed, the processes' memory
(VmRSS) and the step rate sampled as it goes, the hover read from the sim's log at the end."""

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from sitl_support import (
    autopilot_args,
    free_tcp_port,
    free_udp_port,
    read_csv,
    sim_args,
    start,
    stop_all,
)

from sim.scenario import HOVER_TARGET

__all__ = ["SoakResult", "soak"]

SAMPLE_S = 0.05  # how often the memory and the step count are read (a sampling period, not a synchronisation)


@dataclass
class SoakResult:
    steps: int
    samples: list = field(default_factory=list)  # (wall s, steps so far, autopilot RSS kB, sim RSS kB)
    final_error_m: float = math.nan  # distance from the target at the end
    max_error_late_m: float = math.nan  # largest distance over the last half

    def window(self, first: bool) -> tuple[float, int, int]:
        """(steps/s, autopilot RSS kB, sim RSS kB) over steps 10-30 % (warm: start-up's imports are done) or
        80-100 % of the run; the memory at the window's start or end."""
        low, high = (0.1, 0.3) if first else (0.8, 1.0)
        part = [x for x in self.samples if low * self.steps <= x[1] <= high * self.steps]
        assert len(part) >= 2, "too few samples: a longer run, or a faster machine's sampling"
        (t0, s0, a0, m0), (t1, s1, a1, m1) = part[0], part[-1]
        return (s1 - s0) / (t1 - t0), *((a0, m0) if first else (a1, m1))


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


class RowCounter:
    """The data rows of a CSV file a process is writing, counted from the bytes added since the last look
    (reading the whole file at each sample would cost O(rows²) over a 4.3 M-row run)."""

    def __init__(self, path: Path):
        self.path = path
        self._file = None
        self._newlines = 0

    def rows(self) -> int:
        if self._file is None:
            try:
                self._file = self.path.open("rb")
            except FileNotFoundError:
                return 0
        while chunk := self._file.read(1 << 20):
            self._newlines += chunk.count(b"\n")
        return max(self._newlines - 1, 0)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def soak(log: Path, sim_s: float, timeout_s: float) -> SoakResult:
    """Run `sim_s` of sim time; the samples and the hover. Writes plant.csv and steps.csv into `log`."""
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    vehicle = ("--vehicle", "bluerov2-heavy")
    scenario = ("--scenario", "hover-current", "--duration", str(sim_s))
    sim = start("sim", *sim_args(sim_port, log, zenoh_port, *vehicle, *scenario))
    hover = (HOVER_TARGET[:3], zenoh_port, *vehicle, "--controller", "lqr")
    autopilot = start("autopilot", *autopilot_args(sim_port, log, *hover))
    steps = round(sim_s * 50)
    result = SoakResult(steps)
    deadline = time.monotonic() + timeout_s
    plant_rows = RowCounter(log / "plant.csv")
    try:
        while sim.poll() is None and time.monotonic() < deadline:
            result.samples.append(
                (time.monotonic(), plant_rows.rows(), rss_kb(autopilot.pid), rss_kb(sim.pid))
            )
            time.sleep(SAMPLE_S)
    finally:
        plant_rows.close()
        sim_err, autopilot_err = stop_all(sim, autopilot)
    assert sim.returncode == 0, f"{sim_err}\n{autopilot_err}"
    header, truth = read_csv(log / "plant.csv")
    position = truth[:, header.index("x") : header.index("z") + 1]
    error = ((position - HOVER_TARGET[:3]) ** 2).sum(axis=1) ** 0.5
    result.final_error_m = float(error[-1])
    result.max_error_late_m = float(error[len(error) // 2 :].max())
    return result
