"""COC, well posed: the paper's error separation with the disturbance estimated directly (docs/coc.md).

The paper splits the error e online into a disturbance-induced part x_δ, which a sliding-mode branch
handles, and a hovering part x_ε = e - x_δ, which LQR handles, with no prior knowledge of the disturbance.
Its least-squares separation identifies, at best, the matched disturbance wrench d from the LQR value
function's temporal-difference residual (docs/coc.md). This controller estimates d itself, from momentum:

1. **Residual** (`MomentumResidual`): over one step the velocity obeys M ν̇ = τ - n(η, ν) - D_L ν + d with the
   nonlinear terms n = C(ν)ν + D_q|ν|ν + g(η) held at the step's start and the linear damping solved exactly
   (zero-order hold: Φ, Γ), so r_n = Γ⁻¹(ν_n - Φ ν_{n-1}) - τ_{n-1} + n(η_{n-1}, ν_{n-1}) is d plus noise.
   τ_{n-1} is the wrench the thrusters delivered (allocation, saturation and lag of the nominal thruster
   model): saturation is never blamed on the sea, so the estimate does not wind up.
2. **Estimate** (`DisturbanceEstimate`): per axis a bank of exponential filters from fast to slow, averaged
   with the weights of a model comparison on their recent prediction errors: a white-noise sea is averaged,
   a current that sets in is tracked.
3. **Activation**: per axis z = |d̂| / (σ(d̂) + floor), the estimate in standard errors; the weight
   w = smoothstep((z - z_on) / (z_full - z_on)) ∈ [0, 1] uses the estimate as far as it is distinguishable
   from zero: continuous, no threshold in cost units, d_a = w ⊙ d̂.
4. **Split**: x_δ* = Ξ d_a, Ξ = (I - A_d + B_d K)⁻¹ B_d, the offset d_a would leave under the sampled LQR
   loop; each component clipped into [min(0, e_j), max(0, e_j)], so x_δ ∈ [0, e] and x_ε = e - x_δ.
5. **Branches**: τ_δ = -d_a - (M/c)(x_δ,ν + ρ sat(s/φ)) with s = x_δ,η + c x_δ,ν (the paper's SMC law on
   x_δ, boundary layer φ; its switching gain only has to cover d - d̂), τ_ε = -K x_ε, τ = τ_δ + τ_ε.

Only K enters the law (not P, Q or R), so scaling Q and R together changes nothing but the cost's unit.
The per-axis work is in float arithmetic, as in the other controllers' fast paths (numpy's per-call cost would
dominate on 6-vectors); the filter bank, 6 axes × 6 filters, in numpy.
"""

import numpy as np

from autopilot.control.lqr import zoh_discretize
from autopilot.control.smc import sat
from autopilot.control.step import ZEROS_6, ZEROS_12, ControlStep, tracking_error
from sim.model.dynamics import FloatMatrix, VehicleDynamics
from sim.model.kinematics import down_axis_from_euler
from sim.model.thrusters import ThrusterBank
from sim.model.vehicle import Thrusters
from sim.model.x12 import NU


class MomentumResidual:
    """r_n = d + noise from two consecutive states and the wrench delivered between them (module doc, 1)."""

    def __init__(self, dyn: VehicleDynamics, dt_s: float):
        # ν̇ = -M⁻¹D_L ν + M⁻¹ u with u held over the step: ν₊ = Φ ν + Γ u
        phi, gamma = zoh_discretize(-dyn.M_inv @ dyn.D_lin, dyn.M_inv, dt_s)
        gamma_inv = np.linalg.inv(gamma)
        self.dyn = dyn
        self._gamma_inv = gamma_inv
        self._minus_gamma_inv_phi = -gamma_inv @ phi
        self._d_quad = tuple(float(d) for d in dyn.d_quad)

    def held_terms(self, x12: np.ndarray, x: list[float]) -> list[float]:
        """-Γ⁻¹Φ ν + n(η, ν), n = C(ν)ν + D_q|ν|ν + g(η), at the 12-state x12 (x: its floats) [N, N·m]: the
        part of the next residual that this step's state fixes."""
        dyn = self.dyn
        nu = x[6:]
        coriolis = dyn.coriolis_force(nu)
        restoring = dyn.restoring_force(down_axis_from_euler(x[3], x[4]))
        flow = self._minus_gamma_inv_phi.dot(x12[NU]).tolist()
        return [
            f + c + q * abs(v) * v + g
            for f, c, q, v, g in zip(flow, coriolis, self._d_quad, nu, restoring, strict=True)
        ]

    def residual(self, x12: np.ndarray, held, tau_applied) -> list[float]:
        """r (6 floats) [N, N·m] at the state x12 (12,), from the last step's `held_terms` and the wrench
        delivered since (6 floats): Γ⁻¹ ν_n - τ_{n-1} + (-Γ⁻¹Φ ν_{n-1} + n(η_{n-1}, ν_{n-1}))."""
        flow = self._gamma_inv.dot(x12[NU]).tolist()
        return [f - t + h for f, t, h in zip(flow, tau_applied, held, strict=True)]


