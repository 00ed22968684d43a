"""Fossen 6-DOF dynamics as pure functions of a `Vehicle`:

    M_RB ν̇ + M_A ν̇_r + C_RB(ν) ν + C_A(ν_r) ν_r + D(ν_r) ν_r + g(η) = τ + τ_env     (Fossen 2021, eq. 10.1)

with M = M_RB + M_A, C(ν) from M (eq. 6.43), D(ν) = D_L + diag(d_q |ν|) and g(η) from the centres of
gravity and buoyancy (eq. 4.6). ν = [u, v, w, p, q, r] is the body FRD velocity, ν_r = ν − ν_c the velocity
relative to the water. `VehicleDynamics` caches the constant matrices of one vehicle: as arrays for the
controllers (C(ν), D(ν), g(η) as matrices and vectors) and as floats for `nu_dot`, the plant's hot path,
where numpy's per-call cost on 3- and 6-vectors would dominate.
"""

import operator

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
    """g(η) (Fossen eq. 4.6): gravity and buoyancy at r_g and r_b, body FRD [N, N·m], on the left side."""
    down_body = R_body_to_ned[2, :]  # Rᵀ [0, 0, 1]
    f_g = vehicle.weight_n * down_body
    f_b = -vehicle.buoyancy_n * down_body
    return -np.concatenate([f_g + f_b, np.cross(vehicle.r_g_m, f_g) + np.cross(vehicle.r_b_m, f_b)])


