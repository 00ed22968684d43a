"""Soak benchmark: bluerov2-heavy at 50 Hz in lockstep at full speed in a steady current, for up to 24 h of
sim time (4.32 M steps), the processes' memory and the step rate sampled as it runs (tests/soak_support.py).

    python benchmarks/bench_soak.py [--sim-hours 24]   (with the project installed; hours of wall time)

Prints the step rate over steps 10-30 % and 80-100 % of the run, each process's VmRSS then, the change,
and the hover error at the end and its worst over the last half. Pass: memory growth < 10 MB, no fall in the
step rate beyond the machine's noise, the hover held. tests/test_soak.py is the 10-minute version.
"""

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the test tools

from soak_support import soak


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sim-hours", type=float, default=24.0)
    args = p.parse_args()
    sim_s = args.sim_hours * 3600
    with tempfile.TemporaryDirectory() as log:
        r = soak(Path(log), sim_s, timeout_s=10 * sim_s)
    first, last = r.window(first=True), r.window(first=False)
    print(f"{r.steps:,} steps ({args.sim_hours:g} h of sim time)\n")
    print("| | steps/s | autopilot RSS MB | sim RSS MB |\n|---|---|---|---|")
    for name, (rate, autopilot_kb, sim_kb) in (("steps 10-30 %", first), ("steps 80-100 %", last)):
        print(f"| {name} | {rate:,.0f} | {autopilot_kb / 1024:.1f} | {sim_kb / 1024:.1f} |")
    growth_mb = [(b - a) / 1024 for a, b in zip(first[1:], last[1:], strict=True)]
    print(f"| change | {last[0] / first[0]:.2f}× | {growth_mb[0]:+.1f} | {growth_mb[1]:+.1f} |")
    print(
        f"\nhover error: {r.final_error_m * 1000:.1f} mm at the end, "
        f"{r.max_error_late_m * 1000:.1f} mm worst in the last half"
    )


if __name__ == "__main__":
    main()
