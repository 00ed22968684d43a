"""What the SITL tests share: sim and autopilot processes on free UDP ports, waiting on conditions with
deadlines, reading their CSV logs, and a seeded lossy UDP relay for the HIL link."""

import random
import selectors
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from gcs_support import ROOT, free_udp_port, spawn, stop
from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "ROOT",
    "Junk",
    "LossyRelay",
    "free_tcp_port",
    "free_udp_port",
    "read_csv",
    "spawn",
    "start",
    "stop",
    "wait_until",
]


def start(module: str, *args: str) -> subprocess.Popen:
    """`python -m module args` from the project root (its stderr comes back from `stop`)."""
    return spawn([sys.executable, "-m", module, *args])


def free_tcp_port() -> int:
    """A TCP port the OS says is free now (for a Zenoh router)."""
    return free_udp_port(socket.SOCK_STREAM)


def sim_args(port: int, log: Path, zenoh_port: int, *extra: str) -> list[str]:
    """A sim at full speed on HIL `port`, logging to `log`, on the bus of the autopilot at `zenoh_port`."""
    return [
        "--port",
        str(port),
        "--speedup",
        "max",
        "--log",
        str(log),
        "--zenoh-connect",
        f"tcp/127.0.0.1:{zenoh_port}",
        *extra,
    ]


def autopilot_args(sim_port: int, log: Path, target, zenoh_port: int, *extra: str) -> list[str]:
    """An autopilot armed in GUIDED at `target` (N, E, D) from the first state frame, streaming to free ports,
    its Zenoh router on `zenoh_port`."""
    return [
        "--sim-port",
        str(sim_port),
        "--gcs-port",
        str(free_udp_port()),
        "--api-port",
        str(free_udp_port()),
        "--zenoh-listen",
        f"tcp/127.0.0.1:{zenoh_port}",
        "--arm-on-start",
        "--mode",
        "GUIDED",
        "--target",
        *(str(float(v)) for v in target),
        "--log",
        str(log),
        *extra,
    ]


def stop_all(*processes: subprocess.Popen | None) -> list[str]:
    """`stop` every process (None: never started), even when stopping one of them fails; their stderr."""
    outputs = []
    try:
        for p in processes:
            outputs.append("" if p is None else stop(p))
    finally:
        for p in processes:
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    return outputs


def name(process: subprocess.Popen) -> str:
    """What a child is, for messages: `sim`, `autopilot`, `tidehold-sitl`."""
    return process.args[2] if process.args[1] == "-m" else Path(process.args[0]).name


def wait_until(condition, timeout_s: float, what: str, processes: tuple[subprocess.Popen, ...] = ()):
    """Poll `condition()` until it is truthy (returned) or timeout_s passes (AssertionError naming `what`,
    with what `processes` wrote). Fails at once when one of `processes` has exited."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        for p in processes:
            if p.poll() is not None:
                raise AssertionError(f"waiting for {what}: {name(p)} exited with {p.returncode}: {stop(p)}")
        time.sleep(0.02)  # a polling interval, not a synchronisation
    outputs = "\n".join(f"{name(p)}: {stop(p)}" for p in processes)
    raise AssertionError(f"{what} not within {timeout_s} s\n{outputs}")


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and rows (2-D float array) of a per-step CSV log."""
    with path.open() as f:
        header = f.readline().strip().split(",")
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, rows


def csv_rows(path: Path) -> int:
    """Complete data rows written so far (0 while the file does not exist)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return 0
    return max(text.count("\n") - 1, 0)


class LossyRelay:
    """A seeded UDP relay between the autopilot and the sim, dropping each datagram with probability `loss`.

    The autopilot sends to `port`; the relay forwards to the sim from its own socket and the sim's answers
    back to the autopilot. Each datagram from the sim is shown to `watch(data)` first, and dropped while
    `drop(data)` is true (both may be set at any time). Runs in a thread until `close()`.
    """

    def __init__(self, sim_port: int, loss: float, seed: int = 0):
        self.sim_address = ("127.0.0.1", sim_port)
        self.loss = loss
        self.watch = lambda data: None
        self.drop = lambda data: False
        self.dropped = self.forwarded = 0
        self._rng = random.Random(seed)
        self._near = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the autopilot's side
        self._near.bind(("127.0.0.1", 0))
        self._far = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the sim's side
        self._far.bind(("127.0.0.1", 0))
        self.port = self._near.getsockname()[1]
        self._autopilot = None
        self._running = True
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        selector = selectors.DefaultSelector()
        selector.register(self._near, selectors.EVENT_READ)
        selector.register(self._far, selectors.EVENT_READ)
        while self._running:
            for key, _ in selector.select(0.1):
                data, addr = key.fileobj.recvfrom(65535)
                if key.fileobj is self._near:
                    self._autopilot = addr
                    destination, out = self.sim_address, self._far
                else:
                    destination, out = self._autopilot, self._near
                    self.watch(data)
                if destination is None:
                    continue
                if self._rng.random() < self.loss or (out is self._near and self.drop(data)):
                    self.dropped += 1
                else:
                    self.forwarded += 1
                    out.sendto(data, destination)
        selector.close()

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self._near.close()
        self._far.close()


class Junk:
    """Sends bad input to UDP ports from a thread until `close()`: random bytes, truncated and corrupted
    MAVLink, and well-formed HIL_ACTUATOR_CONTROLS (for every recent time, some with nan) from a stranger's
    address."""

    def __init__(self, ports: list[int], seed: int = 0):
        self.ports = ports
        self.sent = 0
        self._rng = random.Random(seed)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._mav = mavlink.MAVLink(None, 1, 1)
        self._running = True
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _datagram(self, k: int) -> bytes:
        frame = mavlink.MAVLink_hil_actuator_controls_message(
            (k // 4) * 1_000_000, [float("nan") if k % 8 == 7 else 1.0] * 16, 129, 1
        ).pack(self._mav)
        kind = k % 4
        if kind == 0:
            return self._rng.randbytes(self._rng.randrange(1, 300))
        if kind == 1:
            return frame[: self._rng.randrange(1, len(frame))]
        if kind == 2:
            corrupted = bytearray(frame)
            corrupted[self._rng.randrange(10, len(frame))] ^= 0xFF
            return bytes(corrupted)
        return frame

    def _serve(self) -> None:
        k = 0
        while self._running:
            for port in self.ports:
                self._sock.sendto(self._datagram(k), ("127.0.0.1", port))
            self.sent += 1
            k += 1
            time.sleep(0.001)  # a pace for the junk, not a synchronisation

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self._sock.close()
