"""A simulated battery for BATTERY_STATUS and SYS_STATUS: a 4S pack drained by the thrusters.

Current rises with each thruster's normalised command as a T200 does at 16 V (about 17 A at full thrust, with
a 3/2-power curve) plus the electronics' idle draw; the voltage sags linearly with the charge used.
"""

import numpy as np

CAPACITY_MAH = 18000.0  # Blue Robotics 14.8 V 18 Ah Li-ion pack
FULL_V, EMPTY_V = 16.8, 13.6
IDLE_A = 0.6
FULL_THRUST_A = 17.0


class Battery:
    """Charge state of the simulated pack; `update` drains it up to a sim time."""

    def __init__(self):
        self.consumed_mah = 0.0
        self.current_a = IDLE_A
        self._time_usec: int | None = None

    def update(self, time_usec: int, thrust_n: np.ndarray, rating_n: np.ndarray) -> None:
        """Drain the current of the thruster commands thrust_n [N] (ratings rating_n [N]) from the last update
        to sim time time_usec (a time going backwards, a sim restart, drains nothing)."""
        dt_s = 0.0 if self._time_usec is None else max(time_usec - self._time_usec, 0) * 1e-6
        self._time_usec = time_usec
        load = np.minimum(np.abs(np.asarray(thrust_n) / rating_n) ** 1.5, 1.0)
        self.current_a = IDLE_A + FULL_THRUST_A * float(load.sum())
        self.consumed_mah = min(self.consumed_mah + self.current_a * dt_s / 3.6, CAPACITY_MAH)

    @property
    def remaining_pct(self) -> int:
        return round(100.0 * (1.0 - self.consumed_mah / CAPACITY_MAH))

    @property
    def voltage_v(self) -> float:
        return EMPTY_V + (FULL_V - EMPTY_V) * (1.0 - self.consumed_mah / CAPACITY_MAH)
