"""The plant: one vehicle's 6-DOF state advanced under held thruster commands and environment.

Two integrators share the same model (`sim.model.dynamics`):

* ``"nonlinear"``: RK4 on x = [p_ned, q, ν] with the full Fossen model re-evaluated at every stage and the
  quaternion renormalised after each sub-step (attitude never passes through Euler angles),
  `sim.model.rigid_body`.
  Where the step is short for the linear damping's fastest mode (dt·λ ≤ 1: bluerov2-heavy at 50 Hz), classical
  RK4, cut into equal sub-steps short enough for the quadratic damping too (h·λ ≤ 1), in plain float
  arithmetic. Where it is not (paper-auv's yaw damping decays at 259 1/s, its step is 1 s), RK4 would need
  259 sub-steps; exponential RK4 (ETDRK4) integrates the linear damping exactly instead, over sub-steps that
  start short enough to follow its fastest transient (h·λ = EXPONENTIAL_FIRST_H_LAMBDA) and double up to
  dt / EXPONENTIAL_MIN_SUBSTEPS: 7 sub-steps for paper-auv, 4·10⁻⁵ m and 6·10⁻⁷ in the quaternion from a
  fine-step reference over each 1 s step (docs/internals.md).
* ``"paper"``: as the reference implementation steps (docs/reference.md, the plant step): at the start of
  each step freeze J(η_n), C(ν_n), D(ν_n), g(η_n) and the environment, and solve the resulting linear ODE
  ẋ = [[0, J_n], [0, -M⁻¹(C_n + D_n)]] x + [0; M⁻¹(τ - g_n + τ_env)] on x = [η; ν] exactly with a matrix
  exponential. The thrusters' τ enters that solution linearly, so the exponential is taken before the
  commands are known (`Plant.prepare`; the SITL's sim does it while the autopilot computes them).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from sim.model.dynamics import VehicleDynamics
from sim.model.kinematics import (
    down_axis_from_quat,
    euler_floats_from_quat,
    euler_from_quat,
    kinematics_matrix,
    quat_from_euler,
    rotation_from_quat,
)
from sim.model.rigid_body import RigidBody
from sim.model.thrusters import ThrusterBank
from sim.model.vehicle import VehicleModel

INTEGRATORS = ("nonlinear", "paper")


@dataclass
class PlantState:
    """Vehicle state at time t_s: position in world NED [m], attitude body→NED, body FRD velocity."""

    t_s: float
    pos_ned_m: np.ndarray
    quat: np.ndarray  # unit quaternion [w, x, y, z], body FRD → NED
    nu_body: np.ndarray  # [u, v, w] m/s, [p, q, r] rad/s

    @staticmethod
    def from_eta(eta: np.ndarray, nu_body: np.ndarray, t_s: float = 0.0) -> "PlantState":
        """State from η = [x, y, z, φ, θ, ψ] (m, rad) and ν."""
        x, y, z, phi, theta, psi = np.asarray(eta, float).tolist()
        return PlantState(
            t_s, np.array([x, y, z]), quat_from_euler(phi, theta, psi), np.array(nu_body, float)
        )

    @property
    def euler_rad(self) -> np.ndarray:
        return euler_from_quat(self.quat)

    @property
    def eta(self) -> np.ndarray:
        """[x, y, z, φ, θ, ψ]: NED position (m) and zyx Euler angles (rad)."""
        return np.array([*self.pos_ned_m.tolist(), *euler_floats_from_quat(*self.quat.tolist())])

    @property
    def x12(self) -> np.ndarray:
        """The controllers' 12-state [η; ν]."""
        euler = euler_floats_from_quat(*self.quat.tolist())
        return np.array([*self.pos_ned_m.tolist(), *euler, *self.nu_body.tolist()])

    def copy(self) -> "PlantState":
        return PlantState(self.t_s, self.pos_ned_m.copy(), self.quat.copy(), self.nu_body.copy())


