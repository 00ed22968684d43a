"""A short fuzz run (benchmarks/bench_fuzz.py is the long one): bursts of hostile datagrams
(tests/fuzz_support.py) at every UDP port the SITL's processes open (the autopilot's GCS link and HIL link,
the sim's HIL port); after each burst the vehicle still answers and its arming, mode, target, parameters and
mission are unchanged."""

import random
import socket

import pytest
from fuzz_support import autopilot_hil_port, blast, hostile_datagrams, snapshot
from gcs_support import Sitl, ground_station, mavlink

BURSTS, PER_BURST = 4, 750  # 3,000 datagrams in all


@pytest.fixture(scope="module")
def sitl():
    with Sitl(autopilot_args=("--controller", "lqr", "--arm-on-start")) as s:
        yield s


def test_hostile_datagrams_at_every_port_change_nothing(sitl):
    with ground_station(sitl.gcs_port) as c:
        before = snapshot(c)
        assert before["armed"]
        ports = {
            "GCS link": next(iter(c.conn.clients)),
            "sim HIL": ("127.0.0.1", sitl.sim_port),
            "autopilot HIL": ("127.0.0.1", autopilot_hil_port(sitl)),
        }
        rng = random.Random(11)
        datagrams = hostile_datagrams(rng, c.sysid)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for burst in range(BURSTS):
                for address in ports.values():
                    blast(s, address, datagrams, PER_BURST // len(ports))
                assert snapshot(c) == before, f"after burst {burst}"
        assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        assert sitl.autopilot.poll() is None and sitl.sim.poll() is None
