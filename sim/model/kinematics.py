"""Rigid-body kinematics: rotations, Euler angles and unit quaternions (world NED, body FRD).

Equation numbers refer to T. I. Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
2nd ed., Wiley 2021 (chapter 2). Quaternions are scalar-first, q = [η, ε1, ε2, ε3], and rotate body → NED.
Euler angles are zyx (roll φ, pitch θ, yaw ψ) in rad and appear only as inputs and outputs.
"""

import math

import numpy as np


def skew(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(a) with S(a) b = a × b (Fossen eq. 2.10)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _rotation_rows(phi: float, theta: float, psi: float) -> tuple[tuple[float, float, float], ...]:
    """The three rows of R_zyx(φ, θ, ψ) (Fossen eq. 2.31) as floats."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return (
        (cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        (spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        (-sth, cth * sphi, cth * cphi),
    )


def rotation_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body → NED rotation R_zyx(φ, θ, ψ) (Fossen eq. 2.31)."""
    return np.array(_rotation_rows(phi, theta, psi))


def down_axis_from_euler(phi: float, theta: float) -> tuple[float, float, float]:
    """The NED down axis in body axes, Rᵀ [0, 0, 1] = [-sin θ, cos θ sin φ, cos θ cos φ]: the last row of
    R_zyx (Fossen eq. 2.31), as floats."""
    cth = math.cos(theta)
    return (-math.sin(theta), cth * math.sin(phi), cth * math.cos(phi))


def _euler_rate_rows(phi: float, theta: float) -> tuple[tuple[float, float, float], ...]:
    """The three rows of T(φ, θ) (Fossen eq. 2.41) as floats."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return ((1.0, sphi * tth, cphi * tth), (0.0, cphi, -sphi), (0.0, sphi / cth, cphi / cth))


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """T(φ, θ) mapping body rates [p, q, r] to Euler-angle rates (Fossen eq. 2.41); singular at θ = ±90°."""
    return np.array(_euler_rate_rows(phi, theta))


def kinematics_matrix(eta) -> np.ndarray:
    """J(η) = blkdiag(R(Θ), T(Θ)) of η̇ = J(η) ν, for η = [x, y, z, φ, θ, ψ] (Fossen eq. 2.53)."""
    _, _, _, phi, theta, psi = eta
    (r11, r12, r13), (r21, r22, r23), (r31, r32, r33) = _rotation_rows(float(phi), float(theta), float(psi))
    (t11, t12, t13), (t21, t22, t23), (t31, t32, t33) = _euler_rate_rows(float(phi), float(theta))
    # one flat list: numpy reads it in half the time of nested rows
    return np.array(
        [
            *(r11, r12, r13, 0.0, 0.0, 0.0),
            *(r21, r22, r23, 0.0, 0.0, 0.0),
            *(r31, r32, r33, 0.0, 0.0, 0.0),
            *(0.0, 0.0, 0.0, t11, t12, t13),
            *(0.0, 0.0, 0.0, t21, t22, t23),
            *(0.0, 0.0, 0.0, t31, t32, t33),
        ]
    ).reshape(6, 6)


def eta_dot(eta, nu) -> list[float]:
    """η̇ = J(η) ν = [R(Θ) v; T(Θ) ω] (Fossen eq. 2.53) for 6 + 6 floats η = [x, y, z, φ, θ, ψ] [m, rad] and
    ν [m/s, rad/s], in float arithmetic without building J: [m/s, rad/s]."""
    _, _, _, phi, theta, psi = eta
    u, v, w, p, q, r = nu
    (r11, r12, r13), (r21, r22, r23), (r31, r32, r33) = _rotation_rows(phi, theta, psi)
    (_, t12, t13), (_, t22, t23), (_, t32, t33) = _euler_rate_rows(phi, theta)  # T's 1st column: [1, 0, 0]
    return [
        r11 * u + r12 * v + r13 * w,
        r21 * u + r22 * v + r23 * w,
        r31 * u + r32 * v + r33 * w,
        p + t12 * q + t13 * r,
        t22 * q + t23 * r,
        t32 * q + t33 * r,
    ]


def rotation_from_quat(q: np.ndarray) -> np.ndarray:
    """Body → NED rotation R(q) of a unit quaternion (Fossen eq. 2.72)."""
    w, x, y, z = np.asarray(q, float).tolist()  # float arithmetic is several times numpy scalars'
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def down_axis_from_quat(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The NED down axis in body axes, Rᵀ [0, 0, 1]: the last row of R(q) (Fossen eq. 2.72) from a unit
    quaternion's 4 floats, as floats."""
    return 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion of the zyx Euler angles (Fossen eq. 2.83 in closed form)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_floats_from_quat(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """zyx Euler angles (φ, θ, ψ) [rad] of a unit quaternion's 4 floats (Fossen eq. 2.91-2.93)."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - x * z))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """zyx Euler angles [φ, θ, ψ] (rad) of a unit quaternion (Fossen eq. 2.91-2.93)."""
    return np.array(euler_floats_from_quat(*np.asarray(q, float).tolist()))


def quat_rate(q: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
    """q̇ = ½ q ⊗ [0, ω] for body angular rate ω (rad/s) (Fossen eq. 2.86)."""
    w, x, y, z = q
    p, r_q, r = omega_body
    return 0.5 * np.array(
        [
            -x * p - y * r_q - z * r,
            w * p - z * r_q + y * r,
            z * p + w * r_q - x * r,
            -y * p + x * r_q + w * r,
        ]
    )


def wrap_angle(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Angle wrapped to [-π, π): a float for a float, an array for an array."""
    if isinstance(angle_rad, float):  # float % is numpy's remainder bit for bit, at a tenth of the cost
        return (angle_rad + math.pi) % (2 * math.pi) - math.pi
    return (np.asarray(angle_rad) + math.pi) % (2 * math.pi) - math.pi
