"""The properties that define `coc` (docs/coc.md), on the paper's experiment run in process.

"After onset" = iterations n ≥ 1000 (rows 999 on); costs are the experiment's J_step sums.
"""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control import ControlSettings
from autopilot.core import AutopilotCore, Target
from sim.experiment.run import run, segment_sums
from sim.model.dynamics import VehicleDynamics
from sim.model.kinematics import rotation_from_quat
from sim.model.vehicle import load_vehicle
from sim.plant import Environment, Plant, PlantState
from sim.scenario import hover_scenario, paper_scenario
from sim.wire.names import Mode

ONSET_ROW = 999
POSITION = ["e_x", "e_y", "e_z"]
DELTA = [f"xdelta_{c[2:]}" for c in ("e_x", "e_y", "e_z", "e_phi", "e_theta", "e_psi")]
ERROR6 = ["e_x", "e_y", "e_z", "e_phi", "e_theta", "e_psi"]


def log10_cost_after_onset(r) -> float:
    return math.log10(r.column("J_step")[ONSET_ROW:].sum())


def rms_after_onset(r) -> float:
    e = r.columns(POSITION)[ONSET_ROW:]
    return math.sqrt((e**2).sum(axis=1).mean())


@pytest.fixture(scope="module")
def paper_current():
    scenario = paper_scenario("current", seed=1)
    return {name: run(scenario, name) for name in ("lqr", "coc")}


def test_beats_lqr_where_the_current_can_be_compensated(paper_current):
    lqr, coc = paper_current["lqr"], paper_current["coc"]
    assert rms_after_onset(coc) <= 0.5 * rms_after_onset(lqr)
    assert log10_cost_after_onset(coc) <= log10_cost_after_onset(lqr) - 0.1


def test_no_regression_before_the_current(paper_current):
    lqr, coc = (np.log10(segment_sums(paper_current[n]))[:5] for n in ("lqr", "coc"))
    np.testing.assert_allclose(coc, lqr, atol=0.01)


def test_split_lies_between_zero_and_the_error(paper_current):
    coc = paper_current["coc"]
    e, x_delta = coc.columns(ERROR6), coc.columns(DELTA)
    assert np.all(x_delta * e >= 0.0)  # same sign as e, or zero
    assert np.all(np.abs(x_delta) <= np.abs(e))
    assert np.any(x_delta != 0.0)  # the split is used after onset


def test_scaling_q_and_r_together_scales_the_cost_only(paper_current):
    scenario = paper_scenario("current", seed=1)
    settings = ControlSettings.for_vehicle(scenario.vehicle)
    scenario.control_overrides = {
        "q_diag": tuple(1e3 * q for q in settings.q_diag), "r_weight": 1e3 * settings.r_weight,
    }
    scaled = run(scenario, "coc")
    reference = paper_current["coc"]
    total = [math.log10(r.column("J_step").sum()) for r in (reference, scaled)]
    assert total[1] - total[0] == pytest.approx(3.0, abs=1e-6)
    assert rms_after_onset(scaled) == pytest.approx(rms_after_onset(reference), rel=1e-6)


def test_a_tiny_perturbation_makes_a_tiny_change(paper_current):
    scenario = paper_scenario("current", seed=1)
    start = scenario.initial
    scenario.initial = PlantState(start.t_s, start.pos_ned_m + 1e-9, start.quat, start.nu_body)
    perturbed = run(scenario, "coc")
    change = log10_cost_after_onset(perturbed) - log10_cost_after_onset(paper_current["coc"])
    assert abs(change) <= 1e-6


def test_reruns_are_bit_identical(paper_current):
    again = run(paper_scenario("current", seed=1), "coc")
    np.testing.assert_array_equal(again.table, paper_current["coc"].table)


def test_steady_thrust_does_not_chatter():
    """In a steady current on the ROV, once settled, the thrust's total variation stays of LQR's order."""
    scenario = paper_scenario("constant", vehicle="bluerov2-heavy")
    variation = {}
    for name in ("lqr", "coc"):
        thrust = run(scenario, name, "nonlinear").columns([f"F{i}" for i in range(1, 9)])[-500:]
        variation[name] = np.abs(np.diff(thrust, axis=0)).sum()
    assert variation["coc"] <= 2.0 * variation["lqr"] + 1.0  # [N over 500 steps]


