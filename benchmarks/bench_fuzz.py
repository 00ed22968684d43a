"""Long fuzz run of the SITL: at least 100,000 hostile datagrams (tests/fuzz_support.py) at every UDP port the
processes open, the vehicle's state read back over MAVLink after each burst.

    python benchmarks/bench_fuzz.py [--datagrams 120000] [--burst 3000] [--seed 1]   (project installed)

Prints, per port, the datagrams sent, and for the run the bursts whose snapshot (arming, mode, target, watched
parameters, mission count) differed from the first one (must be 0), the processes still running, and the
rate. The short version is tests/test_fuzz.py.
"""

import argparse
import random
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the test tools

from fuzz_support import autopilot_hil_port, blast, hostile_datagrams, snapshot
from gcs_support import Client, Sitl


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--datagrams", type=int, default=120_000)
    p.add_argument("--burst", type=int, default=3000)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    with Sitl(autopilot_args=("--controller", "lqr", "--arm-on-start")) as sitl:
        c = Client(sitl.gcs_port)
        c.wait("LOCAL_POSITION_NED", timeout_s=30)
        before = snapshot(c)
        ports = {
            "autopilot GCS link": next(iter(c.conn.clients)),
            "autopilot HIL": ("127.0.0.1", autopilot_hil_port(sitl)),
            "sim HIL": ("127.0.0.1", sitl.sim_port),
        }
        sent = dict.fromkeys(ports, 0)
        changed = bursts = 0
        datagrams = hostile_datagrams(random.Random(args.seed), c.sysid)
        start = time.monotonic()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while sum(sent.values()) < args.datagrams:
                for name, address in ports.items():
                    n = args.burst // len(ports)
                    blast(s, address, datagrams, n)
                    sent[name] += n
                bursts += 1
                changed += snapshot(c) != before
        elapsed = time.monotonic() - start
        alive = sitl.autopilot.poll() is None and sitl.sim.poll() is None
        c.close()
    print("| port | hostile datagrams |\n|---|---|")
    for name, n in sent.items():
        print(f"| {name} | {n:,} |")
    print("\n| bursts | snapshots changed | processes alive | datagrams/s (with snapshots) |")
    print("|---|---|---|---|")
    print(f"| {bursts} | {changed} | {'yes' if alive else 'NO'} | {sum(sent.values()) / elapsed:,.0f} |")


if __name__ == "__main__":
    main()
