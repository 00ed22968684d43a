"""What every controller step returns: the generalised force and the internals behind it."""

import math
from dataclasses import dataclass, field

import numpy as np


def _read_only_zeros(n: int) -> np.ndarray:
    z = np.zeros(n)
    z.flags.writeable = False
    return z


# The parts a controller does not have (LQR's x_δ, SMC's x_ε, …): shared, read-only, not allocated per step.
ZEROS_6, ZEROS_12 = _read_only_zeros(6), _read_only_zeros(12)


@dataclass
class ControlStep:
    """One controller step (body FRD, SI).

    tau : (6,) commanded generalised force [X, Y, Z, K, M, N] [N, N·m]
    x_delta, x_eps : (12,) the error split into the disturbance part (handled by SMC) and the hovering part
        (handled by LQR); x_delta + x_eps = e
    tau_delta, tau_eps : (6,) the two sub-controllers' forces, tau = tau_delta + tau_eps
    j_k : the COC transition cost J_k (0 for other controllers)
    det : det(L_window) of COC's separation (0 for other controllers and in warm-up)
    active : whether COC's disturbance branch (Φ) is on
    disturbance : (6,) `coc`'s estimate d̂ of the disturbance wrench [N, N·m] (zero for other controllers)
    weight : (6,) `coc`'s per-axis activation w ∈ [0, 1], how much of d̂ it uses (zero for others)
    """

    tau: np.ndarray
    x_delta: np.ndarray
    x_eps: np.ndarray
    tau_delta: np.ndarray
    tau_eps: np.ndarray
    j_k: float = 0.0
    det: float = 0.0
    active: bool = False
    disturbance: np.ndarray = field(default_factory=lambda: ZEROS_6)  # the shared zeros, not a copy
    weight: np.ndarray = field(default_factory=lambda: ZEROS_6)


def tracking_error(x12: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """e = x - x_ref on the 12-state (float arrays (12,)), with the three angle errors wrapped to [-π, π)."""
    e = x12 - x_ref
    # wrapped as sim.model.kinematics.wrap_angle wraps a float (the same bits), inline: on 3 angles numpy's
    # calls, or three function calls, would cost more than the arithmetic
    pi, two_pi = math.pi, 2 * math.pi
    phi, theta, psi = e.item(3), e.item(4), e.item(5)
    e[3], e[4], e[5] = (phi + pi) % two_pi - pi, (theta + pi) % two_pi - pi, (psi + pi) % two_pi - pi
    return e
