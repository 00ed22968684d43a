"""Fossen 6-DOF dynamics as pure functions of a `VehicleModel`:

    M_RB ν̇ + M_A ν̇_r + C_RB(ν) ν + C_A(ν_r) ν_r + D(ν_r) ν_r + g(η) = τ + τ_env     (Fossen 2021, eq. 10.1)

with M = M_RB + M_A, C(ν) from M (eq. 6.43), D(ν) = D_L + diag(d_q |ν|) and g(η) from the centres of
gravity and buoyancy (eq. 4.6). ν = [u, v, w, p, q, r] is the body FRD velocity, ν_r = ν − ν_c the velocity
relative to the water. `VehicleDynamics` caches the constant matrices of one vehicle: as arrays for the
matrix forms (C(ν), D(ν), g(η) as matrices and vectors) and as floats for the vector forms C(ν)ν, D(ν)ν,
g(η) and `nu_dot`, the hot paths of the plant and the controllers, where numpy's per-call cost on 3- and
6-vectors would dominate.
"""

import operator

import numpy as np

from sim.model.kinematics import skew
from sim.model.vehicle import VehicleModel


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


def restoring_from_down(weight_n: float, buoyancy_n: float, r_g_m, r_b_m, down_body) -> list[float]:
    """g(η) (Fossen eq. 4.6) in float arithmetic: gravity W and buoyancy B at r_g and r_b [m], body FRD
    [N, N·m], on the left side, from the NED down axis in body axes d = Rᵀ [0, 0, 1] (3 floats).

    With f_g = W d and f_b = -B d, g(η) = -[f_g + f_b; r_g × f_g + r_b × f_b], the cross products written out.
    """
    d1, d2, d3 = down_body
    g1, g2, g3 = weight_n * d1, weight_n * d2, weight_n * d3  # f_g
    minus_b = -buoyancy_n
    b1, b2, b3 = minus_b * d1, minus_b * d2, minus_b * d3  # f_b
    x1, x2, x3 = r_g_m
    y1, y2, y3 = r_b_m
    return [
        -(g1 + b1),
        -(g2 + b2),
        -(g3 + b3),
        -((x2 * g3 - x3 * g2) + (y2 * b3 - y3 * b2)),
        -((x3 * g1 - x1 * g3) + (y3 * b1 - y1 * b3)),
        -((x1 * g2 - x2 * g1) + (y1 * b2 - y2 * b1)),
    ]


def emerged_fraction(depth_m: float, hull_height_m: float) -> float:
    """The part of the hull above the surface (0 to 1) with CO at depth_m [m, NED z], the hull a vertical
    prism of hull_height_m centred on CO whatever the attitude: its buoyancy falls linearly as it emerges."""
    return min(max(0.5 - depth_m / hull_height_m, 0.0), 1.0)