@dataclass(frozen=True)
class Environment:
    """What acts on the vehicle during one step, held constant over it.

    current_ned_m_s : (3,) water velocity in world NED [m/s]
    coupling : "relative-velocity" (Fossen: hydrodynamics act on ν_r = ν - ν_c) or "paper-drag" (the reference
        code's sign-less drag τ_c = κ ⊙ (Rᵀ c)², subtracted, κ the preset's current_drag_n_per_m2_s2)
    mass_kg : the vehicle's mass during this step (None: the preset's)
    thrust_noise_n : (n,) additive noise on the produced thruster forces [N] (None: none)
    """

    current_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    coupling: str = "relative-velocity"
    mass_kg: float | None = None
    thrust_noise_n: np.ndarray | None = None


STILL_WATER = Environment()

def paper_drag_wrench(R_body_to_ned: np.ndarray, current_ned_m_s: np.ndarray, drag_n_per_m2_s2) -> np.ndarray:
    """The reference's current force as a wrench on the vehicle: -κ ⊙ (Rᵀ c)² (always along -x, -y, -z
    body), κ = drag_n_per_m2_s2 (3,) [N/(m/s)²]."""
    c1, c2, c3 = (R_body_to_ned.T @ current_ned_m_s).tolist()
    k1, k2, k3 = drag_n_per_m2_s2.tolist()
    return np.array([-k1 * (c1 * c1), -k2 * (c2 * c2), -k3 * (c3 * c3), 0.0, 0.0, 0.0])


RK4_MAX_H_LAMBDA = 1.0  # largest h·λ of the fastest damping mode per RK4 sub-step (RK4 is stable to 2.78)
EXPONENTIAL_FIRST_H_LAMBDA = 4.0  # the first exponential sub-step, in time constants of the fastest mode
EXPONENTIAL_MIN_SUBSTEPS = 4  # no exponential sub-step is longer than dt / this


def exponential_substeps(dt_s: float, fastest_1_s: float) -> tuple[float, ...]:
    """The exponential integrator's sub-steps of dt_s [s] for linear damping as fast as fastest_1_s [1/s]:
    the first h·λ = EXPONENTIAL_FIRST_H_LAMBDA (the thrust changed at the step's start: the fast modes move
    then), each next twice as long, up to dt_s / EXPONENTIAL_MIN_SUBSTEPS; the last takes what is left."""
    longest_s = dt_s / EXPONENTIAL_MIN_SUBSTEPS
    h = min(EXPONENTIAL_FIRST_H_LAMBDA / fastest_1_s, longest_s)
    steps, left_s = [], dt_s
    while left_s > 1.5 * h:
        steps.append(h)
        left_s -= h
        h = min(2 * h, longest_s)
    return (*steps, left_s)