class DisturbanceEstimate:
    """The disturbance d per axis from the residuals r_k = d_k + noise, without knowing how fast d moves.

    A bank of exponential filters d̂_i ← d̂_i + g_i (r - d̂_i) with time constants 1/g_i spaced
    geometrically from 2 steps to `memory` steps runs on every axis. Each filter is judged by its prediction
    error at the `horizon` [steps] after which a compensation acts (1 + the thrusters' lag in steps):
    r_k - d̂_i,k-h, tracked as an exponentially weighted mean square s_i over `samples` steps. The estimate
    averages the filters with the posterior weights of a Gaussian model comparison over that window, which
    holds samples / h independent errors: β_i ∝ s_i^(-samples/(2h)). White noise about a steady level (a sea
    state) is then averaged by the slow filters, a level that moves (a current setting in) tracked by the fast
    ones, continuously; a burst shorter than the thrusters' lag is not chased. Errors beyond HUBER_K σ move a
    filter as HUBER_K σ would: the drag of a white-noise current is heavy-tailed. The estimate's error
    variance is Σ β_i (g_i s_i / 2 + (d̂_i - d̂)²): an exponential filter of gain g on white noise errs with
    variance g s / 2 for its prediction mean square s, plus the filters' spread. `floor` (6,) [N, N·m] is the
    residual's resolution: below it a residual is no evidence. While fewer samples are in than a filter or
    the window spans, they take the running mean (gain 1/k): the estimate of a level nobody knew before.
    """

    FILTERS = 6
    HUBER_K = 3.0

    def __init__(self, samples: float, memory: float, floor, horizon: int):
        self.horizon = int(horizon)
        self.alpha = 1.0 / float(samples)
        # h-step prediction errors overlap: the window holds samples / h independent ones
        self.sharpness = 0.5 * float(samples) / self.horizon
        self.gains = np.geomspace(0.5, 1.0 / float(memory), self.FILTERS)
        self._slowest_gain = float(self.gains[-1])
        self.floor_sq = (np.asarray(floor, float) ** 2)[:, None]
        self.reset()

    def reset(self) -> None:
        self.count = 0
        self._levels = np.zeros((6, self.FILTERS))
        self._mean_sq = np.zeros((6, self.FILTERS))
        self._past = [self._levels.copy() for _ in range(self.horizon)]  # levels of the last `horizon` steps
        self.level = np.zeros(6)
        self.std = np.full(6, np.inf)

    def update(self, r: list[float]) -> None:
        """Take the residual r (6 floats) [N, N·m]."""
        self.count += 1
        levels, mean_sq = self._levels, self._mean_sq
        r_column = np.array(r)[:, None]
        # a filter is judged by how well it predicted this residual `horizon` steps ago, when its
        # compensation (delayed by the thrusters) takes effect; it follows the residual one step at a time
        oldest = self._past[self.count % self.horizon]
        judged, errors = r_column - oldest, r_column - levels
        bound = np.sqrt(mean_sq + self.floor_sq) * self.HUBER_K if self.count > 1 else np.inf
        # the first samples' running means (gain 1/k) until the windows are full: no made-up history
        start = 1.0 / self.count
        mean_sq += max(self.alpha, start) * (judged * _clip(judged, bound) - mean_sq)
        gains = self.gains if self.count * self._slowest_gain >= 1.0 else np.maximum(self.gains, start)
        levels += gains * _clip(errors, bound)
        oldest[...] = levels
        s = mean_sq + self.floor_sq
        log_s = np.log(s)
        beta = np.exp(self.sharpness * (log_s.min(axis=1)[:, None] - log_s))
        beta /= beta.sum(axis=1)[:, None]
        self.level = level = (beta * levels).sum(axis=1)
        spread = levels - level[:, None]
        self.std = np.sqrt((beta * (gains * s * 0.5 + spread * spread)).sum(axis=1))


def _clip(x: np.ndarray, bound) -> np.ndarray:
    """x clipped into [-bound, bound] (np.clip's per-call cost is twice this)."""
    return np.minimum(np.maximum(x, -bound), bound)


