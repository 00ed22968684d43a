"""The SITL in lockstep across two real processes over UDP reproduces the in-process experiment, and a lossy
HIL link changes nothing but the wall time."""

import numpy as np
import pytest
from sitl_support import (
    Junk,
    LossyRelay,
    autopilot_args,
    free_tcp_port,
    free_udp_port,
    read_csv,
    sim_args,
    start,
    stop_all,
    wait_until,
)

from sim.experiment.run import COLUMNS, run
from sim.scenario import HOVER_TARGET, PAPER_TARGET, hover_scenario, paper_scenario

pytestmark = pytest.mark.slow

PAPER_STEPS = 999  # iterations 1-999: the paper scenario before its current starts
RUN_TIMEOUT_S = 180.0


def run_paper_sitl(log, relay_loss: float | None = None, junk: bool = False) -> tuple[str, str]:
    """The paper scenario with LQR for PAPER_STEPS steps, through a lossy relay or with junk sent to both HIL
    sockets; returns the sim's and the autopilot's stderr."""
    sim_port, autopilot_port, zenoh_port = free_udp_port(), free_udp_port(), free_tcp_port()
    relay = None if relay_loss is None else LossyRelay(sim_port, relay_loss, seed=1)
    sim = start("sim", *sim_args(sim_port, log, zenoh_port, "--duration", str(PAPER_STEPS)))
    autopilot = start(
        "autopilot",
        *autopilot_args(
            sim_port if relay is None else relay.port,
            log,
            PAPER_TARGET[:3],
            zenoh_port,
            "--controller",
            "lqr",
            "--hil-port",
            str(autopilot_port),
        ),
    )
    junk_sender = Junk([sim_port, autopilot_port]) if junk else None
    try:
        wait_until(lambda: sim.poll() is not None, RUN_TIMEOUT_S, "the sim's end", (sim, autopilot))
        if relay is not None:
            assert relay.dropped > 0.02 * relay.forwarded, (
                "the relay should have lost about 5 % of the datagrams"
            )
    finally:
        if junk_sender is not None:
            junk_sender.close()
        if relay is not None:
            relay.close()
        sim_err, autopilot_err = stop_all(sim, autopilot)
    assert sim.returncode == 0, sim_err
    assert autopilot.returncode == 0, autopilot_err  # it was still running: stopped by the test
    return sim_err, autopilot_err


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    log = tmp_path_factory.mktemp("paper")
    run_paper_sitl(log)
    return log


@pytest.fixture(scope="module")
def in_process():
    return run(paper_scenario("current"), "lqr")


def test_paper_lqr_matches_the_in_process_run(paper_run, in_process):
    header, steps = read_csv(paper_run / "steps.csv")
    assert header == COLUMNS
    assert steps.shape[0] == PAPER_STEPS
    reference = in_process.table[:PAPER_STEPS]
    np.testing.assert_array_equal(steps[:, 0], np.arange(1, PAPER_STEPS + 1))
    e, e_ref = steps[:, 2:14], reference[:, 2:14]
    assert np.abs(e[:, :3] - e_ref[:, :3]).max() <= 1e-4  # m (ODOMETRY carries float32)
    assert np.abs(e[:, 3:6] - e_ref[:, 3:6]).max() <= 1e-5  # rad
    thrust, thrust_ref = steps[:, 20:28], reference[:, 20:28]
    assert np.abs(thrust - thrust_ref).max() <= 1e-5 * np.abs(thrust_ref).max()
    # The vehicle really got there: the last error is what the in-process run has, well below the start's.
    assert np.linalg.norm(e[-1, :3]) < 0.1 * np.linalg.norm(e[0, :3])


def test_the_sims_ground_truth_is_the_in_process_trajectory(paper_run, in_process):
    header, truth = read_csv(paper_run / "plant.csv")
    x_ref = paper_scenario("current").x_ref
    position = truth[:, header.index("x") : header.index("z") + 1]
    position_ref = in_process.table[:PAPER_STEPS, 2:5] + x_ref[:3]
    assert np.abs(position - position_ref).max() <= 1e-4
    assert np.all(truth[:, header.index("armed")] == 1)


def test_five_percent_loss_gives_the_same_trajectory(paper_run, tmp_path):
    sim_err, _ = run_paper_sitl(tmp_path, relay_loss=0.05)
    _, lossless = read_csv(paper_run / "plant.csv")
    _, lossy = read_csv(tmp_path / "plant.csv")
    np.testing.assert_array_equal(lossy, lossless)  # lockstep: bit for bit, whatever was lost
    assert "states resent" in sim_err and " 0 states resent" not in sim_err


def test_bluerov2_at_50_hz_matches_the_in_process_run(tmp_path):
    scenario = hover_scenario("bluerov2-heavy", "hover-current")
    sim_port = free_udp_port()
    duration_s = scenario.steps * scenario.dt_s
    zenoh_port = free_tcp_port()
    sim = start(
        "sim",
        *sim_args(
            sim_port,
            tmp_path,
            zenoh_port,
            "--vehicle",
            "bluerov2-heavy",
            "--scenario",
            "hover-current",
            "--duration",
            str(duration_s),
        ),
    )
    autopilot = start(
        "autopilot",
        *autopilot_args(
            sim_port,
            tmp_path,
            HOVER_TARGET[:3],
            zenoh_port,
            "--controller",
            "lqr",
            "--vehicle",
            "bluerov2-heavy",
        ),
    )
    try:
        wait_until(lambda: sim.poll() is not None, RUN_TIMEOUT_S, "the sim's end", (autopilot,))
        assert sim.returncode == 0
    finally:
        stop_all(sim, autopilot)
    reference = run(scenario, "lqr", integrator="nonlinear").table
    _, steps = read_csv(tmp_path / "steps.csv")
    assert steps.shape == reference.shape == (3000, len(COLUMNS))
    e, e_ref = steps[:, 2:14], reference[:, 2:14]
    assert np.abs(e[:, :3] - e_ref[:, :3]).max() <= 1e-4
    assert np.abs(e[:, 3:6] - e_ref[:, 3:6]).max() <= 1e-5
    assert np.linalg.norm(e[-1, :3]) < 0.2 * np.linalg.norm(e[0, :3])  # it hovers near the target


def test_bad_input_on_both_hil_sockets_changes_nothing(paper_run, tmp_path):
    sim_err, _ = run_paper_sitl(tmp_path, junk=True)
    _, clean = read_csv(paper_run / "plant.csv")
    _, junked = read_csv(tmp_path / "plant.csv")
    np.testing.assert_array_equal(junked, clean)
    assert " 0 invalid" not in sim_err  # it did see the stranger's actuator frames, and dropped them
