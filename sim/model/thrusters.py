"""Thruster bank: from commanded to produced thrust (saturation, first-order lag), and the ESC's PWM mapping.

Commands and outputs are per-thruster forces in N along each thruster's direction; `Thrusters.allocation`
turns them into the body wrench.

The commands on the HIL link are thrusts, and the autopilot turns a thrust into the ESC's pulse width with
the inverse of the ESC table (`thrust_to_pwm`, what it reports in SERVO_OUTPUT_RAW). The table
(`pwm_to_thrust`) is continuous and exactly zero over the deadband, so every thrust within the table's range
has a pulse width that produces it: zero thrust is neutral (1500 µs), any other thrust lies outside the band,
and a pulse width inside the band produces nothing, as a real ESC. The steady thrust of a command is therefore
the command saturated to the limits; the lag is the thruster's only dynamics.
"""

import math

import numpy as np

from sim.model.vehicle import NEUTRAL_PWM_US, Thrusters

PWM_MIN_US, PWM_MAX_US = 1100.0, 1900.0  # ArduSub's motor range (MOT_PWM_MIN/MAX, Blue Robotics Basic ESC)


class ThrusterBank:
    """Stateful thruster model of one vehicle: saturation, and a first-order lag T ḟ = f_cmd - f each."""

    def __init__(self, thrusters: Thrusters):
        self.thrusters = thrusters
        self.thrust_n = np.zeros(thrusters.count)
        self._lo, self._hi = thrusters.min_thrust_n, thrusters.max_thrust_n
        if thrusters.pwm_us.size > 0:  # nothing beyond what the ESC table can produce
            self._lo = np.maximum(self._lo, thrusters.pwm_thrust_n[0])
            self._hi = np.minimum(self._hi, thrusters.pwm_thrust_n[-1])

    def reset(self) -> None:
        self.thrust_n = np.zeros(self.thrusters.count)

    def static_thrust(self, command_n: np.ndarray) -> np.ndarray:
        """Steady-state thrust [N] for a command [N]: saturated to the limits and the ESC table's range."""
        return np.minimum(np.maximum(command_n, self._lo), self._hi)  # np.clip's per-call cost is twice this

    def step(self, command_n: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance the lag by dt_s under a held command; returns the thrust averaged over the step [N].

        The lag is discretised exactly (zero-order hold): f(t) = f* + e^{-t/T} (f₀ - f*). Its mean over the
        step, f* + (T/dt)(1 - e^{-dt/T})(f₀ - f*), is the constant force with the same impulse, which is what
        the plant holds over the step. `thrust_n` keeps the thrust at the end of the step.
        """
        target = self.static_thrust(command_n)
        T = self.thrusters.time_constant_s
        if T <= 0:
            self.thrust_n = target
            return target
        decay = math.exp(-dt_s / T)
        mean_decay = -math.expm1(-dt_s / T) * T / dt_s if dt_s > 0 else 1.0
        gap = self.thrust_n - target
        self.thrust_n = target + decay * gap
        return target + mean_decay * gap


def pwm_to_thrust(thrusters: Thrusters, pwm_us: np.ndarray) -> np.ndarray:
    """Thrust [N] an ESC produces at pwm_us [µs], clamped to 1100-1900 µs; zero inside the deadband.

    With an ESC table, linear interpolation in it; without one (ideal thrusters), ArduSub's linear mapping
    thrust = rating_n (pwm - 1500) / 400.
    """
    pwm_us = np.clip(pwm_us, PWM_MIN_US, PWM_MAX_US)
    if thrusters.pwm_us.size == 0:
        return thrusters.rating_n * (pwm_us - NEUTRAL_PWM_US) / (PWM_MAX_US - NEUTRAL_PWM_US)
    return np.interp(pwm_us, thrusters.pwm_us, thrusters.pwm_thrust_n)


def thrust_to_pwm(thrusters: Thrusters, thrust_n: np.ndarray) -> np.ndarray:
    """Pulse width [µs] that makes thrust_n [N]: monotone in thrust, 1500 for zero, within 1100-1900 µs.

    With an ESC table, the inverse of its two strictly monotone branches: positive thrust maps above the
    deadband, negative below it. Without one, ArduSub's linear mapping 1500 + 400 thrust / rating_n.
    """
    thrust_n = np.asarray(thrust_n, float)
    if thrusters.pwm_us.size == 0:
        pwm = NEUTRAL_PWM_US + (PWM_MAX_US - NEUTRAL_PWM_US) * thrust_n / thrusters.rating_n
        return np.clip(pwm, PWM_MIN_US, PWM_MAX_US)
    pwm, f = thrusters.pwm_us, thrusters.pwm_thrust_n
    up = pwm >= NEUTRAL_PWM_US + thrusters.deadband_us
    down = pwm <= NEUTRAL_PWM_US - thrusters.deadband_us
    forward = np.interp(thrust_n, f[up], pwm[up])
    reverse = np.interp(thrust_n, f[down], pwm[down])
    return np.where(thrust_n > 0, forward, np.where(thrust_n < 0, reverse, NEUTRAL_PWM_US))
