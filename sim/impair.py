"""An impaired UDP link for testing the HIL (or any) link: a seeded relay that loses, delays, jitters (and so
reorders) and duplicates datagrams, the duplicates delivered late.

`tidehold-sitl --impair-hil loss=0.1,jitter_ms=5,dup=0.03` puts one between the autopilot and the sim; the
tests use it directly. A spec is comma-separated `name=value`:

| name | meaning | default |
|---|---|---|
| loss | probability a datagram is dropped | 0 |
| delay_ms | delay of every datagram [ms] | 0 |
| jitter_ms | extra delay, uniform in 0..jitter_ms [ms] (datagrams overtake each other) | 0 |
| dup | probability a datagram is delivered twice | 0 |
| dup_min_ms, dup_max_ms | the copy's delay, uniform in between [ms] | 25, 60 |
| seed | the random stream | 0 |
"""

import contextlib
import heapq
import random
import selectors
import socket
import threading
import time
from dataclasses import dataclass, fields

__all__ = ["ImpairedRelay", "Impairment"]


@dataclass(frozen=True)
class Impairment:
    loss: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    dup: float = 0.0
    dup_min_ms: float = 25.0
    dup_max_ms: float = 60.0
    seed: int = 0

    @staticmethod
    def parse(spec: str) -> "Impairment":
        """From `loss=0.1,jitter_ms=5,...`; ValueError naming what is wrong."""
        known = {f.name: f.type for f in fields(Impairment)}
        values = {}
        for part in filter(None, (p.strip() for p in spec.split(","))):
            name, _, text = part.partition("=")
            if name not in known:
                raise ValueError(f"impairment {name!r}: known are {', '.join(known)}")
            try:
                values[name] = int(text) if name == "seed" else float(text)
            except ValueError:
                raise ValueError(f"impairment {name}={text!r}: not a number") from None
        impairment = Impairment(**values)
        for name in ("loss", "dup"):
            if not 0 <= getattr(impairment, name) <= 1:
                raise ValueError(f"impairment {name}: a probability, 0..1")
        delays = (impairment.delay_ms, impairment.jitter_ms, impairment.dup_min_ms, impairment.dup_max_ms)
        if not all(0 <= d <= 10_000 for d in delays) or impairment.dup_min_ms > impairment.dup_max_ms:
            raise ValueError("impairment delays: 0..10000 ms, dup_min_ms ≤ dup_max_ms")
        return impairment


class ImpairedRelay:
    """A relay to `far_address`: whoever sends to `port` is the near side, and gets the far side's answers
    back; both directions impaired alike. Runs in a thread until `close()`; counts what it did."""

    def __init__(self, far_address: tuple[str, int], impairment: Impairment):
        self.far_address = far_address
        self.impairment = impairment
        self.forwarded = self.dropped = self.duplicated = 0
        self._rng = random.Random(impairment.seed)
        self._near = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._near.bind(("127.0.0.1", 0))
        self._far = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._far.bind(("127.0.0.1", 0))
        self.port = self._near.getsockname()[1]
        self._near_address = None
        self._due: list = []  # (deliver at, order, socket, data, destination)
        self._order = 0
        self._running = True
        self._thread = threading.Thread(target=self._serve, name="impaired-relay", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self._near.close()
        self._far.close()

    def _schedule(self, at_s: float, out: socket.socket, data: bytes, destination) -> None:
        self._order += 1
        heapq.heappush(self._due, (at_s, self._order, out, data, destination))

    def _received(self, data: bytes, out: socket.socket, destination, now_s: float) -> None:
        i, rng = self.impairment, self._rng
        if rng.random() < i.loss:
            self.dropped += 1
            return
        self.forwarded += 1
        self._schedule(now_s + (i.delay_ms + rng.uniform(0, i.jitter_ms)) * 1e-3, out, data, destination)
        if rng.random() < i.dup:
            self.duplicated += 1
            self._schedule(now_s + rng.uniform(i.dup_min_ms, i.dup_max_ms) * 1e-3, out, data, destination)

    def _serve(self) -> None:
        selector = selectors.DefaultSelector()
        selector.register(self._near, selectors.EVENT_READ)
        selector.register(self._far, selectors.EVENT_READ)
        while self._running:
            now = time.monotonic()
            while self._due and self._due[0][0] <= now:
                _, _, out, data, destination = heapq.heappop(self._due)
                with contextlib.suppress(OSError):  # the other side is not there (yet): as if lost
                    out.sendto(data, destination)
            wait_s = min(self._due[0][0] - now, 0.1) if self._due else 0.1
            for key, _ in selector.select(max(wait_s, 0.0)):
                try:
                    data, addr = key.fileobj.recvfrom(65535)
                except OSError:
                    continue
                if key.fileobj is self._near:
                    self._near_address = addr
                    self._received(data, self._far, self.far_address, time.monotonic())
                elif self._near_address is not None:
                    self._received(data, self._near, self._near_address, time.monotonic())
        selector.close()
