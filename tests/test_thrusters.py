"""The thruster model: T200 table and deadband, ArduSub's PWM mapping, saturation, the first-order lag."""

import dataclasses
import math

import numpy as np
import pytest

from sim.model.thrusters import ThrusterBank, pwm_to_thrust, thrust_to_pwm
from sim.model.vehicle import load_vehicle

T200 = load_vehicle("bluerov2-heavy").thrusters
IDEAL = load_vehicle("paper-auv").thrusters

# Blue Robotics T200 at 16 V (Sept. 2019 data): full reverse, neutral, full forward.
T200_1100_US_N, T200_1900_US_N = -39.908, 51.436


def test_ardusub_pwm_range_on_the_t200_table():
    pwm, thrust = [1100.0, 1500.0, 1900.0], [T200_1100_US_N, 0.0, T200_1900_US_N]
    np.testing.assert_allclose(pwm_to_thrust(T200, pwm), thrust)
    np.testing.assert_allclose(thrust_to_pwm(T200, thrust), pwm)
    # Pulses beyond ArduSub's 1100-1900 µs range, and thrusts beyond the table, are clamped to it.
    np.testing.assert_allclose(pwm_to_thrust(T200, [1000.0, 2000.0]), [T200_1100_US_N, T200_1900_US_N])
    np.testing.assert_allclose(thrust_to_pwm(T200, [-100.0, 100.0]), [1100.0, 1900.0])


def test_deadband_produces_nothing_and_its_edges_are_continuous():
    """The measured zero-thrust band is 1472-1528 µs; outside it the table rises from zero without a jump."""
    assert T200.deadband_us == 28.0
    np.testing.assert_array_equal(pwm_to_thrust(T200, np.arange(1472.0, 1528.5, 0.5)), 0.0)
    assert pwm_to_thrust(T200, 1529.0) == pytest.approx(0.756 / 12, rel=1e-9)  # 1528 → 0, 1540 → 0.756 N
    assert pwm_to_thrust(T200, 1471.0) == pytest.approx(-0.667 / 12, rel=1e-9)  # 1460 → -0.667, 1472 → 0 N
    assert pwm_to_thrust(T200, 1600.0) == pytest.approx(5.916)  # a table row, unchanged


def test_inverse_is_monotone_and_leaves_the_deadband_for_any_nonzero_thrust():
    thrust = np.linspace(-45.0, 55.0, 2001)
    pwm = thrust_to_pwm(T200, thrust)
    assert np.all(np.diff(pwm) >= 0)
    within_table = (thrust > T200_1100_US_N) & (thrust < T200_1900_US_N) & (thrust != 0)
    assert np.all(np.diff(pwm[within_table & (thrust > 0)]) > 0)
    assert np.all(np.diff(pwm[within_table & (thrust < 0)]) > 0)
    assert np.all(pwm[thrust > 0] >= 1528.0) and np.all(pwm[thrust < 0] <= 1472.0)
    assert thrust_to_pwm(T200, 1e-9) == pytest.approx(1528.0)
    assert thrust_to_pwm(T200, -1e-9) == pytest.approx(1472.0)


def test_round_trip_thrust_pwm_thrust_outside_the_deadband():
    thrust = np.concatenate([np.linspace(T200_1100_US_N, -0.01, 500), np.linspace(0.01, T200_1900_US_N, 500)])
    round_trip = pwm_to_thrust(T200, thrust_to_pwm(T200, thrust))
    np.testing.assert_allclose(round_trip, thrust, rtol=1e-12, atol=1e-12)
    pwm = np.concatenate([np.linspace(1100.0, 1471.0, 300), np.linspace(1529.0, 1900.0, 300)])
    np.testing.assert_allclose(thrust_to_pwm(T200, pwm_to_thrust(T200, pwm)), pwm, rtol=1e-12)


def test_ideal_thrusters_use_ardusubs_linear_mapping():
    """No ESC table (paper-auv): pwm = 1500 + 400 thrust / rating, clamped to 1100-1900 µs."""
    rating = IDEAL.rating_n[0]
    thrust = rating * np.array([-1.0, -0.25, 0.0, 0.5, 1.0, 3.0, -3.0, 0.1])
    np.testing.assert_allclose(thrust_to_pwm(IDEAL, thrust), [1100, 1400, 1500, 1700, 1900, 1900, 1100, 1540])
    round_trip = pwm_to_thrust(IDEAL, thrust_to_pwm(IDEAL, thrust))
    np.testing.assert_allclose(round_trip, np.clip(thrust, -rating, rating))


def test_saturation_to_the_preset_limits():
    bank = ThrusterBank(T200)
    command = np.array([-100.0, -39.9, -10.0, 0.0, 10.0, 51.4, 100.0, 60.0])
    expected = [-39.9, -39.9, -10.0, 0.0, 10.0, 51.4, 51.4, 51.4]
    np.testing.assert_allclose(bank.static_thrust(command), expected)


def test_first_order_lag_is_exact_whatever_the_step():
    """A step command f*: f(t) = f*(1 - e^{-t/T}), and the held thrust of each step has the impulse of f over
    it, ∫₀ᵗ f = f*(t - T(1 - e^{-t/T})), whether the time is cut in 1 or 50 steps."""
    T, target, t_end = T200.time_constant_s, 30.0, 0.5
    assert T == 0.1
    command = np.full(8, target)
    for steps in (1, 7, 50):
        bank = ThrusterBank(T200)
        dt = t_end / steps
        impulse = sum(bank.step(command, dt) * dt for _ in range(steps))
        np.testing.assert_allclose(bank.thrust_n, target * (1 - math.exp(-t_end / T)), rtol=1e-12)
        np.testing.assert_allclose(impulse, target * (t_end - T * (1 - math.exp(-t_end / T))), rtol=1e-12)


def test_no_lag_means_the_saturated_command():
    bank = ThrusterBank(dataclasses.replace(T200, time_constant_s=0.0))
    np.testing.assert_allclose(bank.step(np.full(8, 70.0), 0.02), 51.4)
