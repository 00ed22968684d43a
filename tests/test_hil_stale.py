"""A late duplicate state frame on the HIL link (a relay or network delivering a copy 25-60 ms late) is stale:
dropped and counted, not answered and not a plant reset; a sim that really restarted (time back to its first
step) still is one. The autopilot's HilLink in process, fed the sim's own encoder's datagrams."""

import numpy as np

from autopilot.core import AutopilotCore
from autopilot.hil import HilLink
from sim.hil import StateFrameEncoder
from sim.model.vehicle import load_vehicle
from sim.plant import PlantState

VEHICLE = load_vehicle("bluerov2-heavy")
SIM = ("127.0.0.1", 9)  # never sent to: the frames are handed to on_datagram


def test_a_late_duplicate_is_stale_and_a_restart_is_still_a_restart():
    core = AutopilotCore(VEHICLE, "lqr")
    steps = []
    hil = HilLink(core, SIM, steps.append)
    encoder = StateFrameEncoder(1, VEHICLE.gravity_m_s2)
    state = PlantState.from_eta(np.array([0.0, 0.0, 10.0, 0, 0, 0]), np.zeros(6))
    dt_usec = round(1e6 / VEHICLE.control_rate_hz)
    frames = [encoder.odometry(k * dt_usec, state) for k in range(6)]
    try:
        for k in range(4):
            hil.on_datagram(None, frames[k], SIM, float(k))
        hil.on_datagram(None, frames[2], SIM, 4.0)  # a copy of step 2, arriving after step 3
        assert (hil.stale_frames, hil.plant_resets, len(steps), core.time_usec) == (1, 0, 4, 3 * dt_usec)
        hil.on_datagram(None, frames[4], SIM, 5.0)  # the run goes on
        assert core.time_usec == 4 * dt_usec and len(steps) == 5
        hil.on_datagram(None, frames[0], SIM, 6.0)  # the sim restarted: its first step again
        assert (hil.plant_resets, core.time_usec, len(steps)) == (1, 0, 6)
    finally:
        hil.close()
