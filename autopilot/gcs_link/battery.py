"""The simulated battery that BATTERY_STATUS and SYS_STATUS report: the vehicle preset's `[battery]` pack
(`sim.model.vehicle.BatterySpec`) drained by the thrusters, or none.

Current rises with each thruster's normalised command |thrust / rating| along the preset's power curve, plus
the electronics' idle draw; the voltage sags linearly with the charge used. A preset without a `[battery]`
table has no battery monitor, and the link reports what ArduPilot does with BATT_MONITOR = 0 (`NO_BATTERY`).
"""

from typing import NamedTuple

import numpy as np

from sim.model.vehicle import BatterySpec


class Reading(NamedTuple):
    """SYS_STATUS's battery fields: voltage_battery [mV], current_battery [cA], battery_remaining [%]."""

    voltage_mv: int
    current_ca: int
    remaining_pct: int


# ArduPilot with no battery monitor (GCS_MAVLINK::send_sys_status: AP_BattMonitor::gcs_voltage is 0 without an
# instance, the current and remaining -1 as "not sent"); it then sends no BATTERY_STATUS at all.
NO_BATTERY = Reading(0, -1, -1)


class Battery:
    """Charge state of the simulated pack `spec`; `update` drains it up to a sim time."""

    def __init__(self, spec: BatterySpec):
        self.spec = spec
        self.consumed_mah = 0.0
        self.current_a = spec.idle_current_a
        self._time_usec: int | None = None

    def update(self, time_usec: int, thrust_n: np.ndarray, rating_n: np.ndarray) -> None:
        """Drain the current of the thruster commands thrust_n [N] (ratings rating_n [N]) from the last update
        to sim time time_usec (a time going backwards, a sim restart, drains nothing)."""
        s = self.spec
        dt_s = 0.0 if self._time_usec is None else max(time_usec - self._time_usec, 0) * 1e-6
        self._time_usec = time_usec
        load = np.minimum(np.abs(np.asarray(thrust_n) / rating_n) ** s.current_exponent, 1.0)
        self.current_a = s.idle_current_a + s.full_thrust_current_a * float(load.sum())
        self.consumed_mah = min(self.consumed_mah + self.current_a * dt_s / 3.6, s.capacity_mah)

    @property
    def remaining_pct(self) -> int:
        return round(100.0 * (1.0 - self.consumed_mah / self.spec.capacity_mah))

    @property
    def voltage_v(self) -> float:
        s = self.spec
        left = 1.0 - self.consumed_mah / s.capacity_mah
        return s.empty_voltage_v + (s.full_voltage_v - s.empty_voltage_v) * left

    @property
    def reading(self) -> Reading:
        return Reading(round(self.voltage_v * 1000), round(self.current_a * 100), self.remaining_pct)
