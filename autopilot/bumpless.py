"""The active controller, switched without a bump: its output crossfades from the previous controller's.

Pure: time is the sim's `time_usec` given to each step.
"""

import dataclasses

import numpy as np

from autopilot.control import ControlSettings, ControlStep, make_controller, solve_gains
from sim.model.dynamics import VehicleDynamics
from sim.model.vehicle import VehicleModel
from sim.wire.names import CONTROLLERS

PROBE_X12 = np.full(12, 0.1)  # a small error every controller must answer with a finite force
MIXED_FIELDS = ("tau", "x_delta", "x_eps", "tau_delta", "tau_eps")  # the ControlStep fields that add up


def controllers_for(vehicle: VehicleModel, settings: ControlSettings) -> dict:
    """Every controller of CONTROLLERS for `settings`, by name, fresh.

    Raises ValueError (or TypeError) unless Q ≥ 0, R > 0, the gains solve, and every controller answers a
    small error with a finite force: settings that pass serve any later switch of controller.
    """
    if not (np.all(np.asarray(settings.q_diag, float) >= 0) and settings.r_weight > 0):
        raise ValueError("Q must be ≥ 0 and R > 0")
    with np.errstate(all="ignore"):
        gains = solve_gains(VehicleDynamics(vehicle), settings)
        controllers = {name: make_controller(name, vehicle, settings, gains) for name in CONTROLLERS}
        for controller in controllers.values():
            if not np.all(np.isfinite(controller.step(PROBE_X12, np.zeros(12)).tau)):
                raise ValueError(f"{controller.name} gives a non-finite force")
            controller.reset()  # forget the probe
    return controllers


class BumplessController:
    """The active controller; after `switch`, its output crossfades from the previous one's.

    During the crossfade both controllers run on the same errors (so the new one's memory fills with real
    data) and the summable ControlStep fields are mixed (1 - α)·old + α·new, α rising from 0 at the first
    step after the switch to 1 after blend_s of sim time; J_k, det and active are the new controller's.
    """

    def __init__(self, controller):
        self.controller = controller
        self._previous = None
        self._blend_s = 0.0
        self._start_usec: int | None = None

    def switch(self, controller, blend_s: float) -> None:
        """Make `controller` the active one, crossfading over blend_s [s of sim time] (0: at once)."""
        self._previous = self.controller if blend_s > 0 else None
        self.controller, self._blend_s, self._start_usec = controller, float(blend_s), None

    def reset(self) -> None:
        """Forget the controller's memory and any crossfade."""
        self.controller.reset()
        self._previous = None

    def applied(self, thrust_n: np.ndarray) -> None:
        """Tell the controllers that ran (both during a crossfade) the thrust [N] sent after a step."""
        self.controller.applied(thrust_n)
        if self._previous is not None:
            self._previous.applied(thrust_n)

    def step(self, time_usec: int, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        """The controller's step on x12 (12,) toward x_ref (12,), crossfaded during a switch."""
        new = self.controller.step(x12, x_ref)
        if self._previous is None:
            return new
        old = self._previous.step(x12, x_ref)
        if self._start_usec is None:
            self._start_usec = time_usec
        alpha = (time_usec - self._start_usec) * 1e-6 / self._blend_s
        if alpha >= 1.0:
            self._previous = None
            return new
        mix = {f: (1.0 - alpha) * getattr(old, f) + alpha * getattr(new, f) for f in MIXED_FIELDS}
        return dataclasses.replace(new, **mix)