def smoothstep(x: float) -> float:
    """0 below 0, 1 above 1, 3x² - 2x³ between: continuous with its slope."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


class COC:
    """The well-posed cooperative controller (module doc). `applied(thrust_n)` at every frame tells it what
    the thrusters were commanded; the estimate learns from a step only when exactly one frame's thrust was
    sent between it and the next.

    Parameters
    ----------
    dyn : the nominal model; K : LQR gain (6×12); A, B : the hover linearisation (12×12, 12×6)
    thrusters : the nominal thruster bank (allocation, limits, lag) that turns commands into delivered wrench
    dt_s : the control step [s]
    c, rho : the SMC surface constant [s] and approach speed [m/s, rad/s] of the disturbance branch
    boundary_layer : φ of that branch's switching term [m, rad]
    samples : effective sample count of the residual's variance estimates [steps]
    memory : the longest time constant of the estimate [steps] (its smallest gain is 1/memory)
    z_on, z_full : the activation ramp, in standard errors of the estimate
    floor : (6,) the residual's resolution per axis [N, N·m]
    split : False gives the ablation "LQR + the estimate": τ = -d_a - K e, no x_δ and no SMC branch
    """

    name = "coc"

    def __init__(
        self, dyn: VehicleDynamics, K, A, B, thrusters: Thrusters, dt_s: float, c: float, rho: float,
        boundary_layer: float, samples: float, memory: float, z_on: float, z_full: float, floor,
        split: bool = True,
    ):
        if not (c > 0 and rho >= 0 and boundary_layer > 0 and samples >= 1 and memory >= 1 and z_full > z_on):
            raise ValueError("COC needs c > 0, rho ≥ 0, φ > 0, samples ≥ 1, memory ≥ 1 and z_full > z_on")
        self.K = np.asarray(K, float)
        self._minus_K = -self.K
        A_d, B_d = zoh_discretize(A, B, dt_s)
        self._Xi = np.linalg.solve(np.eye(12) - A_d + B_d @ self.K, B_d)  # (12×6)
        self._residual = MomentumResidual(dyn, dt_s)
        self._M_c = FloatMatrix(dyn.M / c)
        self._bank = ThrusterBank(thrusters)
        self._allocation = thrusters.allocation
        self.dt_s = float(dt_s)
        self.c, self.rho, self.layer = float(c), float(rho), float(boundary_layer)
        self.z_on, self.z_span = float(z_on), float(z_full) - float(z_on)
        lag_steps = round(thrusters.time_constant_s / dt_s)
        self.filter = DisturbanceEstimate(samples, memory, floor, horizon=1 + lag_steps)
        self._floor = [float(f) for f in floor]
        self.split = bool(split)
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self._bank.reset()
        self._held: list[float] | None = None  # the last step's `held_terms`
        self._tau_applied: list[float] | None = None  # delivered since then
        self._frames_since_step = 0  # `applied` calls since the last step: 1 when the steps are consecutive

    def applied(self, thrust_n: np.ndarray) -> None:
        """The thrust commands [N] sent at a frame (after a step: what the allocation made of τ, plus any
        pilot wrench; zero on the frames the autopilot made no step): through the nominal thruster model, the
        wrench the thrusters deliver over the next step."""
        delivered = self._bank.step(thrust_n, self.dt_s)
        self._tau_applied = self._allocation.dot(delivered).tolist()
        self._frames_since_step += 1

    def step(self, x12: np.ndarray, x_ref: np.ndarray) -> ControlStep:
        e = tracking_error(x12, x_ref)
        # a residual spans one step: after frames without a step (failsafe, disarmed) the estimate waits
        if self._held is not None and self._frames_since_step == 1:
            self.filter.update(self._residual.residual(x12, self._held, self._tau_applied))
        self._held, self._frames_since_step = self._residual.held_terms(x12, x12.tolist()), 0

        f = self.filter
        z_on, z_span = self.z_on, self.z_span
        level = f.level.tolist()
        weight = [
            smoothstep((abs(d) / (s + floor) - z_on) / z_span)
            for d, s, floor in zip(level, f.std.tolist(), self._floor, strict=True)
        ]
        if not any(weight):  # nothing distinguishable from zero: all of e is LQR's
            tau = self._minus_K.dot(e)
            return ControlStep(tau, ZEROS_12, e, ZEROS_6, tau, disturbance=f.level, weight=ZEROS_6)
        d_a = [w * d for w, d in zip(weight, level, strict=True)]
        if not self.split:
            tau_eps, tau_delta = self._minus_K.dot(e), -np.array(d_a)
            return ControlStep(tau_eps + tau_delta, ZEROS_12, e, tau_delta, tau_eps, active=True,
                               disturbance=f.level, weight=np.array(weight))
        x_star = self._Xi.dot(d_a).tolist()
        x_delta = [
            (min(max(xs, ej), 0.0) if ej < 0.0 else min(max(xs, 0.0), ej))
            for xs, ej in zip(x_star, e.tolist(), strict=True)
        ]
        x_delta_arr = np.array(x_delta)
        x_eps = e - x_delta_arr
        tau_eps = self._minus_K.dot(x_eps)

        c, rho, layer = self.c, self.rho, self.layer
        push = [
            v + rho * sat((p + c * v) / layer) for p, v in zip(x_delta[:6], x_delta[6:], strict=True)
        ]
        tau_delta = np.array([-d - k for d, k in zip(d_a, self._M_c @ push, strict=True)])
        return ControlStep(
            tau_delta + tau_eps, x_delta_arr, x_eps, tau_delta, tau_eps,
            active=True, disturbance=f.level, weight=np.array(weight),
        )
