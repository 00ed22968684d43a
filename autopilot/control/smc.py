"""Sliding-mode controller as the reference codes it (docs/reference.md, the SMC).

Surface s = ẽ₁:₆ + c ν (ν the measured body velocity), and

    τ = C(ν)ν + D(ν)ν + g(η) - (M/c) J(η) ν - (M/c) ρ sgn(s)

from the nominal model, so that ṡ = -ρ sgn(s). sgn(0) = 0. With a boundary layer φ > 0, sgn(s) becomes the
saturation sat(s/φ), which removes the chattering at the price of a residual error of order φ.

The law is evaluated in float arithmetic, from the model's vector forms (C(ν)ν, D(ν)ν, g(η) and J(η)ν without
building the matrices): numpy's per-call cost on 6-vectors would dominate.
"""

import numpy as np

from autopilot.control.step import ZEROS_6, ZEROS_12, ControlStep, tracking_error
from sim.model.dynamics import FloatMatrix, VehicleDynamics
from sim.model.kinematics import down_axis_from_euler, eta_dot


def _sgn(x: float) -> float:
    """sgn(x) ∈ {-1, 0, 1} with sgn(0) = 0, NaN for NaN (as np.sign)."""
    return float((x > 0.0) - (x < 0.0)) if x == x else x


def sat(x: float) -> float:
    """x clipped to [-1, 1], NaN for NaN (as np.clip)."""
    return -1.0 if x < -1.0 else 1.0 if x > 1.0 else x


class SMC:
    name = "smc"

    def __init__(self, dyn: VehicleDynamics, c: float = 2.5, rho: float = 0.2, boundary_layer: float = 0.0):
        self.dyn = dyn
        self.c, self.rho, self.boundary_layer = float(c), float(rho), float(boundary_layer)
        self._M_c = FloatMatrix(dyn.M / self.c)

    def reset(self) -> None:
        """SMC has no memory."""

    def applied(self, thrust_n: np.ndarray) -> None:
        """The thrust sent after a step: nothing to learn from it."""

    def force(self, x12: np.ndarray, e_tilde: np.ndarray) -> np.ndarray:
        """τ_SMC for the state x12 and the error part ẽ it acts on (12,) [N, N·m]."""
        x = x12.tolist()
        eta, nu = x[:6], x[6:]
        u, v, w, p, q, r = nu
        e1, e2, e3, e4, e5, e6 = e_tilde.tolist()[:6]
        c, rho, layer = self.c, self.rho, self.boundary_layer
        s = (e1 + c * u, e2 + c * v, e3 + c * w, e4 + c * p, e5 + c * q, e6 + c * r)
        sw1, sw2, sw3, sw4, sw5, sw6 = [sat(si / layer) for si in s] if layer > 0 else map(_sgn, s)
        j1, j2, j3, j4, j5, j6 = eta_dot(eta, nu)  # J(η) ν
        # (M/c) J(η) ν + (M/c) ρ sgn(s), as one product
        k1, k2, k3, k4, k5, k6 = self._M_c @ (
            j1 + rho * sw1,
            j2 + rho * sw2,
            j3 + rho * sw3,
            j4 + rho * sw4,
            j5 + rho * sw5,
            j6 + rho * sw6,
        )
        dyn = self.dyn
        c1, c2, c3, c4, c5, c6 = dyn.coriolis_force(nu)  # C(ν) ν
        d1, d2, d3, d4, d5, d6 = dyn.damping_force(nu)  # D(ν) ν
        g1, g2, g3, g4, g5, g6 = dyn.restoring_force(down_axis_from_euler(eta[3], eta[4]))  # g(η)
        return np.array(
            [
                c1 + d1 + g1 - k1,
                c2 + d2 + g2 - k2,
                c3 + d3 + g3 - k3,
                c4 + d4 + g4 - k4,
                c5 + d5 + g5 - k5,
                c6 + d6 + g6 - k6,
            ]
        )

    def step(self, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        e = tracking_error(x12, x_ref)
        tau = self.force(x12, e)
        return ControlStep(tau, e, ZEROS_12, tau, ZEROS_6)
