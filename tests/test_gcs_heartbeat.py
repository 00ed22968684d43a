"""The link's 1 Hz heartbeat keeps its period through a stalled loop: one heartbeat when the loop comes back,
not a burst. A ground-station link in this process, driven by its timer with chosen wall-clock times,
streaming to a UDP socket."""

import socket
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import AutopilotCore
from autopilot.gcs_link.link import GcsLink, LinkConfig
from autopilot.params import params_for_core
from sim.model.vehicle import load_vehicle


def heartbeats_at(ticks_s: list[float]) -> int:
    """How many HEARTBEATs a link sends over timer ticks at `ticks_s` (seconds after its start)."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    core = AutopilotCore(load_vehicle("bluerov2-heavy"), "lqr")
    core.control_step(0, np.zeros(12))
    params, _ = params_for_core(core)
    start_s = time.monotonic()
    link = GcsLink(core, params, LinkConfig(targets=(gcs.getsockname(),)), start_s)
    try:
        for tick_s in ticks_s:
            link.on_timer(start_s + tick_s)
    finally:
        link.close()
    gcs.setblocking(False)  # loopback datagrams are in the socket once sendto returns
    parser, count = mavlink.MAVLink(None), 0
    while True:
        try:
            data = gcs.recv(65536)
        except BlockingIOError:
            break
        count += sum(m.get_type() == "HEARTBEAT" for m in parser.parse_buffer(data) or [])
    gcs.close()
    return count


def test_a_steady_loop_sends_one_heartbeat_a_second():
    # beyond the first tick's (the periodic one, and one telling the state at once): at 1, 2 and 3 s
    assert heartbeats_at([0.01 * k for k in range(301)]) - heartbeats_at([0.0]) == 3


def test_a_stalled_loop_sends_one_heartbeat_when_it_comes_back_not_two():
    # the loop stalls from 0 to 5 s: the ticks after the one at 5 s, within a period, send none
    assert heartbeats_at([0.0, 5.0, 5.01, 5.02, 5.5]) == heartbeats_at([0.0, 5.0])
