"""The nonlinear integrator's model and steps: ẋ of x = [p_ned (3), q (4), ν (6)], RK4 and exponential RK4.

ṗ = R(q) v (Fossen eq. 2.72), q̇ = ½ q ⊗ [0, ω] (eq. 2.86) and ν̇ of `VehicleDynamics.nu_dot` (eq. 10.1)
with the current in body axes (and near the surface g(η) with `VehicleDynamics.surface_restoring`), written
out in plain float arithmetic with the vehicle's constants bound once:
a step makes no lists or arrays per stage, only its floats (numpy's per-call cost on 3- and 6-vectors, and
Python's on small lists, would dominate). The rounding differs from `nu_dot`'s (other groupings of the same
sums), nothing else.
"""

import math

import numpy as np
from scipy.linalg import expm

from sim.model.dynamics import VehicleDynamics, emerged_fraction
from sim.model.kinematics import rotation_from_quat


def _plus_off(y, off, x) -> list[float]:
    """y + the off-diagonal part of a `FloatMatrix` times x (6 floats each)."""
    y = list(y)
    for i, j, m in off:
        y[i] += m * x[j]
    return y


class RigidBody:
    """The float model of one vehicle's dynamics (`derivative_function`), its classical RK4 step (`rk4`) and
    its exponential RK4 step for stiff linear damping (`exponential_rk4`)."""

    def __init__(self, dyn: VehicleDynamics):
        self.dynamics = dyn
        self._bind = _derivative_binder(dyn.nu_dot_constants())
        self._exponential: dict[float, _ExponentialOperators] = {}  # by sub-step

    def rk4(self, x, tau, current_ned, h: float, substeps: int) -> list[float]:
        """x (13 floats) after `substeps` classical RK4 steps of h [s] under the wrench tau (6 floats, body
        FRD [N, N·m]) and the current (3 floats, NED [m/s], or None: still water), the quaternion
        renormalised after each."""
        f = self.derivative_function(tau, current_ned)
        px, py, pz, qw, qx, qy, qz, u, v, w, p, q, r = x
        half, sixth = 0.5 * h, h / 6.0
        for _ in range(substeps):
            a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13 = f(pz, qw, qx, qy, qz, u, v, w, p, q, r)
            b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13 = f(
                pz + half * a3, qw + half * a4, qx + half * a5, qy + half * a6, qz + half * a7, u + half * a8,
                v + half * a9, w + half * a10, p + half * a11, q + half * a12, r + half * a13,
            )  # fmt: skip
            c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13 = f(
                pz + half * b3, qw + half * b4, qx + half * b5, qy + half * b6, qz + half * b7, u + half * b8,
                v + half * b9, w + half * b10, p + half * b11, q + half * b12, r + half * b13,
            )  # fmt: skip
            d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11, d12, d13 = f(
                pz + h * c3, qw + h * c4, qx + h * c5, qy + h * c6, qz + h * c7, u + h * c8,
                v + h * c9, w + h * c10, p + h * c11, q + h * c12, r + h * c13,
            )  # fmt: skip
            px += sixth * (a1 + 2.0 * (b1 + c1) + d1)
            py += sixth * (a2 + 2.0 * (b2 + c2) + d2)
            pz += sixth * (a3 + 2.0 * (b3 + c3) + d3)
            qw += sixth * (a4 + 2.0 * (b4 + c4) + d4)
            qx += sixth * (a5 + 2.0 * (b5 + c5) + d5)
            qy += sixth * (a6 + 2.0 * (b6 + c6) + d6)
            qz += sixth * (a7 + 2.0 * (b7 + c7) + d7)
            u += sixth * (a8 + 2.0 * (b8 + c8) + d8)
            v += sixth * (a9 + 2.0 * (b9 + c9) + d9)
            w += sixth * (a10 + 2.0 * (b10 + c10) + d10)
            p += sixth * (a11 + 2.0 * (b11 + c11) + d11)
            q += sixth * (a12 + 2.0 * (b12 + c12) + d12)
            r += sixth * (a13 + 2.0 * (b13 + c13) + d13)
            n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
        return [px, py, pz, qw, qx, qy, qz, u, v, w, p, q, r]

    def exponential_rk4(self, x, tau, current_ned, steps_s) -> list[float]:
        """x (13 floats) after sub-steps of steps_s [s] as `rk4` takes them, with the linear damping
        integrated exactly: ETDRK4 (Cox & Matthews 2002) on ẋ = L x + N(x), L = [[0, K₀], [0, -M⁻¹D_L]] with
        K₀ the kinematics [[R(q₀), 0], [0, ½Ξ(q₀)]] at the sub-step's start (q̇ = ½Ξ(q)ω) and N(x) = ẋ - L x
        the rest, so neither the damping's fast modes nor the position and attitude they move limit h."""
        f = self.derivative_function(tau, current_ned)

        def rest(u, L):
            return np.array(f(*u[2:].tolist())) - L @ u

        u = np.array(x, float)
        k0 = np.zeros((7, 6))
        for h in steps_s:
            qw, qx, qy, qz = u[3:7].tolist()
            k0[:3, :3] = rotation_from_quat((qw, qx, qy, qz))
            k0[3:, 3:] = 0.5 * np.array([[-qx, -qy, -qz], [qw, -qz, qy], [qz, qw, -qx], [-qy, qx, qw]])
            L, E, E2, Q, F1, F2, F3 = self._exponential_operators(h).with_kinematics(k0)
            n_u = rest(u, L)
            e2_u = E2 @ u
            a = e2_u + Q @ n_u
            n_a = rest(a, L)
            b = e2_u + Q @ n_a
            n_b = rest(b, L)
            c = E2 @ a + Q @ (2.0 * n_b - n_u)
            n_c = rest(c, L)
            u = E @ u + F1 @ n_u + F2 @ (n_a + n_b) + F3 @ n_c
            u[3:7] /= math.sqrt(u[3:7] @ u[3:7])
        return u.tolist()

    def _exponential_operators(self, h: float) -> "_ExponentialOperators":
        ops = self._exponential.get(h)
        if ops is None:
            ops = self._exponential[h] = _ExponentialOperators(self.dynamics, h)
        return ops

    def derivative_function(self, tau, current_ned):
        """f(z, qw, qx, qy, qz, u, v, w, p, q, r) → ẋ (13 floats) under the held wrench tau (6 floats, body
        FRD [N, N·m]) and current (3 floats, NED [m/s], or None: still water); of p_ned only the depth z
        [m] counts, and only where the hull meets the surface."""
        return self._bind(tau, current_ned)


