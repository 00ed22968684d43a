"""Benchmark of the Zenoh state bus: latency to a subscriber; what subscribers and the web page cost the loop.

    python benchmarks/bench_bus.py [--seconds 20]   (with the project and its test extras installed)

Each case runs the real `tidehold-sim` and `tidehold-autopilot` processes in real time (bluerov2-heavy at
50 Hz, COC, armed in POSITION_HOLD) for --seconds of sim time. The autopilot reports its control-period jitter
(|period − mean period|) and CPU share at exit. Cases: the baseline with nobody listening; three Zenoh
subscribers in other processes (this one, which also times each sample, and two `tidehold-gcs echo`); the
web GCS with nobody looking; the web GCS with a headless Chromium showing its page. Latency is the arrival
time at the subscriber minus the autopilot router's Zenoh timestamp of the put (one host, one clock).
Target: subscribers and the page leave the loop's jitter p99 within 1 ms of the baseline (publishing never
waits for them). On a small machine the browser's software WebGL competes for the CPU with the sim itself.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
import platform
import re
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

from sim.wire.bus import ZenohEndpoints, open_session

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TARGET_EXTRA_JITTER_MS = 1.0
CLOCK_TICKS_S = os.sysconf("SC_CLK_TCK")


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def python(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, **kwargs)


def cpu_s(pid: int) -> float:
    """User + system CPU time of process `pid` so far [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_S


def number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    if match is None:
        raise RuntimeError(f"{pattern!r} not in the process output:\n{text}")
    return float(match.group(1))


class Sitl:
    """An autopilot (listening for Zenoh on a free port) and, once `run` is called, the sim for `seconds`."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
        self.gcs_port, self._sim_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
        self.autopilot = python(
            "autopilot",
            "--vehicle",
            "bluerov2-heavy",
            "--sim-port",
            str(self._sim_port),
            "--gcs-port",
            str(self.gcs_port),
            "--api-port",
            str(free_port(socket.SOCK_DGRAM)),
            "--arm-on-start",
            "--mode",
            "POSITION_HOLD",
            "--zenoh-listen",
            self.endpoint,
            stderr=subprocess.PIPE,
            text=True,
        )

    def run(self) -> dict[str, float]:
        """Run the sim to its end; the autopilot's timing summary."""
        sim = python(
            "sim",
            "--vehicle",
            "bluerov2-heavy",
            "--scenario",
            "hover-current",
            "--port",
            str(self._sim_port),
            "--duration",
            str(self.seconds),
            "--zenoh-connect",
            self.endpoint,
            stderr=subprocess.DEVNULL,
        )
        sim.wait(self.seconds * 10 + 120)
        self.autopilot.send_signal(subprocess.signal.SIGINT)
        _, err = self.autopilot.communicate(timeout=60)
        return {
            "period_ms": number(r"control period mean ([\d.]+) ms", err),
            "p50_ms": number(r"jitter p50 ([\d.]+) ms", err),
            "p99_ms": number(r"p99 ([\d.]+) ms", err),
            "steps": number(r"over (\d+) steps", err),
            "cpu_pct": number(r"\(([\d.]+) %\)", err),
        }


def baseline(seconds: float) -> dict[str, float]:
    return Sitl(seconds).run()


def with_subscribers(seconds: float) -> tuple[dict[str, float], np.ndarray]:
    """Three subscribers in other processes than the autopilot; the latencies [s] this one saw."""
    sitl = Sitl(seconds)
    session = open_session(ZenohEndpoints("peer", (), (sitl.endpoint,)))
    latencies: list[float] = []

    def on_sample(sample) -> None:
        if sample.timestamp is not None:
            latencies.append(time.time() - sample.timestamp.get_time().timestamp())

    subscriber = session.declare_subscriber("tidehold/*/autopilot/control", on_sample)
    echoes = [
        python("gcs", "echo", "tidehold/**", "--zenoh-connect", sitl.endpoint, stdout=subprocess.DEVNULL)
        for _ in range(2)
    ]
    try:
        timing = sitl.run()
    finally:
        for echo in echoes:
            echo.terminate()
            echo.wait(30)
        subscriber.undeclare()
        session.close()
    return timing, np.array(latencies)


def with_web_gcs(seconds: float, browser: bool) -> tuple[dict[str, float], float]:
    """The web GCS, with a headless Chromium on its page or nobody looking; its CPU share [%] while the sim
    ran."""
    from playwright.sync_api import sync_playwright  # only this case needs a browser

    sitl = Sitl(seconds)
    http_port = free_port(socket.SOCK_STREAM)
    web = python(
        "gcs",
        "web",
        "--port",
        str(http_port),
        "--mavlink-port",
        str(sitl.gcs_port),
        "--zenoh-connect",
        sitl.endpoint,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{http_port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(url, timeout=2).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)  # polling the server's start, not a synchronisation
        with sync_playwright() as p:
            if browser:
                chromium = p.chromium.launch(
                    executable_path="/usr/bin/chromium", headless=True, args=CHROMIUM_FLAGS
                )
                page = chromium.new_page(viewport={"width": 1400, "height": 800})
                page.goto(url)
                page.get_by_role("button", name="Arm", exact=True).wait_for(timeout=90_000)
            start_cpu, start_s = cpu_s(web.pid), time.monotonic()
            timing = sitl.run()
            web_cpu_pct = 100 * (cpu_s(web.pid) - start_cpu) / (time.monotonic() - start_s)
            if browser:
                chromium.close()
    finally:
        web.terminate()
        web.wait(30)
    return timing, web_cpu_pct


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=20.0, help="sim seconds per case at 50 Hz (default 20)")
    args = p.parse_args()
    print(
        f"# Zenoh state bus benchmark ({platform.python_implementation()} {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, {args.seconds:g} s at 50 Hz per case)\n"
    )
    base = baseline(args.seconds)
    subscribed, latencies = with_subscribers(args.seconds)
    web_alone, web_alone_cpu_pct = with_web_gcs(args.seconds, browser=False)
    web, web_cpu_pct = with_web_gcs(args.seconds, browser=True)
    print(
        "| real-time loop, bluerov2-heavy 50 Hz | steps | period mean | jitter p50 | jitter p99 | p99 ratio "
        "| autopilot CPU | target |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    cases = (
        ("nobody listening (baseline)", base),
        ("3 Zenoh subscribers", subscribed),
        ("web GCS, no browser", web_alone),
        ("web GCS + its page in headless Chromium", web),
    )
    for name, t in cases:
        extra = t["p99_ms"] - base["p99_ms"]
        verdict = (
            ""
            if t is base
            else (
                f"p99 ≤ baseline + {TARGET_EXTRA_JITTER_MS:g} ms: "
                f"{'met' if extra <= TARGET_EXTRA_JITTER_MS else 'missed'}"
            )
        )
        print(
            f"| {name} | {t['steps']:.0f} | {t['period_ms']:.3f} ms | {t['p50_ms']:.3f} ms "
            f"| {t['p99_ms']:.3f} ms | {t['p99_ms'] / base['p99_ms']:.2f} | {t['cpu_pct']:.1f} % "
            f"| {verdict} |"
        )
    lat_us = 1e6 * latencies
    print("\n| autopilot → Zenoh → subscriber (another process) | value |")
    print("|---|---:|")
    print(f"| samples | {len(lat_us)} |")
    print(f"| latency p50 | {np.percentile(lat_us, 50):.0f} µs |")
    print(f"| latency p99 | {np.percentile(lat_us, 99):.0f} µs |")
    print(f"| web GCS CPU share, no browser | {web_alone_cpu_pct:.1f} % of one core |")
    print(f"| web GCS CPU share, page open | {web_cpu_pct:.1f} % of one core |")


if __name__ == "__main__":
    main()
