"""Thrust allocation: body wrench τ → per-thruster forces f with τ ≈ B f.

Unlimited thrusters get the minimum-norm solution f = B⁺τ. With limits, when B⁺τ leaves the box the
allocator solves the bounded least-squares problem min ‖W (B f - τ)‖ subject to f_min ≤ f ≤ f_max, which keeps
the commanded wrench as well as the thrusters allow (rather than clipping each thruster, which distorts it).
W normalises each axis by what the thrusters can give on it and weighs the moments ATTITUDE_PRIORITY times the
forces: when not everything fits, attitude goes first, as in ArduSub's mixer, because a vehicle that keeps its
attitude can still make up the position later, while one that rolls over cannot.
"""

import operator

import numpy as np
from scipy.optimize import lsq_linear

from sim.model.dynamics import VehicleDynamics
from sim.model.vehicle import Thrusters, VehicleModel

ATTITUDE_PRIORITY = 10.0


class Allocator:
    def __init__(self, thrusters: Thrusters):
        self.B = thrusters.allocation
        self.B_pinv = np.linalg.pinv(self.B)
        self.lo, self.hi = thrusters.min_thrust_n, thrusters.max_thrust_n
        self._lo_floats, self._hi_floats = self.lo.tolist(), self.hi.tolist()  # for the box check
        self.limited = thrusters.limited
        axis_authority = np.abs(self.B).sum(axis=1)  # wrench of all thrusters at 1 N, per axis
        priority = np.array([1.0, 1.0, 1.0, ATTITUDE_PRIORITY, ATTITUDE_PRIORITY, ATTITUDE_PRIORITY])
        self._W = priority / np.where(axis_authority > 0, axis_authority, 1.0)
        self._WB = self._W[:, None] * self.B

    def allocate(self, tau: np.ndarray) -> np.ndarray:
        """Thruster forces [N] for the body wrench tau (6,) [N, N·m]."""
        f = self.B_pinv.dot(tau)  # ndarray.dot: the bits of @ at a lower call cost
        if not self.limited:
            return f
        # The box check in floats: numpy's comparisons and reductions cost several times more on 8 values.
        f_n = f.tolist()
        if all(map(operator.le, self._lo_floats, f_n)) and all(map(operator.le, f_n, self._hi_floats)):
            return f
        return lsq_linear(self._WB, self._W * tau, bounds=(self.lo, self.hi), method="bvls").x


# Full stick on a vehicle with unlimited thrusters: the wrench that holds these speeds against its damping.
PILOT_FULL_SPEED_M_S = 1.0
PILOT_FULL_RATE_RAD_S = 0.5


def pilot_wrench_scale(vehicle: VehicleModel) -> np.ndarray:
    """Body wrench of full stick on each axis, (6,) [N, N·m].

    Limited thrusters: the largest wrench along each axis, in both directions, that the minimum-norm
    allocation gives within the thrusters' limits. Unlimited thrusters (paper-auv): the wrench that holds
    PILOT_FULL_SPEED_M_S (translation) or PILOT_FULL_RATE_RAD_S (rotation) against the vehicle's damping.
    """
    thrusters = vehicle.thrusters
    if not thrusters.limited:
        speed = np.array([PILOT_FULL_SPEED_M_S] * 3 + [PILOT_FULL_RATE_RAD_S] * 3)
        dyn = VehicleDynamics(vehicle)
        return np.array([(dyn.damping(nu) @ nu)[i] for i, nu in enumerate(np.diag(speed))])
    per_unit = np.linalg.pinv(thrusters.allocation)  # (n, 6): thrust per unit wrench on each axis
    hi, lo = thrusters.max_thrust_n[:, None], thrusters.min_thrust_n[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(per_unit > 0, hi / per_unit, lo / per_unit)  # +axis: f = t·per_unit within [lo, hi]
        down = np.where(per_unit > 0, -lo / per_unit, -hi / per_unit)  # -axis
    reach = np.where(np.abs(per_unit) > 1e-12, np.minimum(up, down), np.inf)
    return reach.min(axis=0)
