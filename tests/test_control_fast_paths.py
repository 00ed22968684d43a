"""The control step's fast paths give the bits of the plain numpy expressions they replace.

COC is chaotic (its switch compares a determinant of rounding noise with 1e-75), so a last-bit change would
alter every later step of the paper experiment: these tests compare bit for bit, against the expressions as
the reference codes them.
"""

import math

import numpy as np
import pytest

from autopilot.control import ControlSettings, make_controller, solve_gains, tracking_error
from autopilot.control.coc_paper import pinv_times
from autopilot.modes import HOLD_ALL, Setpoint, heading_frame
from sim.experiment.run import ERROR_COLUMNS, run
from sim.model.dynamics import VehicleDynamics
from sim.scenario import paper_scenario

STEPS = 400  # of the paper experiment: the warm-up, then both of COC's regimes


class ShiftingWindowCOC:
    """COC in the reference's plain expressions: e @ Q @ e, -2 (R τ + BᵀP e) @ G⁻¹BᵀP, windows shifted by
    appending, np.linalg.pinv."""

    def __init__(self, gains, settings, smc):
        self.gains, self.r, self.smc, self.w = gains, settings.r_weight, smc, settings.coc_window
        self.threshold = settings.coc_det_threshold
        self.BtP = gains.B.T @ gains.P
        self.H = np.linalg.solve(self.r + self.BtP @ gains.B, self.BtP)
        self.tau_prev, self.e_prev = np.zeros(6), np.zeros(12)
        self.J, self.L = np.zeros(0), np.zeros((0, 12))
        self.steps = 0

    def step(self, x12, x_ref):
        g, r = self.gains, self.r
        e = tracking_error(x12, x_ref)
        j = float(self.e_prev @ g.Q @ self.e_prev + r * (self.tau_prev @ self.tau_prev) + e @ g.P @ e)
        l_row = -2.0 * (r * self.tau_prev + self.BtP @ e) @ self.H
        self.J, self.L = np.append(self.J, j)[-self.w :], np.vstack([self.L, l_row])[-self.w :]
        self.steps += 1
        det, active, x_delta = 0.0, False, np.zeros(12)
        if self.steps > self.w:  # after the warm-up (LQR) of w steps
            det = float(np.linalg.det(self.L))
            if det >= self.threshold:
                active = True
                x_delta = np.linalg.pinv(self.L) @ self.J
                clip = np.abs(x_delta) > np.abs(e)
                x_delta[clip] = e[clip]
        tau_delta = self.smc.force(x12, x_delta) if active else np.zeros(6)
        tau_eps = -g.K @ (e - x_delta)
        self.tau_prev, self.e_prev = tau_delta + tau_eps, e
        return self.tau_prev, x_delta, e - x_delta, tau_delta, tau_eps, j, det, active


@pytest.fixture(scope="module")
def paper():
    scenario = paper_scenario("current", seed=0)
    vehicle = scenario.vehicle
    settings = ControlSettings.for_vehicle(vehicle, dt_s=scenario.dt_s)
    gains = solve_gains(VehicleDynamics(vehicle), settings)
    states = run(scenario, "coc-paper").columns(ERROR_COLUMNS)[:STEPS] + scenario.x_ref
    return scenario, settings, gains, states


def test_coc_is_the_references_expressions_bit_for_bit(paper):
    scenario, settings, gains, states = paper
    coc = make_controller("coc-paper", scenario.vehicle, settings, gains)
    reference = ShiftingWindowCOC(gains, settings, make_controller("smc", scenario.vehicle, settings))
    regimes = set()
    for x12 in states:
        out, expected = coc.step(x12, scenario.x_ref), reference.step(x12, scenario.x_ref)
        fields = (out.tau, out.x_delta, out.x_eps, out.tau_delta, out.tau_eps, out.j_k, out.det, out.active)
        for actual, wanted in zip(fields, expected, strict=True):
            np.testing.assert_array_equal(actual, wanted)
        regimes.add(out.active)
    assert regimes == {False, True}


def test_pinv_times_is_numpys_pinv_product_bit_for_bit():
    rng = np.random.default_rng(0)
    for k in range(200):
        # rank-deficient like COC's windows (rows of a 6-dimensional space), full rank, rectangular
        L = rng.normal(size=(12, 6)) @ rng.normal(size=(6, 12)) * 10.0 ** rng.integers(-30, 30)
        L = L if k % 3 else rng.normal(size=(12, 12 - k % 5))
        J = rng.normal(size=12) * 10.0 ** rng.integers(-5, 5)
        assert pinv_times(L, J).tobytes() == (np.linalg.pinv(L) @ J).tobytes()


def numpy_heading_frame(x12, setpoint, leash_m):
    """heading_frame in the array expressions it had before its float fast path."""
    c, s = math.cos(setpoint.yaw_rad), math.sin(setpoint.yaw_rad)
    x_h = np.array(x12, float)
    x, y = x_h[0], x_h[1]
    x_h[0], x_h[1] = c * x + s * y, c * y - s * x
    x_h[5] -= setpoint.yaw_rad
    ref_h = np.zeros(12)
    x, y = setpoint.pos_ned_m[0], setpoint.pos_ned_m[1]
    ref_h[:3] = c * x + s * y, c * y - s * x, setpoint.pos_ned_m[2]
    ref_h[setpoint.free] = x_h[setpoint.free]
    offset = ref_h[:3] - x_h[:3]
    distance = math.sqrt(offset @ offset)
    if distance > leash_m:
        ref_h[:3] = x_h[:3] + offset * (leash_m / distance)
    return x_h, ref_h


@pytest.mark.parametrize("leash_m", [1.0, 0.37, math.inf])
def test_heading_frame_leash_at_its_edge_is_the_numpy_expressions(leash_m):
    """Targets within a few ulp of the leash, where the float sum and numpy's dot may round apart: the same
    numbers to a few ulp (the leashed reference within 1e-15 m, the state exactly)."""
    rng = np.random.default_rng(1)
    for _ in range(2000):
        x12 = rng.normal(size=12)
        direction = rng.normal(size=3)
        if math.isfinite(leash_m):
            distance_m = leash_m * (1.0 + rng.integers(-8, 9) * 2.0**-52)
        else:
            distance_m = rng.uniform(0.0, 100.0)
        setpoint = Setpoint(x12[:3] + direction / np.linalg.norm(direction) * distance_m,
                            rng.uniform(-4, 4), HOLD_ALL, np.zeros(6))
        actual, expected = heading_frame(x12, setpoint, leash_m), numpy_heading_frame(x12, setpoint, leash_m)
        np.testing.assert_array_equal(actual[0], expected[0])
        np.testing.assert_allclose(actual[1], expected[1], rtol=0, atol=1e-15 * (1 + np.abs(x12[:3]).max()))
