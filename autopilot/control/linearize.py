"""The nominal model used by the controllers, and its linearisation about the hover point.

f(x, τ) = [J(η) ν ; M⁻¹(τ - w(η) - C(ν)ν - D(ν)ν - g(η))] on the 12-state x = [η; ν] (η with zyx Euler
angles), from the vehicle preset's Fossen model (`sim.model.dynamics`). w(η) is the reference's current term
for a design current d* (docs/reference.md, the linearisation): w_i = κ_i y_i² with κ the preset's
current_drag_n_per_m2_s2 and y = J(η)⁻¹ [d*; 0; 0; 0], or, with
`paper_power_quirk`, the element-wise power κ_i^(2 y_i) that the authors' symbolic code evaluated (it adds
attitude → force coupling to A, and so changes K; needed to match their `data.mat`).
"""

import numpy as np

from sim.model.dynamics import VehicleDynamics
from sim.model.kinematics import kinematics_matrix, rotation_from_euler


def nominal_derivative(
    dyn: VehicleDynamics,
    x: np.ndarray,
    tau: np.ndarray,
    design_current_ned_m_s: np.ndarray | None = None,
    paper_power_quirk: bool = False,
) -> np.ndarray:
    """ẋ of the nominal model at state x (12,) under τ (6,) [N, N·m]."""
    eta, nu = x[:6], x[6:]
    R = rotation_from_euler(*eta[3:])
    w = np.zeros(6)
    if design_current_ned_m_s is not None:
        y, kappa = R.T @ design_current_ned_m_s, dyn.vehicle.current_drag_n_per_m2_s2
        w[:3] = kappa ** (2 * y) if paper_power_quirk else kappa * y**2
    nu_dot = dyn.M_inv @ (tau - w - dyn.coriolis(nu) @ nu - dyn.damping(nu) @ nu - dyn.restoring(R))
    return np.concatenate([kinematics_matrix(eta) @ nu, nu_dot])


def linearize(
    dyn: VehicleDynamics,
    x_ref: np.ndarray,
    design_current_ned_m_s: np.ndarray | None = None,
    paper_power_quirk: bool = False,
    step: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time Jacobians A = ∂f/∂x (12×12), B = ∂f/∂τ (12×6) at (x_ref, τ = 0), central diff.."""
    if design_current_ned_m_s is not None and dyn.vehicle.current_drag_n_per_m2_s2 is None:
        raise ValueError(f"a design current needs current_drag_n_per_m2_s2 in the preset; {dyn.vehicle.name} "
                         "has none")
    args = (design_current_ned_m_s, paper_power_quirk)
    tau0 = np.zeros(6)
    A = np.zeros((12, 12))
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = step
        forward = nominal_derivative(dyn, x_ref + dx, tau0, *args)
        backward = nominal_derivative(dyn, x_ref - dx, tau0, *args)
        A[:, j] = (forward - backward) / (2 * step)
    B = np.vstack([np.zeros((6, 6)), dyn.M_inv])  # f is affine in τ
    return A, B