class _ExponentialOperators:
    """ETDRK4's operators for the sub-step h: the φ-functions of Z h = -M⁻¹D_L h (6×6), and the 13×13
    operators on [p, q, ν] they make with the kinematics K₀ (7×6).

    For L = [[0, K₀], [0, Z]], Lⁿ = [[0, K₀Zⁿ⁻¹], [0, Zⁿ]], so
    φ_k(Lh) = [[I/k!, K₀ h φ_{k+1}(Zh)], [0, φ_k(Zh)]]: the exponentials are taken once per vehicle and
    sub-step, only K₀ changes from sub-step to sub-step.
    """

    def __init__(self, dyn: VehicleDynamics, h: float):
        z = -dyn.M_inv @ dyn.D_lin
        p0, p1, p2, p3, p4 = phi_functions(z * h, 4)
        q0, q1, q2 = phi_functions(z * h / 2, 2)
        # (top-left scale, top-right 6×6 before K₀, bottom-right 6×6) of L, e^{Lh}, e^{Lh/2}, (h/2)φ₁(Lh/2),
        # and the weights of N_u, N_a + N_b, N_c: h(φ₁ - 3φ₂ + 4φ₃), 2h(φ₂ - 2φ₃), h(4φ₃ - φ₂) of Lh
        blocks = [
            (0.0, np.eye(6), z),
            (1.0, h * p1, p0),
            (1.0, h / 2 * q1, q0),
            (h / 2, (h / 2) ** 2 * q2, h / 2 * q1),
            (h / 6, h * h * (p2 - 3 * p3 + 4 * p4), h * (p1 - 3 * p2 + 4 * p3)),
            (h / 3, 2 * h * h * (p3 - 2 * p4), 2 * h * (p2 - 2 * p3)),
            (h / 6, h * h * (4 * p4 - p3), h * (4 * p3 - p2)),
        ]
        self._templates = []
        for scale, _, bottom in blocks:
            template = np.zeros((13, 13))
            template[:7, :7] = scale * np.eye(7)
            template[7:, 7:] = bottom
            self._templates.append(template)
        self._tops = np.hstack([top for _, top, _ in blocks])  # 6 × 42

    def with_kinematics(self, k0: np.ndarray) -> list[np.ndarray]:
        """L, e^{Lh}, e^{Lh/2}, (h/2)φ₁(Lh/2) and the three weights, for the kinematics K₀ (7×6)."""
        tops = k0 @ self._tops
        ops = []
        for i, template in enumerate(self._templates):
            op = template.copy()
            op[:7, 7:] = tops[:, 6 * i : 6 * i + 6]
            ops.append(op)
        return ops


