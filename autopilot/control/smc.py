"""Sliding-mode controller as the reference codes it (REFERENCE-IMPLEMENTATION S8.2).

Surface s = ẽ₁:₆ + c ν (ν the measured body velocity), and

    τ = C(ν)ν + D(ν)ν + g(η) - (M/c) J(η) ν - (M/c) ρ sgn(s)

from the nominal model, so that ṡ = -ρ sgn(s). sgn(0) = 0. With a boundary layer φ > 0, sgn(s) becomes the
saturation sat(s/φ), which removes the chattering at the price of a residual error of order φ.
"""

import numpy as np

from autopilot.control.step import ZEROS_6, ZEROS_12, ControlStep, tracking_error
from sim.dynamics import VehicleDynamics
from sim.kinematics import kinematics_matrix


class SMC:
    name = "smc"

    def __init__(self, dyn: VehicleDynamics, c: float = 2.5, rho: float = 0.2, boundary_layer: float = 0.0):
        self.dyn = dyn
        self.c, self.rho, self.boundary_layer = float(c), float(rho), float(boundary_layer)
        self._M_c = dyn.M / self.c

    def reset(self) -> None:
        """SMC has no memory."""

    def force(self, x12: np.ndarray, e_tilde: np.ndarray) -> np.ndarray:
        """τ_SMC for the state x12 and the error part ẽ it acts on (12,) [N, N·m]."""
        eta, nu = x12[:6], x12[6:]
        s = e_tilde[:6] + self.c * nu
        switch = np.clip(s / self.boundary_layer, -1.0, 1.0) if self.boundary_layer > 0 else np.sign(s)
        dyn, M_c = self.dyn, self._M_c
        J = kinematics_matrix(eta)
        return (
            dyn.coriolis(nu) @ nu
            + dyn.damping(nu) @ nu
            + dyn.restoring(J[:3, :3])  # J's upper block is R(Θ) body → NED
            - M_c @ (J @ nu)
            - M_c @ (self.rho * switch)
        )

    def step(self, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        e = tracking_error(x12, x_ref)
        tau = self.force(x12, e)
        return ControlStep(tau, e, ZEROS_12, tau, ZEROS_6)
