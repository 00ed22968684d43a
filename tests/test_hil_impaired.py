"""The paper run over an impaired HIL link (sim/impair.py: 10 % loss, 5 ms jitter, 3 % duplicates delivered
25-60 ms late, both ways) gives step and plant logs byte-identical to a clean run: lockstep resends what was
lost, and a late duplicate state frame is dropped as stale, not taken for a sim restart. Real processes."""

import re

import pytest
from sitl_support import autopilot_args, free_tcp_port, free_udp_port, sim_args, start, stop_all, wait_until

from sim.impair import ImpairedRelay, Impairment
from sim.scenario import PAPER_TARGET

pytestmark = pytest.mark.slow

STEPS = 300
IMPAIRMENT = Impairment.parse("loss=0.1,jitter_ms=5,dup=0.03,dup_min_ms=25,dup_max_ms=60,seed=3")


def paper_run(log, impairment: Impairment | None) -> tuple[str, str, ImpairedRelay | None]:
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    relay = None if impairment is None else ImpairedRelay(("127.0.0.1", sim_port), impairment)
    sim = start("sim", *sim_args(sim_port, log, zenoh_port, "--duration", str(STEPS)))
    autopilot = start(
        "autopilot",
        *autopilot_args(
            relay.port if relay else sim_port, log, PAPER_TARGET[:3], zenoh_port, "--controller", "lqr"
        ),
    )
    try:
        wait_until(lambda: sim.poll() is not None, 240.0, "the sim's end", (sim, autopilot))
    finally:
        if relay is not None:
            relay.close()
        sim_err, autopilot_err = stop_all(sim, autopilot)
    assert sim.returncode == 0, sim_err
    return sim_err, autopilot_err, relay


def test_an_impaired_hil_link_changes_nothing_but_the_wall_time(tmp_path):
    clean, impaired = tmp_path / "clean", tmp_path / "impaired"
    paper_run(clean, None)
    _, autopilot_err, relay = paper_run(impaired, IMPAIRMENT)
    assert relay.dropped > 0.05 * relay.forwarded and relay.duplicated > 0.01 * relay.forwarded
    for name in ("steps.csv", "plant.csv"):
        assert (impaired / name).read_bytes() == (clean / name).read_bytes(), name
    assert " 0 plant resets" in autopilot_err
    stale = int(re.search(r"(\d+) stale frames dropped", autopilot_err).group(1))
    assert stale > 0  # the late duplicates came, and were dropped
