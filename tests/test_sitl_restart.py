"""Either process may crash and restart mid-run: the other re-synchronises by itself and nothing jumps.

Lockstep runs are deterministic, so "nothing jumps" is checked bit for bit against uninterrupted runs.
"""

import signal

import numpy as np
import pytest
from sitl_support import (
    autopilot_args,
    csv_rows,
    free_tcp_port,
    free_udp_port,
    read_csv,
    sim_args,
    start,
    stop_all,
    wait_until,
)

from sim.scenario import PAPER_TARGET

pytestmark = pytest.mark.slow

STEPS = 600
PACED = ("--speedup", "150")  # 600 steps in 4 s of wall time: long enough to kill a process mid-run
RUN_TIMEOUT_S = 180.0


def sitl(log, controller: str, sim_extra=(), kill_autopilot_after: int | None = None):
    """Sim and autopilot until the sim's end; the autopilot is killed (SIGKILL) and restarted once the sim has
    logged `kill_autopilot_after` steps. Returns the autopilot's stderr."""
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    sim = start("sim", *sim_args(sim_port, log, zenoh_port, "--duration", str(STEPS), *sim_extra))
    ap_args = autopilot_args(
        sim_port, log / "autopilot", PAPER_TARGET[:3], zenoh_port, "--controller", controller
    )
    autopilot = start("autopilot", *ap_args)
    try:
        if kill_autopilot_after is not None:
            wait_until(
                lambda: csv_rows(log / "plant.csv") >= kill_autopilot_after,
                RUN_TIMEOUT_S,
                "the sim's progress",
                (sim, autopilot),
            )
            autopilot.send_signal(signal.SIGKILL)
            autopilot.wait()
            autopilot = start("autopilot", *ap_args)
        wait_until(lambda: sim.poll() is not None, RUN_TIMEOUT_S, "the sim's end", (autopilot,))
    finally:
        sim_err, autopilot_err = stop_all(sim, autopilot)
    assert sim.returncode == 0, sim_err
    return autopilot_err


@pytest.fixture(scope="module")
def lqr_reference(tmp_path_factory) -> np.ndarray:
    """plant.csv of an uninterrupted LQR run."""
    log = tmp_path_factory.mktemp("reference")
    sitl(log, "lqr")
    return read_csv(log / "plant.csv")[1]


def test_a_restarted_autopilot_picks_up_where_the_old_one_stopped(tmp_path, lqr_reference):
    sitl(tmp_path / "restarted", "lqr", PACED, kill_autopilot_after=STEPS // 2)
    header, restarted = read_csv(tmp_path / "restarted" / "plant.csv")
    # LQR has no memory: the new autopilot (armed in GUIDED at the same target on its first frame) commands
    # exactly what the old one would have: the trajectory and every thrust are those of the uninterrupted run.
    np.testing.assert_array_equal(restarted, lqr_reference)
    assert np.all(restarted[:, header.index("armed")] == 1)


def test_a_restarted_sim_resets_the_autopilot_and_flies_like_a_fresh_run(tmp_path):
    sitl(tmp_path / "fresh", "coc")
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    first, second = tmp_path / "first", tmp_path / "second"
    sim = start("sim", *sim_args(sim_port, first, zenoh_port, "--duration", str(STEPS), *PACED))
    autopilot = start(
        "autopilot", *autopilot_args(sim_port, tmp_path / "autopilot", PAPER_TARGET[:3], zenoh_port)
    )
    try:
        wait_until(
            lambda: csv_rows(first / "plant.csv") >= STEPS // 2,
            RUN_TIMEOUT_S,
            "the first sim's progress",
            (sim, autopilot),
        )
        sim.send_signal(signal.SIGKILL)
        sim.wait()
        sim = start("sim", *sim_args(sim_port, second, zenoh_port, "--duration", str(STEPS)))
        wait_until(lambda: sim.poll() is not None, RUN_TIMEOUT_S, "the second sim's end", (autopilot,))
    finally:
        sim_err, autopilot_err = stop_all(sim, autopilot)
    assert sim.returncode == 0, sim_err
    assert "1 plant resets" in autopilot_err
    _, fresh = read_csv(tmp_path / "fresh" / "plant.csv")
    _, second_run = read_csv(second / "plant.csv")
    # The time went backwards, so coc's memory (its disturbance estimate) was cleared: the autopilot that flew
    # the first sim flies the second exactly as a freshly started one does, with no stale thrust at the start.
    np.testing.assert_array_equal(second_run, fresh)


def test_a_second_autopilot_does_not_take_over_a_live_one(tmp_path, lqr_reference):
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    log = tmp_path / "intruded"
    sim = start("sim", *sim_args(sim_port, log, zenoh_port, "--duration", str(STEPS), *PACED))
    first = start(
        "autopilot",
        *autopilot_args(sim_port, log / "first", PAPER_TARGET[:3], zenoh_port, "--controller", "lqr"),
    )
    second = None
    try:
        wait_until(
            lambda: csv_rows(log / "plant.csv") >= STEPS // 4,
            RUN_TIMEOUT_S,
            "the sim's progress",
            (sim, first),
        )
        # Another autopilot, another target, its own bus: it says hello to the same sim.
        second = start(
            "autopilot",
            *autopilot_args(
                sim_port, log / "second", [0.0, 0.0, 0.0], free_tcp_port(), "--controller", "lqr"
            ),
        )
        wait_until(lambda: sim.poll() is not None, RUN_TIMEOUT_S, "the sim's end", (sim, first, second))
    finally:
        sim_err, _, _ = stop_all(sim, first, second)
    assert sim.returncode == 0, sim_err
    _, intruded = read_csv(log / "plant.csv")
    np.testing.assert_array_equal(intruded, lqr_reference)  # the first autopilot flew every step
