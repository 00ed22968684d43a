"""Fossen 6-DOF dynamics as pure functions of a `Vehicle`:

    M ν̇_r + C(ν_r) ν_r + D(ν_r) ν_r + g(η) = τ + τ_env          (Fossen 2021, eq. 6.3 / 10.1)

with M = M_RB + M_A, C(ν) from M (eq. 6.43), D(ν) = D_L + diag(d_q |ν|) and g(η) from the centres of gravity and
buoyancy (eq. 4.6). ν = [u, v, w, p, q, r] is the body FRD velocity, ν_r = ν − ν_c the velocity relative to the
water. `VehicleDynamics` caches the constant matrices of one vehicle.
"""

import numpy as np

from sim.kinematics import skew
from sim.vehicle import Vehicle


def coriolis_from_mass(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(ν) = [[0, -S(M11 ν1 + M12 ν2)], [-S(M11 ν1 + M12 ν2), -S(M21 ν1 + M22 ν2)]] (Fossen eq. 6.43).

    The skew-symmetric form is valid for any 6×6 M (symmetrised first), so νᵀ C(ν) ν = 0.
    """
    Ms = 0.5 * (M + M.T)
    a = Ms[:3, :3] @ nu[:3] + Ms[:3, 3:] @ nu[3:]
    b = Ms[3:, :3] @ nu[:3] + Ms[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -skew(a)
    C[3:, :3] = -skew(a)
    C[3:, 3:] = -skew(b)
    return C


def restoring_forces(vehicle: Vehicle, R_body_to_ned: np.ndarray) -> np.ndarray:
    """g(η) (Fossen eq. 4.6): gravity and buoyancy at r_g and r_b, in body FRD [N, N·m], moved to the left side."""
    down_body = R_body_to_ned[2, :]  # Rᵀ [0, 0, 1]
    f_g = vehicle.weight_n * down_body
    f_b = -vehicle.buoyancy_n * down_body
    return -np.concatenate([f_g + f_b, np.cross(vehicle.r_g_m, f_g) + np.cross(vehicle.r_b_m, f_b)])


class VehicleDynamics:
    """The matrices of Fossen's model for one vehicle, constant parts computed once."""

    def __init__(self, vehicle: Vehicle):
        self.vehicle = vehicle
        self.M = vehicle.mass_matrix
        self.M_inv = np.linalg.inv(self.M)
        self.M_rb = vehicle.mass_rb
        self.M_a = vehicle.added_mass
        if vehicle.coriolis == "diagonal":
            # The paper's code builds C_RB (without z_g terms) and C_A from the diagonals only.
            self._C_rb_source, self._C_a_source = np.diag(np.diag(self.M_rb)), np.diag(np.diag(self.M_a))
        elif vehicle.coriolis == "fossen":
            self._C_rb_source, self._C_a_source = self.M_rb, self.M_a
        else:
            raise ValueError(f"coriolis must be 'fossen' or 'diagonal', not {vehicle.coriolis!r}")
        self.D_lin = vehicle.linear_damping
        self.d_quad = vehicle.quadratic_damping

    def coriolis(self, nu: np.ndarray, nu_r: np.ndarray | None = None) -> np.ndarray:
        """C(ν) = C_RB(ν) + C_A(ν_r) [6×6]; ν_r defaults to ν (no current)."""
        nu_r = nu if nu_r is None else nu_r
        return coriolis_from_mass(self._C_rb_source, nu) + coriolis_from_mass(self._C_a_source, nu_r)

    def damping(self, nu_r: np.ndarray) -> np.ndarray:
        """D(ν_r) = D_L + diag(d_q |ν_r|) [6×6]."""
        return self.D_lin + np.diag(self.d_quad * np.abs(nu_r))

    def restoring(self, R_body_to_ned: np.ndarray) -> np.ndarray:
        return restoring_forces(self.vehicle, R_body_to_ned)

    def acceleration(
        self,
        nu: np.ndarray,
        R_body_to_ned: np.ndarray,
        tau: np.ndarray,
        current_ned_m_s: np.ndarray | None = None,
    ) -> np.ndarray:
        """ν̇ of M_RB ν̇ + M_A ν̇_r + C_RB(ν)ν + C_A(ν_r)ν_r + D(ν_r)ν_r + g = τ for an irrotational current.

        The current is constant in NED, so ν̇_c = [-ω × ν_c, 0] in body axes (Fossen eq. 10.5).
        tau : (6,) total generalised force in body FRD (thrusters plus environment) [N, N·m].
        """
        if current_ned_m_s is None:
            nu_r = nu
            rhs = tau - self.coriolis(nu) @ nu - self.damping(nu) @ nu
        else:
            nu_c = np.concatenate([R_body_to_ned.T @ current_ned_m_s, np.zeros(3)])
            nu_r = nu - nu_c
            nu_c_dot = np.concatenate([-np.cross(nu[3:], nu_c[:3]), np.zeros(3)])
            rhs = (
                tau
                - coriolis_from_mass(self._C_rb_source, nu) @ nu
                - coriolis_from_mass(self._C_a_source, nu_r) @ nu_r
                - self.damping(nu_r) @ nu_r
                + self.M_a @ nu_c_dot
            )
        return self.M_inv @ (rhs - self.restoring(R_body_to_ned))
