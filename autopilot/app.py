"""The autopilot process loop: one thread, one `selectors` loop, and the components plugged into it.

A component owns non-blocking sockets and reacts to their datagrams, to a wall-clock timer and to each control
step (docs/internals.md, "The autopilot process loop"). The HIL link drives the control steps and calls
`App.after_control_step` after each; the GCS link and the bus publisher read the core there. No asyncio: a
lockstep step is a few hundred µs and every µs of loop overhead counts. In a fast lockstep the loop polls
for the next state after each step while polling pays (`sim.wire.lockstep_wait`), as the sim does for answers.
"""

import logging
import math
import selectors
import socket
import time

from sim.wire.lockstep_wait import PollBudget

TIMER_PERIOD_S = 0.01  # on_timer runs at least this often [s of wall time]
MAX_DATAGRAM_BYTES = 65535

log = logging.getLogger(__name__)


class Component:
    """A part of the autopilot process. Override what you need; the defaults do nothing.

    `now_s` is `time.monotonic()` (wall clock: heartbeats, stream rates, link watchdogs). Control time is only
    ever the sim's `time_usec`, as the core holds it.
    """

    def sockets(self) -> list[socket.socket]:
        """The sockets to watch (made non-blocking by the loop)."""
        return []

    def on_datagram(self, sock: socket.socket, data: bytes, addr, now_s: float) -> None:
        """One datagram arrived on `sock` from `addr`."""

    def on_timer(self, now_s: float) -> None:
        """Called at least every TIMER_PERIOD_S of wall time."""

    def after_control_step(self, now_s: float) -> None:
        """Called right after each control step (its answer is already on its way to the sim)."""

    def close(self) -> None:
        """Release sockets and files; the loop has stopped."""


class App:
    """The loop: dispatches datagrams to the component owning the socket, and runs the timers.

    A component that raises is logged and the loop carries on: one part's bug must not take the autopilot
    down. poll: how long to poll for the next state after a control step (default: while it pays).
    """

    def __init__(self, components: list[Component] = (), poll: PollBudget | None = None):
        self._selector = selectors.DefaultSelector()
        self.components: list[Component] = []
        self.poll = PollBudget() if poll is None else poll
        self._poll_until_s = -math.inf
        for component in components:
            self.add(component)

    def add(self, component: Component) -> None:
        self.components.append(component)
        for sock in component.sockets():
            sock.setblocking(False)
            self._selector.register(sock, selectors.EVENT_READ, component)

    def after_control_step(self, now_s: float) -> None:
        """Tell every component that a control step just happened (the HIL link calls this with the time its
        state frame arrived)."""
        self.poll.end(now_s)
        for component in self.components:
            self._call(component.after_control_step, now_s)
        self._poll_until_s = self.poll.start(time.monotonic())

    def run(self, until=None) -> None:
        """Serve until KeyboardInterrupt, or until `until()` is true (checked with the timers)."""
        next_timer_s = time.monotonic()
        while True:
            now_s = time.monotonic()
            timeout_s = 0.0 if now_s < self._poll_until_s else max(next_timer_s - now_s, 0.0)
            for key, _ in self._selector.select(timeout_s):
                try:
                    data, addr = key.fileobj.recvfrom(MAX_DATAGRAM_BYTES)
                except OSError:  # nothing after all, or an ICMP error surfacing on a UDP socket
                    continue
                self._call(key.data.on_datagram, key.fileobj, data, addr, time.monotonic())
            now_s = time.monotonic()
            if now_s >= next_timer_s:
                for component in self.components:
                    self._call(component.on_timer, now_s)
                next_timer_s = now_s + TIMER_PERIOD_S
                if until is not None and until():
                    return

    def close(self) -> None:
        for component in self.components:
            self._call(component.close)
        self._selector.close()

    @staticmethod
    def _call(method, *args) -> None:
        try:
            method(*args)
        except Exception:
            log.exception("%s failed", getattr(method, "__qualname__", method))