class Plant:
    """A vehicle, its thrusters and its state; `step(command, dt, env)` advances it, returns the new state."""

    def __init__(self, vehicle: VehicleModel, state: PlantState, integrator: str = "nonlinear"):
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, not {integrator!r}")
        self.vehicle = vehicle
        self.integrator = integrator
        self.state = state.copy()
        self.thrusters = ThrusterBank(vehicle.thrusters)
        self._dynamics = VehicleDynamics(vehicle)
        self._body = RigidBody(self._dynamics)  # _dynamics in floats: RK4 and the accelerometer
        self.tau_thrust = np.zeros(6)  # body wrench of the thrusters during the last step [N, N·m]
        self.tau_env = np.zeros(6)  # environment wrench held over the last step (paper drag) [N, N·m]
        self._current_ned_m_s = None  # water velocity acting through ν_r during the last step (None: still)
        self._prepared = None  # what `prepare` made of the next step, for `finish`
        # deeper than this (CO's depth), every thruster is under water whatever the attitude
        self._thrusters_under_m = float(np.max(np.linalg.norm(vehicle.thrusters.position_m, axis=1)))

    def dynamics_for(self, mass_kg: float | None) -> VehicleDynamics:
        if mass_kg is not None and mass_kg != self._dynamics.vehicle.mass_kg:
            self._dynamics = VehicleDynamics(self.vehicle.with_mass(mass_kg))
        return self._dynamics

    def reset(self, state: PlantState) -> None:
        self.state = state.copy()
        self.thrusters.reset()
        self._prepared = None

    def step(self, thrust_command_n: np.ndarray, dt_s: float, env: Environment | None = None) -> PlantState:
        """Advance by dt_s with the thruster commands [N] held (zero-order hold): `prepare`, then `finish`."""
        self.prepare(dt_s, env)
        return self.finish(thrust_command_n)

    def prepare(self, dt_s: float, env: Environment | None = None) -> None:
        """The part of the next step over dt_s under `env` that does not need the thruster commands: the
        environment's wrench and, for the paper integrator, the whole flow of the frozen linear ODE. The SITL
        does it while the autopilot computes the commands; `finish` completes the step."""
        env = env or STILL_WATER
        dyn = self.dynamics_for(env.mass_kg)
        if env.coupling == "paper-drag":
            drag = self.vehicle.current_drag_n_per_m2_s2
            if drag is None:
                raise ValueError("current coupling 'paper-drag' needs current_drag_n_per_m2_s2 in the "
                                 f"preset; {self.vehicle.name} has none")
            tau_env = paper_drag_wrench(rotation_from_quat(self.state.quat), env.current_ned_m_s, drag)
            current = None
        elif env.coupling == "relative-velocity":
            current = np.asarray(env.current_ned_m_s, float)
            current = current if any(current.tolist()) else None
            tau_env = np.zeros(6)
        else:
            raise ValueError(f"unknown current coupling {env.coupling!r}")
        flow = self._paper_flow(dyn, tau_env, current, dt_s) if self.integrator == "paper" else None
        self._prepared = (dt_s, env, dyn, tau_env, current, flow)

    def finish(self, thrust_command_n: np.ndarray) -> PlantState:
        """Complete the prepared step with the thruster commands [N]; returns the new state."""
        if self._prepared is None:
            raise RuntimeError("Plant.finish without Plant.prepare")
        dt_s, env, dyn, tau_env, current, flow = self._prepared
        self._prepared = None
        thrust = self.thrusters.step(thrust_command_n, dt_s)
        if env.thrust_noise_n is not None:
            thrust = thrust + env.thrust_noise_n
        if self.state.pos_ned_m[2] < self._thrusters_under_m:  # some thruster may be out of the water
            thrust = thrust * self._thrusters_wet()
        self.tau_thrust = self.vehicle.thrusters.allocation @ thrust
        self.tau_env, self._current_ned_m_s = tau_env, current
        if flow is not None:
            free, forced = flow
            x = free + forced @ self.tau_thrust
            # x is new: its views need no copies, and the Euler angles go back to a quaternion in floats
            self.state = PlantState(self.state.t_s + dt_s, x[:3], quat_from_euler(*x[3:6].tolist()), x[6:12])
        else:
            self.state = self._step_rk4(dyn, self.tau_thrust + tau_env, current, dt_s)
        return self.state

    def _thrusters_wet(self) -> np.ndarray:
        """1 for each thruster under the surface now, 0 for one above it: a propeller in air pushes nothing
        (air is 800 times lighter than water), held over the step as the commands are."""
        down = np.array(down_axis_from_quat(*self.state.quat.tolist()))
        return (self.state.pos_ned_m[2] + self.vehicle.thrusters.position_m @ down >= 0.0).astype(float)

    def _float_model(self, dyn: VehicleDynamics) -> RigidBody:
        """The float model of `dyn` (made again when a mass change gave new dynamics)."""
        if self._body.dynamics is not dyn:
            self._body = RigidBody(dyn)
        return self._body

    def _step_rk4(self, dyn: VehicleDynamics, tau, current, dt_s: float) -> PlantState:
        s = self.state
        nu = s.nu_body.tolist()
        x = [*s.pos_ned_m.tolist(), *s.quat.tolist(), *nu]
        current = None if current is None else current.tolist()
        body = self._float_model(dyn)
        if dt_s * dyn.linear_stiffness_1_s > RK4_MAX_H_LAMBDA:
            substeps_s = exponential_substeps(dt_s, dyn.linear_stiffness_1_s)
            x = body.exponential_rk4(x, tau.tolist(), current, substeps_s)
        else:
            substeps = max(1, math.ceil(dt_s * dyn.stiffness_1_s(nu) / RK4_MAX_H_LAMBDA))
            x = body.rk4(x, tau.tolist(), current, dt_s / substeps, substeps)
        x = np.array(x)  # one array, three views: a third of the cost of three arrays
        return PlantState(s.t_s + dt_s, x[:3], x[3:7], x[7:])

    def _paper_flow(
        self, dyn: VehicleDynamics, tau_env, current, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(free (12,), forced (12×6)): the paper integrator's step x₊ = free + forced τ_thrust on x = [η; ν],
        for the thrusters' wrench τ_thrust (6,) [N, N·m] held over dt_s.

        J(η), C(ν) + D(ν), g(η), the environment's wrench and a current acting through ν_r (as the wrench it
        makes at the step start) are frozen, so ẋ = Z x + E (τ_thrust + τ_env - g) with
        Z = [[0, J], [0, -M⁻¹(C + D)]] and E = [0; M⁻¹] is linear, and one matrix exponential gives its exact
        zero-order-hold solution: expm([[Z, E], [0, 0]] dt) = [[Φ, Γ], [0, I]], so
        x₊ = Φ x + Γ (τ_thrust + τ_env - g).
        """
        s = self.state
        nu, quat = s.nu_body.tolist(), s.quat.tolist()
        eta = [*s.pos_ned_m.tolist(), *euler_floats_from_quat(*quat)]
        down = down_axis_from_quat(*quat)
        tau_held = tau_env - np.array(dyn.restoring_force(down))
        surface = dyn.surface_restoring(eta[2], down)
        if surface is not None:  # held over the step, as g(η) is
            tau_held = tau_held - surface
        if current is not None:
            current_body = (rotation_from_quat(s.quat).T @ current).tolist()
            tau_held = tau_held + dyn.current_wrench(nu, current_body)
        W = np.zeros((18, 18))
        W[:6, 6:12] = kinematics_matrix(eta)
        W[6:12, 6:12] = -dyn.M_inv @ dyn.coriolis_plus_damping(nu)
        W[6:12, 12:] = dyn.M_inv
        flow = expm(W * dt_s)
        phi, gamma = flow[:12, :12], flow[:12, 12:]
        return phi @ np.array([*eta, *nu]) + gamma @ tau_held, gamma

    def specific_force_body(self) -> np.ndarray:
        """What an accelerometer at CO reads now: a - g in body FRD [m/s²] (a = ν̇₁ + ω × v), under the last
        step's wrench and current; ν̇ of the nonlinear integrator's float model (`sim.model.rigid_body`)."""
        s, current = self.state, self._current_ned_m_s
        tau = (self.tau_thrust + self.tau_env).tolist()
        current = None if current is None else current.tolist()
        f = self._float_model(self._dynamics).derivative_function(tau, current)
        qw, qx, qy, qz = s.quat.tolist()
        u, v, w, p, q, r = s.nu_body.tolist()
        *_, a1, a2, a3, _, _, _ = f(float(s.pos_ned_m[2]), qw, qx, qy, qz, u, v, w, p, q, r)
        d1, d2, d3 = down_axis_from_quat(qw, qx, qy, qz)
        g = self.vehicle.gravity_m_s2
        # ν̇₁ + ω × v - g Rᵀ [0, 0, 1]
        return np.array(
            [a1 + (q * w - r * v) - d1 * g, a2 + (r * u - p * w) - d2 * g, a3 + (p * v - q * u) - d3 * g]
        )
