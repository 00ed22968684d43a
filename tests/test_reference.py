"""The paper reproduced in process: linearisation, LQR gain and the deterministic part of the experiment.

Reference numbers: `tests/reference/{A,B,K,P}.csv` are the authors' `data.mat`; the segment costs
are those of docs/reference.md, the authors' results (authors 2025-01-11 = Fig. 6). Segments 1-5 contain no
disturbance (the current starts at iteration 999), so they are deterministic.
"""

from pathlib import Path

import numpy as np
import pytest

from autopilot.control import ControlSettings, solve_gains
from sim.experiment.run import ERROR_COLUMNS, run, segment_sums
from sim.model.dynamics import VehicleDynamics
from sim.model.vehicle import load_vehicle
from sim.scenario import PAPER_CURRENT_ONSET_STEP, paper_scenario

REFERENCE = Path(__file__).parent / "reference"
PAPER_LQR_LOG10 = [5.820, 5.270, 5.066, 4.865, 4.668]
PAPER_SMC_LOG10 = [8.569, 8.144, 7.938, 7.763, 7.307]
XDELTA_COLUMNS = [f"xdelta_{c[2:]}" for c in ERROR_COLUMNS]


def load(name: str) -> np.ndarray:
    return np.loadtxt(REFERENCE / f"{name}.csv", delimiter=",")


def relative_error(actual: np.ndarray, expected: np.ndarray) -> float:
    return float(np.abs(actual - expected).max() / np.abs(expected).max())


@pytest.fixture(scope="module")
def paper_gains():
    vehicle = load_vehicle("paper-auv")
    return solve_gains(VehicleDynamics(vehicle), ControlSettings.for_vehicle(vehicle))


@pytest.fixture(scope="module")
def runs():
    return {c: run(paper_scenario("current", seed=0), c) for c in ("lqr", "smc", "coc-paper")}


def test_paper_mass_matrix_is_the_codes_non_symmetric_matrix():
    M = load_vehicle("paper-auv").mass_matrix
    assert M[0, 4] == pytest.approx(-48.704)
    assert M[4, 0] == pytest.approx(-56.48)
    assert M[3, 1] == pytest.approx(-575.968)
    assert M[4, 4] == pytest.approx(143796.12)
    assert not np.allclose(M, M.T)


def test_linearisation_matches_the_authors_a_and_b(paper_gains):
    assert relative_error(paper_gains.A, load("A")) < 1e-6
    assert relative_error(paper_gains.B, load("B")) < 1e-6
    # The κ^(2y) quirk is what couples attitude into force (docs/reference.md, the linearisation):
    # e.g. A(7,5) = 0.388, A(9,4) = 0.181.
    assert paper_gains.A[6, 4] == pytest.approx(0.388, abs=5e-4)
    assert paper_gains.A[8, 3] == pytest.approx(0.181, abs=5e-4)


def test_linearisation_without_the_quirk_differs_in_the_attitude_columns():
    vehicle = load_vehicle("paper-auv")
    settings = ControlSettings.for_vehicle(vehicle, paper_power_quirk=False)
    gains = solve_gains(VehicleDynamics(vehicle), settings)
    A_ref = load("A")
    assert np.allclose(gains.A[:, :3], A_ref[:, :3]) and np.allclose(gains.A[:, 6:], A_ref[:, 6:])
    assert not np.allclose(gains.A[6:, 3:6], A_ref[6:, 3:6])


def test_continuous_lqr_gain_and_riccati_solution_match(paper_gains):
    assert relative_error(paper_gains.K, load("K")) < 1e-6
    assert relative_error(paper_gains.P, load("P")) < 1e-6


def test_discrete_lqr_on_the_zoh_model_stabilises_the_1hz_loop():
    vehicle = load_vehicle("paper-auv")
    gains = solve_gains(VehicleDynamics(vehicle), ControlSettings.for_vehicle(vehicle, riccati="discrete"))
    from autopilot.control.lqr import zoh_discretize

    Ad, Bd = zoh_discretize(gains.A, gains.B, 1.0)
    assert np.abs(np.linalg.eigvals(Ad - Bd @ gains.K)).max() < 1.0


def log10_segments(r, count: int = 5) -> np.ndarray:
    return np.log10(segment_sums(r))[:count]


def test_lqr_reproduces_the_papers_segment_costs(runs):
    np.testing.assert_allclose(log10_segments(runs["lqr"]), PAPER_LQR_LOG10, atol=0.002)


def test_smc_reproduces_the_papers_segment_costs(runs):
    log10 = log10_segments(runs["smc"])
    np.testing.assert_allclose(log10[:3], PAPER_SMC_LOG10[:3], atol=0.05)
    np.testing.assert_allclose(log10[3:5], PAPER_SMC_LOG10[3:5], atol=0.3)


def test_first_recorded_error_is_the_papers_initial_error(runs):
    first = runs["lqr"].columns(ERROR_COLUMNS)[0]
    np.testing.assert_array_equal(first, [-5, -5, 10, 0, 0, 0, 1, 1, 1, 0, 0, 0])


def test_coc_paper_is_lqr_during_its_12_step_warm_up(runs):
    lqr, coc = runs["lqr"], runs["coc-paper"]
    tau = ["tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N"]
    np.testing.assert_array_equal(coc.columns(tau)[:12], lqr.columns(tau)[:12])
    assert not coc.column("active")[:12].any()
    assert not np.allclose(coc.columns(tau)[12:40], lqr.columns(tau)[12:40])


def test_coc_paper_separation_is_binary_before_the_disturbance(runs):
    coc = runs["coc-paper"]
    calm = slice(0, PAPER_CURRENT_ONSET_STEP - 1)
    x_delta, e = coc.columns(XDELTA_COLUMNS)[calm], coc.columns(ERROR_COLUMNS)[calm]
    active = coc.column("active")[calm].astype(bool)
    assert active.sum() > 50, "the disturbance branch should switch on early (the authors': 93, 73, …)"
    np.testing.assert_array_equal(x_delta[~active], 0.0)
    np.testing.assert_array_equal(x_delta[active], e[active])
    assert (coc.column("det_L")[calm][active] >= 1e-75).all()


def test_coc_paper_first_segment_cost_lies_between_lqr_and_smc(runs):
    coc = log10_segments(runs["coc-paper"], 1)[0]
    assert log10_segments(runs["lqr"], 1)[0] < coc < log10_segments(runs["smc"], 1)[0]


def test_runs_are_deterministic_for_a_seed():
    a = run(paper_scenario("current", seed=3), "coc-paper").table
    b = run(paper_scenario("current", seed=3), "coc-paper").table
    np.testing.assert_array_equal(a, b)
