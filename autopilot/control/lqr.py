"""Linear-quadratic regulator on the linearised hover model.

`continuous_lqr` solves the continuous-time algebraic Riccati equation, as the reference's MATLAB
`lqr(A, B, Q, R)` does with a scalar R expanded to R·I (docs/reference.md, the LQR gain); `discrete_lqr`
solves the discrete one on the exact zero-order-hold model, for control rates where the continuous gain is
no longer right.
"""

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

from autopilot.control.step import ZEROS_6, ZEROS_12, ControlStep, tracking_error


def continuous_lqr(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """K, P with P the CARE solution AᵀP + PA - PBR⁻¹BᵀP + Q = 0 and K = R⁻¹BᵀP, for J = ∫ xᵀQx + uᵀRu dt."""
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P), P


def zoh_discretize(A, B, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]."""
    n, m = B.shape
    Z = np.zeros((n + m, n + m))
    Z[:n, :n], Z[:n, n:] = A, B
    E = expm(Z * dt_s)
    return E[:n, :n], E[:n, n:]


def discrete_lqr(A, B, Q, R, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """K, P of the DARE on the ZOH model: K = (R + BdᵀPBd)⁻¹ BdᵀPAd, for Σ x_kᵀQx_k + u_kᵀRu_k."""
    Ad, Bd = zoh_discretize(A, B, dt_s)
    P = solve_discrete_are(Ad, Bd, Q, R)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad), P


class LQR:
    """τ = -K e."""

    name = "lqr"

    def __init__(self, K: np.ndarray):
        self.K = np.asarray(K, float)
        self._minus_K = -self.K  # once, not per step

    def reset(self) -> None:
        """LQR has no memory."""

    def applied(self, thrust_n: np.ndarray) -> None:
        """The thrust sent after a step: nothing to learn from it."""

    def step(self, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        e = tracking_error(x12, x_ref)
        tau = self._minus_K.dot(e)  # ndarray.dot: half the call cost of @ on a 6×12, the same bits
        return ControlStep(tau, ZEROS_12, e, ZEROS_6, tau)
