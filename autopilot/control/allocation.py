"""Thrust allocation: body wrench τ → per-thruster forces f with τ ≈ B f.

Unlimited thrusters get the minimum-norm solution f = B⁺τ. With limits, when B⁺τ leaves the box the
allocator solves the bounded least-squares problem min ‖B f - τ‖ subject to f_min ≤ f ≤ f_max, which keeps the
commanded wrench as well as the thrusters allow (rather than clipping each thruster, which distorts it).
"""

import numpy as np
from scipy.optimize import lsq_linear

from sim.vehicle import Thrusters


class Allocator:
    def __init__(self, thrusters: Thrusters):
        self.B = thrusters.allocation
        self.B_pinv = np.linalg.pinv(self.B)
        self.lo, self.hi = thrusters.min_thrust_n, thrusters.max_thrust_n
        self.limited = thrusters.limited

    def allocate(self, tau: np.ndarray) -> np.ndarray:
        """Thruster forces [N] for the body wrench tau (6,) [N, N·m]."""
        f = self.B_pinv @ tau
        if not self.limited or (np.all(f >= self.lo) and np.all(f <= self.hi)):
            return f
        return lsq_linear(self.B, tau, bounds=(self.lo, self.hi), method="bvls").x