class FloatMatrix:
    """A constant 6×6 matrix for products with 6 floats: its diagonal, plus its off-diagonal non-zeros.
    Fossen's matrices are mostly diagonal, and in float arithmetic only the entries there cost time."""

    __slots__ = ("_diag", "_off")

    @property
    def parts(self) -> tuple[tuple[float, ...], tuple[tuple[int, int, float], ...]]:
        """(the diagonal's 6 floats, the off-diagonal non-zeros as (row, column, value)), for kernels that
        write the product out."""
        return self._diag, self._off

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

    def __init__(self, vehicle: VehicleModel):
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
        # Float copies for the vector forms and `nu_dot`.
        self._Ms_rb = FloatMatrix(0.5 * (self._C_rb_source + self._C_rb_source.T))
        self._Ms_a = FloatMatrix(0.5 * (self._C_a_source + self._C_a_source.T))
        self._M_a_linear = FloatMatrix(np.hstack([self.M_a[:, :3], np.zeros((6, 3))]))  # on ν̇_c = [v̇_c; 0]
        self._D_lin = FloatMatrix(self.D_lin)
        self._D_lin_entries = self.D_lin.ravel().tolist()
        self._d_quad = tuple(float(x) for x in self.d_quad)
        self._M_inv = FloatMatrix(self.M_inv)
        self._quad_rate = tuple(float(x) for x in 2 * self.d_quad / np.diag(self.M))
        self._weight_n, self._buoyancy_n = float(vehicle.weight_n), float(vehicle.buoyancy_n)
        self._r_g_m, self._r_b_m = tuple(vehicle.r_g_m.tolist()), tuple(vehicle.r_b_m.tolist())
        self._net_weight_n = vehicle.weight_n - vehicle.buoyancy_n
        # Σ r × f of gravity and buoyancy = (W r_g - B r_b) × down_body.
        arm = vehicle.weight_n * vehicle.r_g_m - vehicle.buoyancy_n * vehicle.r_b_m
        self._restoring_arm = tuple(float(x) for x in arm)
        self.hull_height_m, self.surface_depth_m = vehicle.hull_height_m, vehicle.surface_depth_m

    def nu_dot_constants(self) -> tuple:
        """What `nu_dot` multiplies with, for kernels that write it out (`sim.model.rigid_body`): the
        `FloatMatrix` parts of M_s,RB, M_s,A, D_L, M⁻¹ and M_A on [v̇_c; 0]; d_q (6 floats); W r_g - B r_b (3
        floats); W - B; and for `surface_restoring`: B, the hull's height and its surface depth."""
        matrices = (self._Ms_rb, self._Ms_a, self._D_lin, self._M_inv, self._M_a_linear)
        surface = (self._buoyancy_n, self.hull_height_m, self.surface_depth_m)
        return (*(m.parts for m in matrices), self._d_quad, self._restoring_arm, self._net_weight_n, *surface)

    def surface_restoring(self, depth_m: float, down_body) -> list[float] | None:
        """What g(η) gains where the hull is out of the water, body FRD [N, N·m], with CO at depth_m [m] and
        the NED down axis in body axes (3 floats): the lost buoyancy L = B `emerged_fraction` no longer
        lifts, so g(η) = -[(W - B + L) d; (W r_g - B r_b) × d]. L is lost on CO's vertical, where the emerged
        part of the vertical prism has its centroid, so it takes nothing from B's righting moment (as a real
        ROV's float block, at the water line, keeps it upright). None when the hull is under water."""
        if depth_m >= self.surface_depth_m:
            return None
        lost = self._buoyancy_n * emerged_fraction(depth_m, self.hull_height_m)
        d1, d2, d3 = down_body
        return [-lost * d1, -lost * d2, -lost * d3, 0.0, 0.0, 0.0]

    def coriolis(self, nu: np.ndarray, nu_r: np.ndarray | None = None) -> np.ndarray:
        """C(ν) = C_RB(ν) + C_A(ν_r) [6×6] (`coriolis_from_mass` of each, in float arithmetic); ν_r defaults
        to ν (no current)."""
        nu = np.asarray(nu, float).tolist()
        nu_r = nu if nu_r is None else np.asarray(nu_r, float).tolist()
        return np.array(self._coriolis_entries(nu, nu_r)).reshape(6, 6)

    def coriolis_plus_damping(self, nu: np.ndarray) -> np.ndarray:
        """C(ν) + D(ν) [6×6] in still water (ν_r = ν): what the paper integrator freezes, built from floats
        in one go, to the bit the sum of `coriolis` and `damping`."""
        u, v, w, p, q, r = nu = np.asarray(nu, float).tolist()
        q1, q2, q3, q4, q5, q6 = self._d_quad
        entries = list(map(operator.add, self._coriolis_entries(nu, nu), self._D_lin_entries))
        # C(ν) is zero on the diagonal, so C + (D_L + diag(d_q |ν|)) = (C + D_L) + diag(d_q |ν|) there
        entries[0] += q1 * abs(u)
        entries[7] += q2 * abs(v)
        entries[14] += q3 * abs(w)
        entries[21] += q4 * abs(p)
        entries[28] += q5 * abs(q)
        entries[35] += q6 * abs(r)
        return np.array(entries).reshape(6, 6)

    def _coriolis_entries(self, nu, nu_r) -> list[float]:
        """C_RB(ν) + C_A(ν_r) row by row (36 floats) for 6 + 6 floats: [[0, -S(a)], [-S(a), -S(b)]] with
        [a; b] the sum of both symmetrised masses' momenta (Fossen eq. 6.43)."""
        a1, a2, a3, b1, b2, b3 = self._Ms_rb @ nu
        c1, c2, c3, e1, e2, e3 = self._Ms_a @ nu_r
        # -S(a_RB) - S(a_A) = -S(a_RB + a_A): the two matrices' sum entry by entry
        x, y, z, k, m, n = a1 + c1, a2 + c2, a3 + c3, b1 + e1, b2 + e2, b3 + e3
        return [
            *(0.0, 0.0, 0.0, 0.0, z, -y),
            *(0.0, 0.0, 0.0, -z, 0.0, x),
            *(0.0, 0.0, 0.0, y, -x, 0.0),
            *(0.0, z, -y, 0.0, n, -m),
            *(-z, 0.0, x, -n, 0.0, k),
            *(y, -x, 0.0, m, -k, 0.0),
        ]

    def coriolis_force(self, nu, current_body=(0.0, 0.0, 0.0)) -> list[float]:
        """C_RB(ν)ν + C_A(ν_r)ν_r [N, N·m] in float arithmetic, without building C(ν) (see `coriolis`).

        Parameters
        ----------
        nu : 6 floats, body FRD velocity ν [m/s, rad/s]
        current_body : 3 floats, water velocity in body axes v_c [m/s]; ν_r = ν - [v_c; 0] (the current is
            irrotational: ν_r has ν's angular rates ω)

        Notes
        -----
        C(ν)ν = [ω × a; v × a + ω × b] with [a; b] = M_s ν (M_s the symmetrised mass, Fossen eq. 6.43),
        once with M_RB and ν, once with M_A and ν_r (same ω).
        """
        u, v, w, p, q, r = nu
        uc, vc, wc = current_body
        ur, vr, wr = u - uc, v - vc, w - wc
        a1, a2, a3, b1, b2, b3 = self._Ms_rb @ nu
        c1, c2, c3, e1, e2, e3 = self._Ms_a @ (ur, vr, wr, p, q, r)
        ac1, ac2, ac3, be1, be2, be3 = a1 + c1, a2 + c2, a3 + c3, b1 + e1, b2 + e2, b3 + e3
        return [
            q * ac3 - r * ac2,
            r * ac1 - p * ac3,
            p * ac2 - q * ac1,
            v * a3 - w * a2 + vr * c3 - wr * c2 + q * be3 - r * be2,
            w * a1 - u * a3 + wr * c1 - ur * c3 + r * be1 - p * be3,
            u * a2 - v * a1 + ur * c2 - vr * c1 + p * be2 - q * be1,
        ]

    def damping(self, nu_r: np.ndarray) -> np.ndarray:
        """D(ν_r) = D_L + diag(d_q |ν_r|) [6×6]."""
        return self.D_lin + np.diag(self.d_quad * np.abs(nu_r))

    def damping_force(self, nu_r) -> list[float]:
        """D(ν_r)ν_r = D_L ν_r + d_q ⊙ |ν_r| ⊙ ν_r [N, N·m] for 6 floats ν_r [m/s, rad/s], in float
        arithmetic."""
        l1, l2, l3, l4, l5, l6 = self._D_lin @ nu_r
        q1, q2, q3, q4, q5, q6 = self._d_quad
        u, v, w, p, q, r = nu_r
        return [
            l1 + q1 * abs(u) * u,
            l2 + q2 * abs(v) * v,
            l3 + q3 * abs(w) * w,
            l4 + q4 * abs(p) * p,
            l5 + q5 * abs(q) * q,
            l6 + q6 * abs(r) * r,
        ]

    def restoring(self, R_body_to_ned: np.ndarray) -> np.ndarray:
        """g(η) (Fossen eq. 4.6) [N, N·m] for the rotation R body → NED (3×3)."""
        return np.array(self.restoring_force(R_body_to_ned[2].tolist()))

    def restoring_force(self, down_body) -> list[float]:
        """g(η) (Fossen eq. 4.6) [N, N·m] in float arithmetic, from the NED down axis in body axes
        Rᵀ [0, 0, 1] (3 floats): see `restoring_from_down`."""
        return restoring_from_down(self._weight_n, self._buoyancy_n, self._r_g_m, self._r_b_m, down_body)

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
        C_RB(ν)ν + C_A(ν_r)ν_r from `coriolis_force` (Fossen eq. 6.43; the current is irrotational). A current
        constant in NED changes in body axes as v̇_c = -ω × v_c = v_c × ω (Fossen eq. 10.5), so
        M_A ν̇_r = M_A ν̇ - M_A [v̇_c; 0].
        """
        u, v, w, p, q, r = nu
        uc, vc, wc = current_body
        ur, vr, wr = u - uc, v - vc, w - wc
        nu_r = (ur, vr, wr, p, q, r)
        cv1, cv2, cv3, cv4, cv5, cv6 = self.coriolis_force(nu, current_body)
        current_rate = (vc * r - wc * q, wc * p - uc * r, uc * q - vc * p, 0.0, 0.0, 0.0)  # [v_c × ω; 0]
        ma1, ma2, ma3, ma4, ma5, ma6 = self._M_a_linear @ current_rate
        dl1, dl2, dl3, dl4, dl5, dl6 = self._D_lin @ nu_r
        dq1, dq2, dq3, dq4, dq5, dq6 = self._d_quad
        d1, d2, d3 = down_body
        k1, k2, k3 = self._restoring_arm
        f = self._net_weight_n  # g(η) = -[(W - B) d; (W r_g - B r_b) × d], d = down_body
        t1, t2, t3, t4, t5, t6 = tau
        # τ + M_A [v̇_c; 0] - C_RB(ν)ν - C_A(ν_r)ν_r - D(ν_r)ν_r - g(η)
        rhs = (
            t1 + ma1 - cv1 - dl1 - dq1 * abs(ur) * ur + f * d1,
            t2 + ma2 - cv2 - dl2 - dq2 * abs(vr) * vr + f * d2,
            t3 + ma3 - cv3 - dl3 - dq3 * abs(wr) * wr + f * d3,
            t4 + ma4 - cv4 - dl4 - dq4 * abs(p) * p + (k2 * d3 - k3 * d2),
            t5 + ma5 - cv5 - dl5 - dq5 * abs(q) * q + (k3 * d1 - k1 * d3),
            t6 + ma6 - cv6 - dl6 - dq6 * abs(r) * r + (k1 * d2 - k2 * d1),
        )
        return self._M_inv @ rhs

    def current_wrench(self, nu, current_body) -> list[float]:
        """What a current adds to the wrench on the vehicle through the relative velocity, body FRD [N, N·m]:
        M (ν̇ - ν̇ in still water) at the same ν, attitude and τ, in float arithmetic. These are the terms of
        `nu_dot` that hold v_c: M_A [v̇_c; 0] - C_A(ν_r)ν_r + C_A(ν)ν - D(ν_r)ν_r + D(ν)ν (C_RB(ν)ν cancels).

        nu : 6 floats, body FRD velocity [m/s, rad/s]; current_body : 3 floats, Rᵀ v_c [m/s]
        """
        u, v, w, p, q, r = nu
        uc, vc, wc = current_body
        current_rate = (vc * r - wc * q, wc * p - uc * r, uc * q - vc * p, 0.0, 0.0, 0.0)  # [v_c × ω; 0]
        terms = zip(
            self._M_a_linear @ current_rate,
            self.coriolis_force(nu, current_body),
            self.coriolis_force(nu),
            self.damping_force((u - uc, v - vc, w - wc, p, q, r)),
            self.damping_force(nu),
            strict=True,
        )
        return [
            ma - c_current + c_still - d_current + d_still
            for ma, c_current, c_still, d_current, d_still in terms
        ]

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