def _derivative_binder(constants):
    """bind(tau, current_ned) → the derivative f of `RigidBody.derivative_function`, the vehicle's constants
    (`VehicleDynamics.nu_dot_constants`) unpacked once."""
    ms_rb, ms_a, d_lin, m_inv, m_a_linear, d_quad, arm, fw, buoyancy, hull_m, surface_m = constants
    (rb1, rb2, rb3, rb4, rb5, rb6), rb_off = ms_rb
    (ad1, ad2, ad3, ad4, ad5, ad6), a_off = ms_a
    (dl1, dl2, dl3, dl4, dl5, dl6), dl_off = d_lin
    (mi1, mi2, mi3, mi4, mi5, mi6), mi_off = m_inv
    (ma1, ma2, ma3, _, _, _), ma_off = m_a_linear
    dq1, dq2, dq3, dq4, dq5, dq6 = d_quad
    k1, k2, k3 = arm

    def bind(tau, current_ned):
        t1, t2, t3, t4, t5, t6 = tau
        still = current_ned is None
        cn, ce, cd = (0.0, 0.0, 0.0) if still else current_ned

        def f(pz, qw, qx, qy, qz, u, v, w, p, q, r):
            # R(q) body → NED (Fossen eq. 2.72); its last row is the NED down axis in body axes
            xx, yy, zz = qx * qx, qy * qy, qz * qz
            xy, xz, yz, wx, wy, wz = qx * qy, qx * qz, qy * qz, qw * qx, qw * qy, qw * qz
            r11 = 1 - 2 * (yy + zz)
            r12 = 2 * (xy - wz)
            r13 = 2 * (xz + wy)
            r21 = 2 * (xy + wz)
            r22 = 1 - 2 * (xx + zz)
            r23 = 2 * (yz - wx)
            r31 = 2 * (xz - wy)
            r32 = 2 * (yz + wx)
            r33 = 1 - 2 * (xx + yy)
            if still:
                ur = u
                vr = v
                wr = w
                m1 = m2 = m3 = m4 = m5 = m6 = 0.0
            else:
                uc = r11 * cn + r21 * ce + r31 * cd  # v_c in body axes, Rᵀ v_c
                vc = r12 * cn + r22 * ce + r32 * cd
                wc = r13 * cn + r23 * ce + r33 * cd
                ur = u - uc
                vr = v - vc
                wr = w - wc
                # M_A [v̇_c; 0], v̇_c = v_c × ω (Fossen eq. 10.5)
                x1 = vc * r - wc * q
                x2 = wc * p - uc * r
                x3 = uc * q - vc * p
                m1 = ma1 * x1
                m2 = ma2 * x2
                m3 = ma3 * x3
                m4 = m5 = m6 = 0.0
                if ma_off:
                    m1, m2, m3, m4, m5, m6 = _plus_off(
                        (m1, m2, m3, m4, m5, m6), ma_off, (x1, x2, x3, 0, 0, 0)
                    )
            # [a; b] = M_s,RB ν, [c; e] = M_s,A ν_r, s = [a + c; b + e] (Fossen eq. 6.43)
            a1 = rb1 * u
            a2 = rb2 * v
            a3 = rb3 * w
            b1 = rb4 * p
            b2 = rb5 * q
            b3 = rb6 * r
            if rb_off:
                a1, a2, a3, b1, b2, b3 = _plus_off((a1, a2, a3, b1, b2, b3), rb_off, (u, v, w, p, q, r))
            c1 = ad1 * ur
            c2 = ad2 * vr
            c3 = ad3 * wr
            e1 = ad4 * p
            e2 = ad5 * q
            e3 = ad6 * r
            if a_off:
                c1, c2, c3, e1, e2, e3 = _plus_off((c1, c2, c3, e1, e2, e3), a_off, (ur, vr, wr, p, q, r))
            s1 = a1 + c1
            s2 = a2 + c2
            s3 = a3 + c3
            s4 = b1 + e1
            s5 = b2 + e2
            s6 = b3 + e3
            l1 = dl1 * ur
            l2 = dl2 * vr
            l3 = dl3 * wr
            l4 = dl4 * p
            l5 = dl5 * q
            l6 = dl6 * r
            if dl_off:
                l1, l2, l3, l4, l5, l6 = _plus_off((l1, l2, l3, l4, l5, l6), dl_off, (ur, vr, wr, p, q, r))
            # τ + M_A [v̇_c; 0] - C_RB(ν)ν - C_A(ν_r)ν_r - D(ν_r)ν_r - g(η), with
            # C(ν)ν = [ω × s; v × a + v_r × c + ω × [b + e]] and g(η) = -[(W - B) d; (W r_g - B r_b) × d]
            h1 = t1 + m1 - (q * s3 - r * s2) - l1 - dq1 * abs(ur) * ur + fw * r31
            h2 = t2 + m2 - (r * s1 - p * s3) - l2 - dq2 * abs(vr) * vr + fw * r32
            h3 = t3 + m3 - (p * s2 - q * s1) - l3 - dq3 * abs(wr) * wr + fw * r33
            h4 = t4 + m4 - (v * a3 - w * a2 + vr * c3 - wr * c2 + q * s6 - r * s5) - l4 - dq4 * abs(p) * p
            h5 = t5 + m5 - (w * a1 - u * a3 + wr * c1 - ur * c3 + r * s4 - p * s6) - l5 - dq5 * abs(q) * q
            h6 = t6 + m6 - (u * a2 - v * a1 + ur * c2 - vr * c1 + p * s5 - q * s4) - l6 - dq6 * abs(r) * r
            h4 += k2 * r33 - k3 * r32
            h5 += k3 * r31 - k1 * r33
            h6 += k1 * r32 - k2 * r31
            if pz < surface_m:  # the hull's top is out: L = B·emerged no longer lifts, on CO's vertical
                lost = buoyancy * emerged_fraction(pz, hull_m)
                h1 += lost * r31
                h2 += lost * r32
                h3 += lost * r33
            if mi_off:
                h = h1, h2, h3, h4, h5, h6
                n1, n2, n3, n4, n5, n6 = _plus_off(
                    (mi1 * h1, mi2 * h2, mi3 * h3, mi4 * h4, mi5 * h5, mi6 * h6), mi_off, h
                )
            else:
                n1, n2, n3, n4, n5, n6 = mi1 * h1, mi2 * h2, mi3 * h3, mi4 * h4, mi5 * h5, mi6 * h6
            return (
                r11 * u + r12 * v + r13 * w,
                r21 * u + r22 * v + r23 * w,
                r31 * u + r32 * v + r33 * w,
                0.5 * (-qx * p - qy * q - qz * r),
                0.5 * (qw * p - qz * q + qy * r),
                0.5 * (qz * p + qw * q - qx * r),
                0.5 * (-qy * p + qx * q + qw * r),
                n1, n2, n3, n4, n5, n6,
            )  # fmt: skip

        return f

    return bind


def phi_functions(z: np.ndarray, count: int) -> list[np.ndarray]:
    """φ_0(Z) … φ_count(Z) of a square matrix Z, φ_0 = e^Z and φ_k(Z) = Σ_n Zⁿ / (n + k)!, all from one
    exponential: expm of [[Z, I, 0 …], [0, 0, I …], …, [0 … 0]] has them as its first block row."""
    n = len(z)
    w = np.zeros(((count + 1) * n, (count + 1) * n))
    w[:n, :n] = z
    for k in range(count):
        w[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    top = expm(w)[:n]
    return [top[:, k * n : (k + 1) * n] for k in range(count + 1)]