class _FloatMatrix:
    """A constant 6×6 matrix for products with 6 floats: its diagonal, plus its off-diagonal non-zeros.
    Fossen's matrices are mostly diagonal, and in float arithmetic only the entries there cost time."""

    __slots__ = ("_diag", "_off")

    def __init__(self, matrix: np.ndarray):
        self._diag = tuple(float(x) for x in np.diag(matrix))
        off = matrix - np.diag(np.diag(matrix))
        self._off = tuple((int(i), int(j), float(off[i, j])) for i, j in zip(*np.nonzero(off), strict=True))

    def __matmul__(self, x) -> list[float]:
        d0, d1, d2, d3, d4, d5 = self._diag
        x0, x1, x2, x3, x4, x5 = x
        y = [d0 * x0, d1 * x1, d2 * x2, d3 * x3, d4 * x4, d5 * x5]
        for i, j, m in self._off:
            y[i] += m * x[j]
        return y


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
        # The fastest decay rate of the linear damping, ρ(M⁻¹ D_L) [1/s]: how stiff the plant is at rest.
        self.linear_stiffness_1_s = float(np.max(np.abs(np.linalg.eigvals(self.M_inv @ self.D_lin))))
        # Float copies for `nu_dot`.
        self._Ms_rb = _FloatMatrix(0.5 * (self._C_rb_source + self._C_rb_source.T))
        self._Ms_a = _FloatMatrix(0.5 * (self._C_a_source + self._C_a_source.T))
        self._M_a_linear = _FloatMatrix(np.hstack([self.M_a[:, :3], np.zeros((6, 3))]))  # on ν̇_c = [v̇_c; 0]
        self._D_lin = _FloatMatrix(self.D_lin)
        self._d_quad = tuple(float(x) for x in self.d_quad)
        self._M_inv = _FloatMatrix(self.M_inv)
        self._quad_rate = tuple(float(x) for x in 2 * self.d_quad / np.diag(self.M))
        self._net_weight_n = vehicle.weight_n - vehicle.buoyancy_n
        # Σ r × f of gravity and buoyancy = (W r_g - B r_b) × down_body.
        arm = vehicle.weight_n * vehicle.r_g_m - vehicle.buoyancy_n * vehicle.r_b_m
        self._restoring_arm = tuple(float(x) for x in arm)

    def coriolis(self, nu: np.ndarray, nu_r: np.ndarray | None = None) -> np.ndarray:
        """C(ν) = C_RB(ν) + C_A(ν_r) [6×6]; ν_r defaults to ν (no current)."""
        nu_r = nu if nu_r is None else nu_r
        return coriolis_from_mass(self._C_rb_source, nu) + coriolis_from_mass(self._C_a_source, nu_r)

    def damping(self, nu_r: np.ndarray) -> np.ndarray:
        """D(ν_r) = D_L + diag(d_q |ν_r|) [6×6]."""
        return self.D_lin + np.diag(self.d_quad * np.abs(nu_r))

    def restoring(self, R_body_to_ned: np.ndarray) -> np.ndarray:
        return restoring_forces(self.vehicle, R_body_to_ned)

    def stiffness_1_s(self, nu_r) -> float:
        """Estimate of the fastest decay rate of the damping at ν_r [1/s]: the linear part's exact spectral
        radius plus the diagonal estimate max_i 2 d_q,i |ν_r,i| / M_ii of the quadratic part's Jacobian. An
        explicit integrator needs steps well below its inverse."""
        return self.linear_stiffness_1_s + max(map(operator.mul, self._quad_rate, map(abs, nu_r)))

    def nu_dot(self, nu, down_body, current_body, tau) -> list[float]:
        """ν̇ of M_RB ν̇ + M_A ν̇_r + C_RB(ν)ν + C_A(ν_r)ν_r + D(ν_r)ν_r + g = τ, in float arithmetic.

        Parameters
        ----------
        nu : 6 floats, body FRD velocity [m/s, rad/s]
        down_body : 3 floats, the NED down axis in body axes Rᵀ[0, 0, 1] (sets g(η))
        current_body : 3 floats, water velocity in body axes Rᵀ v_c [m/s], v_c constant in NED (irrotational)
        tau : 6 floats, total generalised force in body FRD [N, N·m]

        Returns
        -------
        list of 6 floats, ν̇ [m/s², rad/s²].

        Notes
        -----
        C(ν)ν = [ω × a; v × a + ω × b] with [a; b] = M_s ν (M_s the symmetrised mass, Fossen eq. 6.43),
        once with M_RB and ν, once with M_A and ν_r (same ω: the current is irrotational). A current
        constant in NED changes in body axes as v̇_c = -ω × v_c = v_c × ω (Fossen eq. 10.5), so
        M_A ν̇_r = M_A ν̇ - M_A [v̇_c; 0].
        """
        u, v, w, p, q, r = nu
        uc, vc, wc = current_body
        ur, vr, wr = u - uc, v - vc, w - wc
        nu_r = (ur, vr, wr, p, q, r)
        a1, a2, a3, b1, b2, b3 = self._Ms_rb @ nu
        c1, c2, c3, e1, e2, e3 = self._Ms_a @ nu_r
        ac1, ac2, ac3, be1, be2, be3 = a1 + c1, a2 + c2, a3 + c3, b1 + e1, b2 + e2, b3 + e3
        current_rate = (vc * r - wc * q, wc * p - uc * r, uc * q - vc * p, 0.0, 0.0, 0.0)  # [v_c × ω; 0]
        ma1, ma2, ma3, ma4, ma5, ma6 = self._M_a_linear @ current_rate
        dl1, dl2, dl3, dl4, dl5, dl6 = self._D_lin @ nu_r
        dq1, dq2, dq3, dq4, dq5, dq6 = self._d_quad
        d1, d2, d3 = down_body
        k1, k2, k3 = self._restoring_arm
        f = self._net_weight_n  # g(η) = -[(W - B) d; (W r_g - B r_b) × d], d = down_body
        t1, t2, t3, t4, t5, t6 = tau
        # τ + M_A [v̇_c; 0] - C_RB(ν)ν - C_A(ν_r)ν_r - D(ν_r)ν_r - g(η), C(ν)ν = [ω × a; v × a + ω × b]
        rhs = (
            t1 + ma1 - (q * ac3 - r * ac2) - dl1 - dq1 * abs(ur) * ur + f * d1,
            t2 + ma2 - (r * ac1 - p * ac3) - dl2 - dq2 * abs(vr) * vr + f * d2,
            t3 + ma3 - (p * ac2 - q * ac1) - dl3 - dq3 * abs(wr) * wr + f * d3,
            t4 + ma4 - (v * a3 - w * a2 + vr * c3 - wr * c2 + q * be3 - r * be2) - dl4 - dq4 * abs(p) * p
            + (k2 * d3 - k3 * d2),
            t5 + ma5 - (w * a1 - u * a3 + wr * c1 - ur * c3 + r * be1 - p * be3) - dl5 - dq5 * abs(q) * q
            + (k3 * d1 - k1 * d3),
            t6 + ma6 - (u * a2 - v * a1 + ur * c2 - vr * c1 + p * be2 - q * be1) - dl6 - dq6 * abs(r) * r
            + (k1 * d2 - k2 * d1),
        )
        return self._M_inv @ rhs

    def acceleration(
        self,
        nu: np.ndarray,
        R_body_to_ned: np.ndarray,
        tau: np.ndarray,
        current_ned_m_s: np.ndarray | None = None,
    ) -> np.ndarray:
        """ν̇ [m/s², rad/s²] (see `nu_dot`) for arrays: R body → NED, τ (6,) [N, N·m], current in NED [m/s]."""
        current_body = [0.0] * 3 if current_ned_m_s is None else (R_body_to_ned.T @ current_ned_m_s).tolist()
        nu, tau = np.asarray(nu, float).tolist(), np.asarray(tau, float).tolist()
        return np.array(self.nu_dot(nu, R_body_to_ned[2].tolist(), current_body, tau))