def fly_rov(vehicle, current_ned_m_s, duration_s: float, each_step):
    """Hover `vehicle` in a steady current with the autopilot core flying coc; `each_step(n, core, state,
    thrust)` after every control step."""
    scenario = hover_scenario(vehicle, "hover", duration_s=duration_s)
    env = Environment(current_ned_m_s=np.asarray(current_ned_m_s, float))
    core = AutopilotCore(vehicle, "coc", ControlSettings.for_vehicle(vehicle))
    plant = Plant(vehicle, scenario.initial)
    core.control_step(0, plant.state.x12)
    for request in (core.set_mode(Mode.GUIDED), core.arm(),
                    core.set_target(Target(scenario.target_pose[:3], scenario.target_pose[5]))):
        assert request.ok
    for n in range(scenario.steps):
        state = plant.state
        thrust = core.control_step(round(state.t_s * 1e6), state.x12)
        each_step(n, core, state, thrust)
        plant.step(thrust, scenario.dt_s, env)
    return scenario.steps


def test_estimate_does_not_wind_up_when_the_thrusters_saturate():
    """A current stronger than the thrusters: the estimate stays within the true disturbance's range,
    because it is made from the thrust the thrusters can deliver, not from what the controller asked."""
    vehicle = load_vehicle("bluerov2-heavy").with_thrust_limits(-8.0, 8.0)
    current = np.array([0.6, 0.0, 0.0])
    dyn = VehicleDynamics(vehicle)
    true_wrench, estimates, saturated = [], [], []

    def record(n, core, state, thrust):
        saturated.append(bool(np.any(np.abs(thrust) >= 8.0 - 1e-9)))
        estimates.append(core.last_step.disturbance[:3].copy())
        current_body = (rotation_from_quat(state.quat).T @ current).tolist()
        true_wrench.append(dyn.current_wrench(state.nu_body.tolist(), current_body)[:3])

    steps = fly_rov(vehicle, current, 12.0, record)
    true_wrench, estimates = np.array(true_wrench), np.array(estimates)
    assert sum(saturated) > steps // 2  # the thrusters were at their limits most of the time
    settled = slice(steps // 4, None)
    lo, hi = true_wrench[settled].min(axis=0), true_wrench[settled].max(axis=0)
    margin = 0.1 * np.abs(true_wrench[settled]).max() + 0.5
    assert np.all(estimates[settled] >= lo - margin) and np.all(estimates[settled] <= hi + margin)


def test_a_live_tuning_change_is_bumpless():
    """COC_* parameters change while flying: the thrust crossfades, it does not jump."""
    vehicle = load_vehicle("bluerov2-heavy")
    switch_at = 500
    thrusts = []

    def retune(n, core, state, thrust):
        thrusts.append(thrust.copy())
        if n == switch_at:
            assert core.set_settings(dataclasses.replace(core.settings, coc_z_on=2.5, coc_memory=150.0)).ok

    fly_rov(vehicle, [0.2, 0.1, 0.0], 15.0, retune)
    jumps = np.abs(np.diff(np.array(thrusts), axis=0)).max(axis=1)
    before = jumps[switch_at - 100 : switch_at].max()
    assert jumps[switch_at : switch_at + 100].max() <= 2.0 * before + 0.5  # [N per step]


def test_frames_without_a_step_do_not_make_a_residual():
    """Frames in failsafe send zero thrust and make no step: the estimate waits for two consecutive steps
    again rather than take the gap for one step."""
    vehicle = load_vehicle("bluerov2-heavy")
    estimates = {}

    def failsafe_between_300_and_310(n, core, state, thrust):
        estimates[n] = None if core.last_step is None else core.last_step.disturbance.copy()
        if n in (300, 310):
            core.set_sim_link(n == 310)

    fly_rov(vehicle, [0.2, 0.1, 0.0], 7.0, failsafe_between_300_and_310)
    assert all(estimates[n] is None for n in range(301, 311))
    np.testing.assert_array_equal(estimates[311], estimates[300])  # the first step after: nothing learnt
    assert np.any(estimates[312] != estimates[311])  # then it learns again


def test_a_current_that_saturates_the_thrusters_does_not_sweep_it_away():
    """bluerov2-heavy in the strong Gauss–Markov current: the thrusters at their limits for part of the run,
    and coc still holds within a few metres (diverged = more than 10 m off after onset)."""
    scenario = paper_scenario("gauss-markov-strong", seed=1, vehicle="bluerov2-heavy")
    r = run(scenario, "coc", "nonlinear")
    thrust = r.columns([f"F{i}" for i in range(1, 9)])[ONSET_ROW:]
    limits = scenario.vehicle.thrusters
    saturated = ((thrust <= limits.min_thrust_n + 1e-6) | (thrust >= limits.max_thrust_n - 1e-6)).any(axis=1)
    assert saturated.mean() > 0.1
    error_m = np.linalg.norm(r.true_x12[ONSET_ROW:, :3] - scenario.target_pose[:3], axis=1)
    assert error_m.max() < 5.0
