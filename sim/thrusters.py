"""Thruster bank: from commanded to produced thrust (saturation, ESC table and deadband, first-order lag).

Commands and outputs are per-thruster forces in N along each thruster's direction; `Thrusters.allocation`
turns them into the body wrench.
"""

import math

import numpy as np

from sim.vehicle import Thrusters

NEUTRAL_PWM_US = 1500.0


class ThrusterBank:
    """Stateful thruster model of one vehicle (the lag is its only state)."""

    def __init__(self, thrusters: Thrusters):
        self.thrusters = thrusters
        self.thrust_n = np.zeros(thrusters.count)
        has_table = thrusters.pwm_us.size > 0
        self._table = has_table
        if has_table:
            lo, hi = thrusters.pwm_thrust_n.min(), thrusters.pwm_thrust_n.max()
            self._lo = np.maximum(thrusters.min_thrust_n, lo)
            self._hi = np.minimum(thrusters.max_thrust_n, hi)
        else:
            self._lo, self._hi = thrusters.min_thrust_n, thrusters.max_thrust_n

    def reset(self) -> None:
        self.thrust_n = np.zeros(self.thrusters.count)

    def static_thrust(self, command_n: np.ndarray) -> np.ndarray:
        """Steady-state thrust for a command: saturated, and through the ESC table with its deadband."""
        thrust = np.clip(command_n, self._lo, self._hi)
        if self._table:
            thrust = pwm_to_thrust(self.thrusters, thrust_to_pwm(self.thrusters, thrust))
        return thrust

    def step(self, command_n: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance the lag by dt_s under a held command; returns the thrust produced at the end [N]."""
        target = self.static_thrust(command_n)
        T = self.thrusters.time_constant_s
        if T <= 0:
            self.thrust_n = target
        else:  # exact zero-order-hold discretisation of T ḟ = target - f
            self.thrust_n = target + math.exp(-dt_s / T) * (self.thrust_n - target)
        return self.thrust_n


def pwm_to_thrust(thrusters: Thrusters, pwm_us: np.ndarray) -> np.ndarray:
    """Thrust [N] of the ESC table at pwm_us; zero inside the deadband around 1500 µs."""
    thrust = np.interp(pwm_us, thrusters.pwm_us, thrusters.pwm_thrust_n)
    return np.where(np.abs(np.asarray(pwm_us) - NEUTRAL_PWM_US) <= thrusters.deadband_us, 0.0, thrust)


def thrust_to_pwm(thrusters: Thrusters, thrust_n: np.ndarray) -> np.ndarray:
    """PWM [µs] that produces thrust_n: the inverse of the table's monotone branches, 1500 for zero.

    Positive thrust maps above the deadband, negative below it, so the inverse is monotone in thrust.
    """
    pwm, f = thrusters.pwm_us, thrusters.pwm_thrust_n
    up = pwm > NEUTRAL_PWM_US + thrusters.deadband_us
    down = pwm < NEUTRAL_PWM_US - thrusters.deadband_us
    thrust_n = np.asarray(thrust_n, float)
    pos = np.interp(thrust_n, f[up], pwm[up])
    neg = np.interp(thrust_n, f[down], pwm[down])
    # Continuous through the deadband: tiny thrusts map to its edges.
    return np.where(thrust_n > 0, pos, np.where(thrust_n < 0, neg, NEUTRAL_PWM_US))
